"""Mitsuba 3 as an independent reference renderer for our front views
(mask, camera-space shading normals, depth) and silhouettes; shared by
tests/oracle/test_render_mitsuba.py and tests/bench/render_bench.py.

Conventions (checked by `check_conventions`, which the test runs first):

* Sensor: `perspective`, `to_world = look_at(position, target, up)`,
  `fov = fov_y_deg` with `fov_axis = "y"`, `hdrfilm` width x height with a
  `box` reconstruction filter, `stratified` sampler, 1 sample, `jitter`
  off: one ray through each pixel centre. Mitsuba's look_at puts local +x
  on the camera's *left*, and its film maps sample x = 0 to local +x, so
  film pixel (0, 0) is the top-left and columns go right: the same image
  as ours (DESIGN.md section 3), no flip needed.
* `aov` integrator, `dd:depth,nn:sh_normal`. `depth` is `si.t`, the
  distance along the unit ray measured from the ray origin, and the
  perspective sensor starts its rays on the near plane
  (`o = eye + d * near / d_z`), so the camera-space depth along -z is
  `z = t * cos + near`, `cos = d_z` of the pixel's unit camera-space ray.
  A miss gives depth 0 (the hit mask is `depth > 0`).
* `sh_normal` is the interpolated, normalised vertex normal in world
  space; our maps hold it in camera space: `n_cam = R n_world` with `R`
  the rotation rows of the sample's `world_to_camera`.
* The mesh is the level PLY (Mitsuba's own PLY reader: it reads the stored
  float nx ny nz vertex normals; `face_normals` false), with
  `to_world = scale(object_scale)` about the origin.
"""

import io
import json
import os
import tarfile
from pathlib import Path

import numpy as np

try:
    import mitsuba as mi
    import drjit as dr
except Exception as e:  # pragma: no cover - reported by the callers
    mi = None
    IMPORT_ERROR = f"{type(e).__name__}: {e}"
else:
    IMPORT_ERROR = None

NEAR_CLIP = 1e-2
FAR_CLIP = 100.0
AOVS = "dd:depth,nn:sh_normal"
VARIANT = None


def set_variant(prefer=("llvm_ad_rgb", "scalar_rgb")):
    """The first variant of `prefer` that works here (the LLVM one needs
    libLLVM at run time; `RDSR_MITSUBA_VARIANT=scalar_rgb` forces one);
    returns its name."""
    global VARIANT
    if mi is None:
        raise RuntimeError(f"mitsuba cannot be imported: {IMPORT_ERROR}")
    if VARIANT is not None:
        return VARIANT
    if os.environ.get("RDSR_MITSUBA_VARIANT"):
        prefer = (os.environ["RDSR_MITSUBA_VARIANT"],)
    errors = []
    for v in prefer:
        if v not in mi.variants():
            errors.append(f"{v}: not built")
            continue
        try:
            mi.set_variant(v)
            if v.startswith("llvm") and not dr.has_backend(dr.JitBackend.LLVM):
                errors.append(f"{v}: no LLVM backend (libLLVM missing?)")
                continue
            # A tiny render proves the variant really runs (JIT included).
            s = load_scene([{"type": "sphere"}])
            mi.render(s, sensor=make_sensor(_probe_camera()), spp=1)
            VARIANT = v
            return v
        except Exception as e:  # try the next one
            errors.append(f"{v}: {type(e).__name__}: {e}")
    raise RuntimeError("no usable Mitsuba variant: " + "; ".join(errors))


def _probe_camera():
    return {"position": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_y_deg": 50.0,
            "width": 8, "height": 8}


def sensor_dict(cam):
    """Mitsuba sensor of one of our camera records (dict with position,
    target, up, fov_y_deg, width, height)."""
    return {
        "type": "perspective",
        "fov": float(cam["fov_y_deg"]),
        "fov_axis": "y",
        "near_clip": NEAR_CLIP,
        "far_clip": FAR_CLIP,
        "to_world": mi.ScalarTransform4f().look_at(
            origin=[float(x) for x in cam["position"]],
            target=[float(x) for x in cam["target"]],
            up=[float(x) for x in cam["up"]],
        ),
        "film": {
            "type": "hdrfilm",
            "width": int(cam["width"]),
            "height": int(cam["height"]),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
        },
        "sampler": {"type": "stratified", "sample_count": 1, "jitter": False},
    }


def make_sensor(cam):
    return mi.load_dict(sensor_dict(cam))


