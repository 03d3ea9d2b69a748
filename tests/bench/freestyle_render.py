"""Blender Freestyle line drawings for the NPR benchmark (tests/bench/npr_bench.py).

Run headless with Blender's own Python (Debian package `blender`, 3.4):

    blender -b --factory-startup -P tests/bench/freestyle_render.py -- \
        --jobs JOBS.json --times TIMES.json [--repeat N] [--warmup N] [--threads N] [--engine CYCLES]

JOBS.json is a list of {"mesh": "x.off", "camera": {...} or "cam.json", "out": "x.png"};
each mesh is loaded once and drawn from its cameras (jobs of one mesh in a row).
The camera is rdsr's (DESIGN.md section 3): position, target, up, vertical
field of view fov_y_deg, width x height, square pixels, looking down its -z
with y up (the same as a Blender camera's local frame).

What is drawn: Freestyle, parameter editor, one line set: visible lines
(select_by_visibility VISIBLE) of the edge types silhouette and suggestive
contour (select_by_edge_types, select_silhouette, select_suggestive_contour;
the view map is built with use_suggestive_contours and use_smoothness, on a
mesh shaded smooth so that Freestyle interpolates vertex normals as rdsr
does). Lines are black, 1.25 px wide (rdsr's raster.width_px), absolute
thickness, no modifiers. Only lines reach the image: the mesh has a Holdout
material and the film is transparent, so the render's alpha is the line
coverage; Cycles renders with 1 sample, no bounces, no denoising (the
cheapest render a Freestyle image can have; Freestyle's own cost, the view
map and the strokes, is what remains). The PNG is saved as RGBA; the bench
binarises alpha >= 0.5.

TIMES.json: per job the seconds of each bpy.ops.render.render() call (after
`--warmup` untimed renders of the first job, which pay for Cycles' kernel
loading), the mesh load time, and Blender's version. Times exclude Blender's
start-up, the mesh loading and the PNG saving.
"""

import argparse
import json
import math
import sys
import time

import bpy
from mathutils import Matrix, Vector


def parse_args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="freestyle_render.py")
    ap.add_argument("--jobs", required=True)
    ap.add_argument("--times", required=True)
    ap.add_argument("--repeat", type=int, default=3, help="timed renders per job (the last one is saved)")
    ap.add_argument("--warmup", type=int, default=1, help="untimed renders before the first job")
    ap.add_argument("--threads", type=int, default=0, help="render threads (0: Blender's automatic choice)")
    ap.add_argument("--engine", default="CYCLES", choices=["CYCLES", "BLENDER_EEVEE"])
    ap.add_argument("--line-width", type=float, default=1.25)
    ap.add_argument("--sphere-radius", type=float, default=1.0, help="Freestyle curvature sphere radius")
    ap.add_argument("--kr-epsilon", type=float, default=0.0, help="Freestyle kr derivative epsilon")
    ap.add_argument("--lines", default="all", choices=["all", "contours", "suggestive"],
                    help="as rdsr-npr draw --lines: silhouette and/or suggestive contour edges")
    ap.add_argument("--no-freestyle", action="store_true",
                    help="the same render without Freestyle (what the renderer alone costs)")
    return ap.parse_args(argv)


def read_off(path):
    """OFF (triangles and polygons, comments), pure Python (Blender has no numpy here)."""
    toks = []
    with open(path) as fh:
        for line in fh:
            line = line.split("#", 1)[0].split()
            if line:
                toks.append(line)
    head = toks[0]
    if not head[0].startswith("OFF"):
        raise SystemExit(f"{path}: not an OFF file")
    counts = ([head[0][3:]] if head[0][3:] else []) + head[1:]
    i = 1
    while len(counts) < 3:
        counts += toks[i]
        i += 1
    nv, nf = int(counts[0]), int(counts[1])
    verts = [tuple(float(x) for x in t[:3]) for t in toks[i:i + nv]]
    faces = [tuple(int(x) for x in t[1:1 + int(t[0])]) for t in toks[i + nv:i + nv + nf]]
    return verts, faces


