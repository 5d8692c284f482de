"""Render a cloudmorph VDB sequence (or one frame) headless with Cycles on the CPU.

    blender -b -P tools/blender/render_vdb.py -- FRAME_OR_FIRST.vdb OUT_DIR [--frames N] [--size PX] [--samples S]

Loads the file as a Volume object (Blender detects NAME.0001.vdb sequences), puts a
Principled Volume on the grid `density`, frames a camera on the volume's bounds, adds a sun
and a sky colour, and writes OUT_DIR/frame_####.png. Blender is Z-up; cloudmorph writes Y-up
metres, so the object is rotated +90 degrees about X.
"""
import math
import os
import sys

import bpy
from mathutils import Vector


def parse(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    if len(args) < 2:
        sys.stderr.write("usage: blender -b -P render_vdb.py -- FRAME.vdb OUT_DIR [--frames N] [--size PX] [--samples S]\n")
        sys.exit(2)
    opts = {"vdb": os.path.abspath(args[0]), "out": os.path.abspath(args[1]), "frames": 1, "size": 256, "samples": 16}
    rest = args[2:]
    for i in range(0, len(rest) - 1, 2):
        key = rest[i].lstrip("-")
        if key not in ("frames", "size", "samples"):
            sys.stderr.write("render_vdb.py: unknown option %s\n" % rest[i])
            sys.exit(2)
        opts[key] = int(rest[i + 1])
    if not os.path.exists(opts["vdb"]):
        sys.stderr.write("render_vdb.py: '%s': no such file\n" % opts["vdb"])
        sys.exit(1)
    return opts


def main():
    o = parse(sys.argv)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = o["samples"]
    scene.cycles.use_denoising = False  # Debian's Blender is built without OpenImageDenoise
    scene.cycles.volume_bounces = 4      # clouds are bright from multiple scattering
    scene.render.resolution_x = scene.render.resolution_y = o["size"]
    scene.render.image_settings.file_format = "PNG"

    bpy.ops.object.volume_import(filepath=o["vdb"], files=[{"name": os.path.basename(o["vdb"])}],
                                 directory=os.path.dirname(o["vdb"]))
    vol = bpy.context.selected_objects[0]
    vol.rotation_euler = (math.radians(90.0), 0.0, 0.0)  # Y-up metres -> Blender's Z-up
    mat = bpy.data.materials.new("cloud")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    pv = nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Density"].default_value = 30.0
    pv.inputs["Density Attribute"].default_value = "density"
    mat.node_tree.links.new(pv.outputs["Volume"], out.inputs["Volume"])
    vol.data.materials.append(mat)

    bpy.context.view_layer.update()
    corners = [vol.matrix_world @ Vector(c) for c in vol.bound_box]
    lo = Vector([min(c[i] for c in corners) for i in range(3)])
    hi = Vector([max(c[i] for c in corners) for i in range(3)])
    centre, radius = (lo + hi) / 2, max((hi - lo).length / 2, 1e-3)
    cam_data = bpy.data.cameras.new("camera")
    cam_data.lens_unit = "FOV"
    cam_data.angle = math.radians(40.0)
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    dist = radius / math.tan(math.radians(20.0)) * 1.15
    cam.location = centre + Vector((0.0, -1.0, 0.3)).normalized() * dist
    cam.rotation_euler = (centre - cam.location).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun_data = bpy.data.lights.new("sun", "SUN")
    sun_data.energy = 4.0
    sun = bpy.data.objects.new("sun", sun_data)
    sun.rotation_euler = (math.radians(40.0), 0.0, math.radians(30.0))
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.35, 0.45, 0.6, 1.0)
    scene.world = world

    os.makedirs(o["out"], exist_ok=True)
    scene.frame_start, scene.frame_end = 1, max(1, o["frames"])
    for f in range(scene.frame_start, scene.frame_end + 1):
        scene.frame_set(f)
        scene.render.filepath = os.path.join(o["out"], "frame_%04d.png" % f)
        bpy.ops.render.render(write_still=True)


if __name__ == "__main__":
    main()
