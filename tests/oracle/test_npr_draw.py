"""Behaviour of `rdsr-npr draw` as a command: the PNG and SVG it writes on
OFF, OBJ and PLY meshes (pixel values, size, camera convention against an
independent projection, line subsets) and its refusal of bad meshes and
bad cameras (non-zero exit, a message naming the file, no output left)."""

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image
from scipy.ndimage import binary_dilation, distance_transform_edt
from scipy.spatial import cKDTree

from conftest import PSB_SAMPLE, SHARED, need, read_off, run

MESH = PSB_SAMPLE / "52.off"  # Glasses: 1554 vertices, thin parts, many contours
SPOT = SHARED / "data" / "extra-meshes" / "spot" / "spot_low_resolution.obj"  # OBJ with `f a//n` faces
SQUARE = np.ones((3, 3), bool)


def fit_camera(v, width=160, height=120, direction=(0.45, 0.35, 1.0), up=(0.0, 1.0, 0.0), offset=(0.15, -0.1)):
    """A camera looking at the mesh (bounding-sphere centre c, radius r) from
    3 r away, with the target moved off the centre by `offset` x r along the
    image's right and up axes, so that the object lies off-centre and a
    flipped row or column would show."""
    c = (v.max(0) + v.min(0)) / 2
    r = np.linalg.norm(v - c, axis=1).max()
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    fwd = -d
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    upv = np.cross(right, fwd)
    target = c + r * (offset[0] * right + offset[1] * upv)
    return {"position": list(target + 3 * r * d), "target": list(target), "up": list(up), "fov_y_deg": 50.0,
            "width": width, "height": height}


