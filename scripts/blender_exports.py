"""Opens mlfm's mesh exports in Blender (headless), prints what Blender sees, and renders them side
by side: PLY skin, OBJ skin, PLY ellipsoids.

    cargo run --release -p mlfm-models --example model_figures
    apt-get install blender   # not a project dependency: a check run by hand (Blender 3.4 tested)
    blender -b --factory-startup --python scripts/blender_exports.py -- target/mlfm-models docs/img/blender_exports.png

The OBJ is imported with Blender's +Z up so that both files keep mlfm's coordinates (Blender's OBJ
importer otherwise turns Y-up files to Z-up).
"""
import sys

import bmesh
import bpy
import mathutils

args = sys.argv[sys.argv.index("--") + 1 :]
folder, picture = args[0], args[1] if len(args) > 1 else None
bpy.ops.wm.read_factory_settings(use_empty=True)

objects = []
failed = False
for name in ["skin.ply", "skin.obj", "ellipsoids.ply"]:
    path = f"{folder}/{name}"
    if name.endswith(".ply"):
        bpy.ops.import_mesh.ply(filepath=path)
    else:
        bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    o = bpy.context.selected_objects[0]
    objects.append(o)
    bm = bmesh.new()
    bm.from_mesh(o.data)
    boundary = sum(1 for e in bm.edges if e.is_boundary)
    non_manifold = sum(1 for e in bm.edges if not e.is_manifold)
    volume = bm.calc_volume(signed=True)
    bm.free()
    ok = boundary == 0 and non_manifold == 0 and volume > 0
    failed |= not ok
    print(
        f"Blender {name}: {len(o.data.vertices)} vertices, {len(o.data.polygons)} faces, "
        f"boundary edges {boundary}, non-manifold edges {non_manifold}, volume {volume / 1000:.1f} cm³: "
        f"{'ok' if ok else 'FAILED'}"
    )

if picture:
    size = max(objects[0].dimensions)
    for k, o in enumerate(objects):
        o.location.x += (k - 1) * size * 1.1
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.display.shading.light = "STUDIO"
    scene.display.shading.color_type = "SINGLE"
    scene.render.resolution_x, scene.render.resolution_y = 1200, 500
    camera = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    camera.data.type = "ORTHO"
    camera.data.ortho_scale = size * 3.5
    scene.collection.objects.link(camera)
    box = [objects[1].matrix_world @ mathutils.Vector(c) for c in objects[1].bound_box]
    centre = sum(box, mathutils.Vector()) / 8
    # mlfm's camera frame looks along +z with y down: view from -z, turned about x
    camera.location = centre + mathutils.Vector((0, 0, -size * 3))
    camera.rotation_euler = (3.14159265, 0, 0)
    scene.camera = camera
    scene.render.filepath = picture
    bpy.ops.render.render(write_still=True)
    print(f"Blender wrote {picture}")

sys.exit(1 if failed else 0)