def mesh_dict(ply_path, scale):
    return {
        "type": "ply",
        "filename": str(ply_path),
        "face_normals": False,
        "to_world": mi.ScalarTransform4f().scale([float(scale)] * 3),
        "bsdf": {"type": "diffuse"},
    }


def load_scene(shapes, aovs=AOVS):
    """A scene of the given shape dicts with the AOV integrator."""
    d = {"type": "scene", "integrator": {"type": "aov", "aovs": aovs}}
    for k, s in enumerate(shapes):
        d[f"shape{k}"] = s
    return mi.load_dict(d)


def camera_rotation(cam):
    """The rows right, up, back (camera x, y, z in world space) of the camera.
    From `world_to_camera` when the record has it, else from the look-at."""
    if "world_to_camera" in cam:
        return np.asarray(cam["world_to_camera"], dtype=np.float64)[:3, :3]
    p, t, u = (np.asarray(cam[k], dtype=np.float64) for k in ("position", "target", "up"))
    f = (t - p) / np.linalg.norm(t - p)
    r = np.cross(f, u)
    r /= np.linalg.norm(r)
    return np.stack([r, np.cross(r, f), -f])


def pixel_rays(cam, offset=0.5):
    """Unit camera-space ray directions (h, w, 3) through the pixel centres,
    DESIGN.md section 3: (x t a, y t, -1), x = 2(j+0.5)/w-1, y = 1-2(i+0.5)/h
    (`offset` replaces the 0.5, for the convention check)."""
    w, h = int(cam["width"]), int(cam["height"])
    t = np.tan(np.radians(cam["fov_y_deg"]) / 2)
    x = 2 * (np.arange(w) + offset) / w - 1
    y = 1 - 2 * (np.arange(h) + offset) / h
    d = np.stack(np.broadcast_arrays(x[None, :] * t * w / h, y[:, None] * t, -np.ones((h, w))), axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def render(scene, cam, sensor=None):
    """Renders `scene` from our camera; returns (hit mask bool (h, w),
    camera-space depth along -z (h, w; 0 off the object), camera-space unit
    shading normals (h, w, 3))."""
    if sensor is None:
        sensor = make_sensor(cam)
    img = np.array(mi.render(scene, sensor=sensor, spp=1), dtype=np.float64)
    c = img.shape[-1]
    # The last four channels are the AOVs (dd.T, nn.X, nn.Y, nn.Z); Mitsuba
    # 3.9 returns only those (the RGB of the empty inner integrator is cut).
    t = img[..., c - 4]
    n_world = img[..., c - 3:]
    hit = t > 0
    cos = -pixel_rays(cam)[..., 2]
    z = np.where(hit, t * cos + NEAR_CLIP, 0.0)
    n_cam = n_world @ camera_rotation(cam).T
    nn = np.linalg.norm(n_cam, axis=-1, keepdims=True)
    n_cam = np.where(nn > 0, n_cam / np.maximum(nn, 1e-30), 0.0)
    return hit, z, n_cam


# --- our shards ----------------------------------------------------------------


def decode_png(data):
    from PIL import Image

    im = Image.open(io.BytesIO(data))
    im.load()
    a = np.array(im)
    if im.mode in ("I;16", "I;16B", "I"):
        a = a.astype(np.uint16)
    return a


def read_samples(shard, keys=None):
    """{key: {ext: decoded image or JSON dict}} of a shard (only `keys` when given)."""
    out = {}
    with tarfile.open(shard) as t:
        for m in t.getmembers():
            key, ext = m.name.split(".", 1)
            if keys is not None and key not in keys:
                continue
            data = t.extractfile(m).read()
            out.setdefault(key, {})[ext] = json.loads(data) if ext == "json" else decode_png(data)
    return out


def decode_depth(v, mapping):
    """Camera-space z of our L16 depth (NaN for background)."""
    z0, z1 = mapping["z_min"], mapping["z_max"]
    v = v.astype(np.float64)
    return np.where(v > 0, z0 + (v - 1) / 65534 * (z1 - z0), np.nan)


def decode_normal(rgb):
    n = rgb.astype(np.float64) / 255 * 2 - 1
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)


def angle_deg(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1, 1)))


# --- convention check ----------------------------------------------------------


def _write_ply(path, v, f, n):
    v = np.asarray(v, np.float32)
    n = np.asarray(n, np.float32)
    head = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(v)}\nproperty float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(f)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rec = np.zeros(len(f), dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]))
    rec["n"] = 3
    rec["i"] = f
    Path(path).write_bytes(head.encode() + np.hstack([v, n]).astype("<f4").tobytes() + rec.tobytes())


