"""Blender opens a limbfuse BVH and the character stands on its ground.

Run inside Blender, in the background:

    blender -b --factory-startup --python-exit-code 1 --python .ci/check_bvh_in_blender.py -- FILE.bvh [--step N] [--tolerance M]

Imports FILE.bvh as a new user would (Blender's own BVH importer, its default axes: the file's
Y up, -Z forward), with the file's centimetres scaled to metres, then steps through the frames
(every one, or every Nth) and takes the lower foot: the lower of the two feet bones' tails (the
BVH's foot End Sites) in world space. It fails when that is more than --tolerance metres (0.05)
from Blender's ground, z = 0, at any frame checked, and prints the worst figure and where the hips
start.
"""

import builtins
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
if not args:
    sys.exit("usage: blender -b --python check_bvh_in_blender.py -- FILE.bvh [--step N] [--tolerance M]")
path = args[0]
step = int(args[args.index("--step") + 1]) if "--step" in args else 1
tolerance = float(args[args.index("--tolerance") + 1]) if "--tolerance" in args else 0.05

# Debian's Blender 3.4 importer opens the file with mode "rU", which its Python 3.11 rejects
# ("invalid mode"); "U" has meant nothing since Python 3 (universal newlines are the default).
_open = builtins.open


def _open_without_u(file, mode="r", *rest, **named):
    if isinstance(mode, str) and "U" in mode:
        mode = mode.replace("U", "") or "r"
    return _open(file, mode, *rest, **named)


builtins.open = _open_without_u
try:
    result = bpy.ops.import_anim.bvh(
        filepath=path,
        axis_forward="-Z",
        axis_up="Y",
        global_scale=0.01,
        update_scene_fps=True,
        update_scene_duration=True,
    )
finally:
    builtins.open = _open
if result != {"FINISHED"}:
    sys.exit(f"{path}: Blender's BVH importer did not finish: {result}")

armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
if len(armatures) != 1:
    sys.exit(f"{path}: expected one armature, Blender made {len(armatures)}")
armature = armatures[0]
bones = armature.pose.bones
missing = [name for name in ("Hips", "LeftFoot", "RightFoot", "Head") if name not in bones]
if missing:
    sys.exit(f"{path}: no bone named {', '.join(missing)}")

scene = bpy.context.scene
start, end = scene.frame_start, scene.frame_end
worst, worst_frame, checked = 0.0, start, 0
for frame in range(start, end + 1, step):
    scene.frame_set(frame)
    lower = min((armature.matrix_world @ bones[name].tail).z for name in ("LeftFoot", "RightFoot"))
    if frame == start:
        world = lambda name, end: armature.matrix_world @ getattr(bones[name], end)
        hips, head = world("Hips", "head"), world("Head", "tail")
        print(
            f"hips start at ({hips.x:.3f}, {hips.y:.3f}, {hips.z:.3f}) m, "
            f"head top at z = {head.z:.3f} m"
        )
        # Blender's characters face -Y with their left at +X: the toes ahead of the ankles, the
        # left hip on the +X side.
        toes = world("LeftFoot", "tail").y - world("LeftFoot", "head").y
        left = world("LeftUpperLeg", "head").x - world("RightUpperLeg", "head").x
        if not (toes < 0 and left > 0):
            sys.exit(f"{path}: the character does not face -Y with its left at +X "
                     f"(toes {toes:+.3f} m along y, left hip {left:+.3f} m along x)")
    if abs(lower) > abs(worst):
        worst, worst_frame = lower, frame
    checked += 1

print(
    f"{path}: {checked} of frames {start}-{end} checked (every {step}); "
    f"worst lower foot {worst * 100:+.2f} cm from the ground at frame {worst_frame}"
)
if abs(worst) > tolerance:
    sys.exit(f"{path}: the lower foot is {worst * 100:+.2f} cm from the ground, more than {tolerance * 100:g} cm")
