#!/usr/bin/env python3
"""Opens mlfm's mesh exports with an independent reader (trimesh) and checks what MeshLab or Blender
would show: the counts, a closed two-manifold, consistent outward winding, a positive volume.

    cargo run --release -p mlfm-models --example model_figures
    pip install trimesh   # not a project dependency: a check run by hand
    python3 scripts/check_mesh_exports.py target/mlfm-models
"""
import sys
from pathlib import Path

import trimesh


def check(path: Path, components: int | None) -> bool:
    mesh = trimesh.load(path, force="mesh", process=False)
    parts = mesh.split(only_watertight=False)
    ok = (
        mesh.is_watertight
        and mesh.is_winding_consistent
        and mesh.volume > 0
        and (components is None or len(parts) == components)
        and all(p.euler_number == 2 for p in parts)
    )
    print(
        f"{path.name}: {len(mesh.vertices)} vertices, {len(mesh.faces)} triangles, {len(parts)} component(s), "
        f"watertight {mesh.is_watertight}, winding consistent {mesh.is_winding_consistent}, "
        f"volume {mesh.volume / 1000:.1f} cm³, Euler numbers {sorted({p.euler_number for p in parts})}: "
        f"{'ok' if ok else 'FAILED'}"
    )
    return ok


def main() -> int:
    folder = Path(sys.argv[1] if len(sys.argv) > 1 else "target/mlfm-models")
    results = [
        check(folder / "skin.ply", 1),
        check(folder / "skin.obj", 1),
        check(folder / "ellipsoids.ply", None)  # one closed part per ellipsoid,
    ]
    return 0 if all(results) else 1


if __name__ == "__main__":
    sys.exit(main())
