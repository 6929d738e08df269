#!/usr/bin/env python3
"""Opens mlfm's mesh exports in MeshLab's own library (pymeshlab) and prints what MeshLab reports:
counts, boundary and non-manifold edges, components, genus, volume.

    cargo run --release -p mlfm-models --example model_figures
    pip install pymeshlab   # not a project dependency: a check run by hand
    python3 scripts/check_exports_meshlab.py target/mlfm-models
"""
import sys
from pathlib import Path

import pymeshlab


def check(path: Path, components: int | None) -> bool:
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(str(path))
    mesh = ms.current_mesh()
    topo = ms.get_topological_measures()
    volume = ms.get_geometric_measures().get("mesh_volume", float("nan"))
    ok = (
        topo["boundary_edges"] == 0
        and topo["non_two_manifold_edges"] == 0
        and topo["non_two_manifold_vertices"] == 0
        and topo["genus"] == 0
        and volume > 0
        and (components is None or topo["connected_components_number"] == components)
    )
    print(
        f"MeshLab {path.name}: {mesh.vertex_number()} vertices, {mesh.face_number()} faces, "
        f"{topo['connected_components_number']} component(s), boundary edges {topo['boundary_edges']}, "
        f"non-manifold edges {topo['non_two_manifold_edges']}, genus {topo['genus']}, "
        f"volume {volume / 1000:.1f} cm³: {'ok' if ok else 'FAILED'}"
    )
    return ok


def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "target/mlfm-models")
    results = [check(folder / "skin.ply", 1), check(folder / "skin.obj", 1), check(folder / "ellipsoids.ply", None)]
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