def check_conventions(tmpdir):
    """Renders an asymmetric scene -- a tilted plane (depth varying in x and
    y) and a small marker quad near the top-left of the view -- from an
    off-axis camera with a tilted up vector, and compares Mitsuba's
    depth, normals and hit pixels against the closed-form ray casts of our
    camera convention (pixel centres, (0,0) top-left). Returns a dict of
    figures; raises AssertionError on a convention mismatch."""
    tmpdir = Path(tmpdir)
    cam = {"position": [0.4, -0.3, 2.9], "target": [0.05, 0.02, -0.03], "up": [0.25, 1.0, 0.1],
           "fov_y_deg": 50.0, "width": 64, "height": 48}
    R = camera_rotation(cam)  # rows: right, up, back
    eye = np.asarray(cam["position"], float)
    # Tilted plane through the target with normal n (facing the camera).
    n = np.array([0.3, -0.4, 1.0])
    n /= np.linalg.norm(n)
    c = np.asarray(cam["target"], float)
    a = np.cross(n, [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    L = 20.0
    pv = [c + L * (sa * a + sb * b) for sa, sb in [(-1, -1), (1, -1), (1, 1), (-1, 1)]]
    _write_ply(tmpdir / "plane.ply", pv, [[0, 1, 2], [0, 2, 3]], [n] * 4)
    # Marker: a small quad in front of the plane towards the image's top-left
    # (camera -x, +y), its normal facing the camera.
    mc = eye + 2.0 * (R.T @ np.array([-0.45, 0.25, -1.0]) / np.linalg.norm([-0.45, 0.25, -1.0]))
    mn = R[2]
    ms = 0.15
    mv = [mc + ms * (sa * R[0] + sb * R[1]) for sa, sb in [(-1, -1), (1, -1), (1, 1), (-1, 1)]]
    _write_ply(tmpdir / "marker.ply", mv, [[0, 1, 2], [0, 2, 3]], [mn] * 4)
    scene = load_scene([mesh_dict(tmpdir / "plane.ply", 1.0), mesh_dict(tmpdir / "marker.ply", 1.0)])
    hit, z, ncam = render(scene, cam)
    def closed_form(d_cam):
        """Depth, normal and marker mask of our convention's rays `d_cam`."""
        d_world = d_cam @ R
        tm = ((mc - eye) @ mn) / (d_world @ mn)
        pm = eye + tm[..., None] * d_world - mc
        in_marker = (np.abs(pm @ R[0]) <= ms) & (np.abs(pm @ R[1]) <= ms) & (tm > 0)
        tp = ((c - eye) @ n) / (d_world @ n)
        t = np.where(in_marker, tm, tp)
        return t * -d_cam[..., 2], np.where(in_marker[..., None], R @ mn, R @ n), in_marker

    z_ref, n_ref, in_marker = closed_form(pixel_rays(cam))
    # What the same comparison gives for wrong conventions: it must be far
    # above the bounds asserted below for the check to mean anything.
    wrong = {}
    for name, d in [("mirrored_x", pixel_rays(cam) * [-1, 1, 1]), ("flipped_y", pixel_rays(cam) * [1, -1, 1]),
                    ("pixel_corner", pixel_rays(cam, 0.0))]:
        zw, _, mw = closed_form(d)
        wrong[name] = (float(np.abs(z - zw).max()), int(((np.abs(ncam - R @ mn).sum(-1) < 1e-3) != mw).sum()))
    figs = {
        "variant": VARIANT,
        "all_hit": bool(hit.all()),
        "marker_pixels_ours": int(in_marker.sum()),
        "marker_pixels_mitsuba": int((np.abs(ncam - R @ mn).sum(-1) < 1e-3).sum()),
        "marker_mismatch": int(((np.abs(ncam - R @ mn).sum(-1) < 1e-3) != in_marker).sum()),
        "depth_max_err": float(np.abs(z - z_ref).max()),
        "normal_max_err_deg": float(angle_deg(ncam, n_ref).max()),
        "wrong_conventions_depth_err_marker_mismatch": wrong,
    }
    # Mirrored / flipped / half-pixel-shifted alternatives would give errors
    # far above these bounds (the plane's depth changes by ~1e-2 per pixel).
    assert figs["all_hit"], figs
    assert figs["marker_pixels_ours"] > 20, figs
    assert figs["marker_mismatch"] <= 2, figs
    assert figs["depth_max_err"] < 2e-4, figs
    assert figs["normal_max_err_deg"] < 0.05, figs
    return figs
