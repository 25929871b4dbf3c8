# blender_check.py: imports a .glb written by export_demo into Blender (headless) and checks that
# Blender sees one skinned mesh, an armature with the 20 bones (plus the root) and the animation,
# and that its skinned vertex positions at the expected frames match our LBS. Blender converts
# glTF's +Y up to its +Z up as (x, y, z) -> (x, -z, y). Usage:
#   blender --background --factory-startup --python blender_check.py -- file.glb expected.json
import json
import sys

import bpy

# Debian 12's Blender 3.4.1 glTF importer still uses np.bool, which numpy 1.24 removed: restore
# the alias (it only affects the importer's smooth-shading flags).
try:
    import numpy as np
    if not hasattr(np, "bool") or "bool" in getattr(np, "__former_attrs__", {}):
        np.bool = bool
except ImportError:
    pass

argv = sys.argv[sys.argv.index("--") + 1:]
glb, expected_path = argv[0], argv[1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=glb)
expected = json.load(open(expected_path))

meshes = [o for o in bpy.context.scene.objects if o.type == "MESH"]
arms = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
fail = []
if len(meshes) != 1 or len(arms) != 1:
    fail.append("expected one mesh and one armature, got %d and %d" % (len(meshes), len(arms)))
mesh, arm = meshes[0], arms[0]
print("blender %s: mesh '%s' %d vertices %d faces; armature '%s' %d bones; actions %s" % (
    bpy.app.version_string, mesh.name, len(mesh.data.vertices), len(mesh.data.polygons), arm.name,
    len(arm.data.bones), [a.name for a in bpy.data.actions]))
if len(arm.data.bones) != 21:
    fail.append("expected 21 bones (20 + root), got %d" % len(arm.data.bones))
if len(mesh.data.vertices) != expected["vertices"]:
    fail.append("vertex count %d vs %d" % (len(mesh.data.vertices), expected["vertices"]))
if not any(m.type == "ARMATURE" for m in mesh.modifiers):
    fail.append("the mesh has no armature modifier")
if not mesh.data.vertex_colors and not getattr(mesh.data, "color_attributes", None):
    fail.append("no vertex colours")

scene = bpy.context.scene
scene_fps = scene.render.fps / scene.render.fps_base
worst = 0.0
for fr in expected["frames"]:
    t = fr["frame"] / expected["fps"]
    # The importer places key time t at frame t * fps (its frame 0 is the first key).
    frame = t * scene_fps
    scene.frame_set(int(round(frame)), subframe=frame - int(round(frame)))
    dg = bpy.context.evaluated_depsgraph_get()
    ev = mesh.evaluated_get(dg)
    me = ev.to_mesh()
    mw = ev.matrix_world
    pos = fr["positions"]
    err = 0.0
    for i, v in enumerate(me.vertices):
        w = mw @ v.co
        x, y, z = pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]  # glTF frame
        err = max(err, abs(w.x - x), abs(w.y + z), abs(w.z - y))
    ev.to_mesh_clear()
    print("frame %d (blender frame %.2f): max |blender - ours| = %.2e" % (fr["frame"], frame, err))
    worst = max(worst, err)
if worst > 1e-3:
    fail.append("skinned positions differ by %.3e" % worst)
if fail:
    print("BLENDER CHECK FAILED: " + "; ".join(fail))
    sys.exit(1)
print("BLENDER CHECK OK: worst %.2e" % worst)
sys.exit(0)