def setup_scene(args):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    r = scene.render
    r.engine = args.engine
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.film_transparent = True
    r.use_freestyle = not args.no_freestyle
    r.line_thickness_mode = "ABSOLUTE"
    r.line_thickness = 1.0
    r.image_settings.file_format = "PNG"
    r.image_settings.color_mode = "RGBA"
    r.image_settings.color_depth = "8"
    r.use_compositing = False
    r.use_sequencer = False
    if args.threads > 0:
        r.threads_mode = "FIXED"
        r.threads = args.threads
    scene.view_settings.view_transform = "Standard"
    if args.engine == "CYCLES":
        c = scene.cycles
        c.device = "CPU"
        c.samples = 1
        c.use_adaptive_sampling = False
        c.use_denoising = False
        c.max_bounces = 0
        c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = c.volume_bounces = 0
        c.transparent_max_bounces = 0
    else:
        scene.eevee.taa_render_samples = 1
    vl = scene.view_layers[0]
    fs = vl.freestyle_settings
    fs.mode = "EDITOR"
    fs.use_smoothness = True
    fs.use_suggestive_contours = True
    fs.use_culling = False
    fs.use_ridges_and_valleys = False
    fs.use_material_boundaries = False
    fs.use_view_map_cache = False  # every render builds its view map, as every rdsr draw does
    fs.crease_angle = math.radians(134.43)  # Blender's default; creases are not selected anyway
    fs.sphere_radius = args.sphere_radius
    fs.kr_derivative_epsilon = args.kr_epsilon
    fs.as_render_pass = False
    while len(fs.linesets) > 1:
        fs.linesets.remove(fs.linesets[-1])
    ls = fs.linesets[0] if len(fs.linesets) else fs.linesets.new("lines")
    ls.select_by_visibility = True
    ls.visibility = "VISIBLE"
    ls.select_by_edge_types = True
    ls.select_by_face_marks = ls.select_by_collection = ls.select_by_image_border = False
    ls.edge_type_combination = "OR"
    ls.edge_type_negation = "INCLUSIVE"
    for name in ("border", "crease", "ridge_valley", "material_boundary", "contour", "external_contour",
                 "edge_mark"):
        setattr(ls, f"select_{name}", False)
    ls.select_silhouette = args.lines in ("all", "contours")
    ls.select_suggestive_contour = args.lines in ("all", "suggestive")
    st = ls.linestyle or bpy.data.linestyles.new("lines")
    ls.linestyle = st
    for mods in (st.color_modifiers, st.alpha_modifiers, st.thickness_modifiers, st.geometry_modifiers):
        for m in list(mods):
            mods.remove(m)
    st.color = (0.0, 0.0, 0.0)
    st.alpha = 1.0
    st.thickness = args.line_width
    st.thickness_position = "CENTER"
    st.caps = "BUTT"
    st.chaining = "PLAIN"
    st.use_chain_count = False
    st.use_nodes = False
    return scene


def holdout_material():
    mat = bpy.data.materials.new("holdout")
    mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    hold = nt.nodes.new("ShaderNodeHoldout")
    nt.links.new(hold.outputs[0], out.inputs["Surface"])
    return mat


def load_mesh(scene, path, mat):
    for o in list(scene.collection.objects):
        if o.type == "MESH":
            bpy.data.objects.remove(o, do_unlink=True)
    verts, faces = read_off(path)
    me = bpy.data.meshes.new("mesh")
    me.from_pydata(verts, [], faces)
    me.validate(clean_customdata=False)
    me.update()
    me.polygons.foreach_set("use_smooth", [True] * len(me.polygons))
    me.materials.append(mat)
    ob = bpy.data.objects.new("mesh", me)
    scene.collection.objects.link(ob)
    return ob


def camera_object(scene):
    cam = bpy.data.cameras.new("camera")
    ob = bpy.data.objects.new("camera", cam)
    scene.collection.objects.link(ob)
    scene.camera = ob
    return ob


def set_camera(scene, ob, c):
    p, t, up = Vector(c["position"]), Vector(c["target"]), Vector(c["up"])
    back = (p - t).normalized()  # the camera's +z (it looks down -z)
    right = up.cross(back).normalized()
    upv = back.cross(right)
    m = Matrix(((right.x, upv.x, back.x, p.x), (right.y, upv.y, back.y, p.y), (right.z, upv.z, back.z, p.z),
                (0.0, 0.0, 0.0, 1.0)))
    ob.matrix_world = m
    cam = ob.data
    cam.type = "PERSP"
    cam.sensor_fit = "VERTICAL"
    cam.angle_y = math.radians(c["fov_y_deg"])
    cam.shift_x = cam.shift_y = 0.0
    cam.clip_start = 0.01
    cam.clip_end = 1000.0
    scene.render.resolution_x = int(c["width"])
    scene.render.resolution_y = int(c["height"])


def main():
    args = parse_args()
    jobs = json.load(open(args.jobs))
    for j in jobs:
        if isinstance(j["camera"], str):
            j["camera"] = json.load(open(j["camera"]))
    scene = setup_scene(args)
    mat = holdout_material()
    cam = camera_object(scene)
    results = []
    loaded = None
    warm = args.warmup
    for j in jobs:
        if j["mesh"] != loaded:
            t = time.perf_counter()
            load_mesh(scene, j["mesh"], mat)
            t_load = time.perf_counter() - t
            loaded = j["mesh"]
        else:
            t_load = 0.0
        set_camera(scene, cam, j["camera"])
        for _ in range(warm):
            bpy.ops.render.render(write_still=False)
        warm = 0
        times = []
        for _ in range(max(args.repeat, 1)):
            t = time.perf_counter()
            bpy.ops.render.render(write_still=False)
            times.append(time.perf_counter() - t)
        t = time.perf_counter()
        bpy.data.images["Render Result"].save_render(j["out"], scene=scene)
        t_save = time.perf_counter() - t
        results.append({"mesh": j["mesh"], "out": j["out"], "render_s": times, "load_s": t_load, "save_s": t_save})
        print(f"freestyle: {j['mesh']} -> {j['out']}: {1e3 * min(times):.1f} ms (min of {len(times)})", flush=True)
    with open(args.times, "w") as fh:
        json.dump({"blender": bpy.app.version_string, "engine": args.engine, "threads": args.threads,
                   "repeat": args.repeat, "results": results}, fh, indent=1)


if __name__ == "__main__":
    main()