def project(v, cam):
    """Pixel (column, row) of points under DESIGN.md section 3's pinhole camera
    (square pixels, row 0 at the top, pixel centres at +0.5)."""
    p, t = np.asarray(cam["position"]), np.asarray(cam["target"])
    fwd = (t - p) / np.linalg.norm(t - p)
    right = np.cross(fwd, cam["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    q = v - p
    x, y, z = q @ right, q @ up, q @ fwd
    w, h = cam["width"], cam["height"]
    tan = np.tan(np.radians(cam["fov_y_deg"]) / 2)
    col = (x / (z * tan * w / h) + 1) / 2 * w
    row = (1 - y / (z * tan)) / 2 * h
    return col, row


def draw(tmp, mesh, cam, lines="all", svg=False, name=None):
    name = name or f"{Path(mesh).stem}-{lines}"
    cam_path = tmp / f"{name}.camera.json"
    cam_path.write_text(json.dumps(cam))
    out = tmp / f"{name}.png"
    args = ["rdsr-npr", "draw", mesh, "--camera", cam_path, "--out", out, "--lines", lines]
    if svg:
        args += ["--svg", tmp / f"{name}.svg"]
    p = run(*args)
    assert re.search(r"[\d.]+ ms in all = read [\d.]+ \+ prepare [\d.]+ \+ draw [\d.]+ \(\+ write\), medians of 1;", p.stdout + p.stderr), p.stdout + p.stderr
    img = Image.open(out)
    assert img.mode == "L", img.mode
    assert img.size == (cam["width"], cam["height"]), (img.size, cam)
    a = np.asarray(img)
    assert set(np.unique(a)) <= {0, 255}, np.unique(a)
    return a > 0


@pytest.fixture(scope="module")
def glasses():
    need(MESH)
    v, f = read_off(MESH)
    return v, f, fit_camera(v)


@pytest.fixture(scope="module")
def variants(glasses, tmp_path_factory):
    """The glasses as OFF (the original) and as trimesh's OBJ, binary PLY and ASCII PLY."""
    tmp = tmp_path_factory.mktemp("formats")
    v, f, _ = glasses
    m = trimesh.Trimesh(v, f, process=False)
    paths = {"off": MESH}
    for name, kw in [("obj", {}), ("ply", {"encoding": "binary"}), ("ascii.ply", {"encoding": "ascii"})]:
        paths[name] = tmp / f"glasses.{name}"
        m.export(paths[name], **kw)
    assert paths["ply"].read_bytes().startswith(b"ply\nformat binary_little_endian")
    assert paths["ascii.ply"].read_bytes().startswith(b"ply\nformat ascii")
    return paths


def test_draw_formats_png(glasses, variants, tmp_path):
    """Every format draws a non-empty binary PNG of the camera's size, whose
    lines span the mesh's projected extent (camera convention); the formats
    agree with each other (OBJ is written with 8 decimals, PLY as float32)."""
    v, _, cam = glasses
    col, row = project(v, cam)
    imgs = {}
    for name, path in variants.items():
        a = draw(tmp_path, path, cam, name=f"glasses-{name}")
        assert a.sum() > 100, (name, a.sum())
        rr, cc = np.nonzero(a)
        # The projected extremes of a closed mesh are silhouette points: the
        # lines reach them (within 2 pixels) and nothing is drawn beyond them.
        got = (cc.min(), cc.max() + 1, rr.min(), rr.max() + 1)
        want = (col.min(), col.max(), row.min(), row.max())
        assert np.allclose(got, want, atol=2.0), (name, got, want)
        imgs[name] = a
    ref = imgs["off"]
    for name, a in imgs.items():
        assert not (a & ~binary_dilation(ref, SQUARE)).any() and not (ref & ~binary_dilation(a, SQUARE)).any(), name


def test_draw_obj_with_normals_square(tmp_path):
    """A native OBJ (faces `a//n`), at the dataset's 128x128 with another up vector."""
    need(SPOT)
    m = trimesh.load(SPOT, process=False, force="mesh")
    cam = fit_camera(np.asarray(m.vertices), 128, 128, direction=(-1.0, 0.3, 0.6), up=(0.0, 0.0, 1.0))
    a = draw(tmp_path, SPOT, cam)
    col, row = project(np.asarray(m.vertices), cam)
    rr, cc = np.nonzero(a)
    assert a.sum() > 100
    assert np.allclose((cc.min(), cc.max() + 1, rr.min(), rr.max() + 1),
                       (col.min(), col.max(), row.min(), row.max()), atol=2.0)


def test_lines_subsets(glasses, tmp_path):
    """contours and suggestive are each drawn within all (dilated by one
    pixel), and all within their union (dilated by one pixel)."""
    _, _, cam = glasses
    a = {k: draw(tmp_path, MESH, cam, lines=k) for k in ("all", "contours", "suggestive")}
    grown = binary_dilation(a["all"], SQUARE)
    for k in ("contours", "suggestive"):
        outside = a[k] & ~grown
        assert not outside.any(), (k, int(outside.sum()), int(a[k].sum()))
    assert a["contours"].sum() > 50 and a["suggestive"].any(), {k: int(x.sum()) for k, x in a.items()}
    assert a["contours"].sum() < a["all"].sum(), {k: int(x.sum()) for k, x in a.items()}
    union = binary_dilation(a["contours"] | a["suggestive"], SQUARE)
    assert not (a["all"] & ~union).any()


def test_svg_polylines(glasses, tmp_path):
    """--svg writes an SVG of the camera's size with polylines inside the
    image; its lines and the PNG's are the same drawing: the polylines' points
    lie on the PNG's line pixels, and the PNG's line pixels lie along the
    polylines (within 1.5 pixels, SVG user units = pixels, y down)."""
    _, _, cam = glasses
    a = draw(tmp_path, MESH, cam, svg=True, name="glasses-svg")
    root = ET.parse(tmp_path / "glasses-svg.svg").getroot()
    assert root.tag.endswith("svg"), root.tag
    assert float(root.get("width")) == cam["width"] and float(root.get("height")) == cam["height"]
    polylines = [e for e in root.iter() if e.tag.endswith("polyline")]
    assert polylines
    dense = []
    for e in polylines:
        xy = np.array([[float(c) for c in p.split(",")] for p in e.get("points").split()])
        assert len(xy) >= 2
        for p0, p1 in zip(xy[:-1], xy[1:]):
            n = max(int(np.ceil(np.linalg.norm(p1 - p0) / 0.25)), 1)
            dense.append(p0 + (p1 - p0) * np.linspace(0, 1, n + 1)[:, None])
    pts = np.vstack(dense)
    assert (pts[:, 0] >= 0).all() and (pts[:, 0] <= cam["width"]).all()
    assert (pts[:, 1] >= 0).all() and (pts[:, 1] <= cam["height"]).all()
    # SVG points on the PNG: distance of the point's pixel centre to the nearest line pixel.
    dist = distance_transform_edt(~a)
    c = np.clip(np.floor(pts[:, 0]).astype(int), 0, cam["width"] - 1)
    r = np.clip(np.floor(pts[:, 1]).astype(int), 0, cam["height"] - 1)
    far = dist[r, c] > 1.5
    assert far.mean() < 0.02, (far.mean(), len(pts))
    # PNG line pixels on the SVG: distance of each line pixel's centre to the polylines.
    rr, cc = np.nonzero(a)
    d, _ = cKDTree(pts).query(np.stack([cc + 0.5, rr + 0.5], 1))
    assert (d > 1.5).mean() < 0.02, ((d > 1.5).mean(), len(d))


# --- refusals ----------------------------------------------------------------------


def bad_meshes(tmp):
    rng = np.random.default_rng(7)
    m = {
        "garbage.off": rng.integers(0, 256, 4000, dtype=np.uint8).tobytes(),
        "garbage.ply": b"ply\nformat binary_little_endian 1.0\n" + rng.integers(0, 256, 4000, dtype=np.uint8).tobytes(),
        "garbage.obj": rng.integers(0, 256, 4000, dtype=np.uint8).tobytes(),
        "empty.off": b"",
        "empty.obj": b"",
        "empty.ply": b"",
        "nan.off": b"OFF\n4 4 0\n0 0 0\n1 0 0\n0 nan 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n",
        "nan.obj": b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 NaN\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
        "index.off": b"OFF\n4 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 9\n3 1 2 3\n",
    }
    paths = []
    for name, data in m.items():
        (tmp / name).write_bytes(data)
        paths.append(tmp / name)
    return paths


def bad_cameras(tmp, good):
    cams = {}
    missing = dict(good)
    del missing["fov_y_deg"]
    cams["missing-field.json"] = json.dumps(missing)
    cams["same-position.json"] = json.dumps({**good, "position": good["target"]})
    cams["fov-zero.json"] = json.dumps({**good, "fov_y_deg": 0})
    cams["width-zero.json"] = json.dumps({**good, "width": 0})
    cams["not-json.json"] = "this is not a camera {"
    cams["up-parallel.json"] = json.dumps({**good, "up": list(np.subtract(good["target"], good["position"]))})
    paths = []
    for name, text in cams.items():
        (tmp / name).write_text(text)
        paths.append(tmp / name)
    return paths


def refuse(tmp, mesh, camera, blamed):
    out_dir = tmp / f"out-{Path(mesh).name}-{Path(camera).name}"
    out_dir.mkdir()
    # The SVG goes to a folder that does not exist yet: draw creates it for a good
    # drawing, and must not leave it behind for a refused one.
    p = run("rdsr-npr", "draw", mesh, "--camera", camera, "--out", out_dir / "o.png", "--svg",
            out_dir / "svg" / "o.svg", check=False)
    msg = p.stdout + p.stderr
    assert p.returncode != 0, (mesh, camera, msg)
    assert str(blamed) in msg or Path(blamed).name in msg, (blamed, msg)
    assert "panicked" not in msg, msg
    left = sorted(x.name for x in out_dir.iterdir())
    assert not left, (mesh, camera, left)
    return msg.strip()


def test_bad_mesh_refused(glasses, tmp_path):
    _, _, cam = glasses
    good = tmp_path / "good.json"
    good.write_text(json.dumps(cam))
    msgs = [refuse(tmp_path, m, good, m) for m in bad_meshes(tmp_path)]
    msgs.append(refuse(tmp_path, tmp_path / "absent.off", good, tmp_path / "absent.off"))
    print("\n" + "\n".join(msgs))


def test_bad_camera_refused(glasses, tmp_path):
    _, _, cam = glasses
    msgs = [refuse(tmp_path, MESH, c, c) for c in bad_cameras(tmp_path, cam)]
    msgs.append(refuse(tmp_path, MESH, tmp_path / "absent.json", tmp_path / "absent.json"))
    print("\n" + "\n".join(msgs))
