"""The shipped model (`models/fourleg-cpu`) measured with outside tools:
`rdsr-eval --save-meshes` on a Princeton four-legs object of the model's
test split (PSB 385, which it never saw in training), and then the saved
prediction and ground truth, both in the front frame, measured again:

* the six-view silhouettes by Mitsuba 3 (hit masks at pixel centres, the
  fixed cameras of DESIGN.md section 6) against rdsr-eval's `iou_*`;
* Chamfer-L2 from trimesh's surface samples and closest points against
  rdsr-eval's `chamfer_l2` (another sampling, so within a tolerance);
* the front mask IoU in Mitsuba must hold the level `make test` asserts
  in Rust (>= 0.90 with the default refinement).
"""

import csv
import zipfile

import numpy as np
import pytest
import trimesh

import mitsuba_render as M
from conftest import PSB_ZIP, ROOT, load_json, need, run

if M.mi is None:
    pytest.skip(f"mitsuba cannot be imported ({M.IMPORT_ERROR}); `pip install -r tests/requirements.txt`",
                allow_module_level=True)

MODEL = ROOT / "models" / "fourleg-cpu"
OBJECT = 385
# DESIGN.md section 6: the six cameras of every sample in the front camera's frame (rdsr-eval's order).
FRAME_CAMERAS = [
    ("front", [0, 0, 3], [0, 1, 0]),
    ("back", [0, 0, -3], [0, 1, 0]),
    ("left", [-3, 0, 0], [0, 1, 0]),
    ("right", [3, 0, 0], [0, 1, 0]),
    ("top", [0, 3, 0], [0, 0, -1]),
    ("bottom", [0, -3, 0], [0, 0, 1]),
]


def chamfer_trimesh(pred, gt, n=20000, seed=0):
    """Sum of the two mean squared closest-point distances, trimesh's samples."""
    total = 0.0
    for a, b in ((pred, gt), (gt, pred)):
        pts, _ = trimesh.sample.sample_surface(a, n, seed=seed)
        _, dist, _ = trimesh.proximity.closest_point(b, pts)
        total += float(np.mean(dist**2))
    return total


def test_shipped_model_figures_hold_in_mitsuba_and_trimesh(variant, tmp_path):
    need(PSB_ZIP)
    assert (MODEL / "run.json").is_file(), f"{MODEL}: the shipped model is missing"
    col = tmp_path / "col" / "fourleg"
    col.mkdir(parents=True)
    with zipfile.ZipFile(PSB_ZIP) as z:
        (col / f"{OBJECT}.off").write_bytes(z.read(f"MeshsegBenchmark-1.0/data/off/{OBJECT}.off"))
    out = tmp_path / "out"
    run("rdsr-prep", "run", "--collection", tmp_path / "col", "--out", out, "--quiet")
    run("rdsr-views", "run", "--out", out, "--quiet")
    run("rdsr-npr", "run", "--out", out, "--config", ROOT / "configs" / "npr.toml", "--quiet")
    run("rdsr-render", "run", "--out", out, "--quiet")
    run("rdsr-render", "manifest", "--out", out)
    key = f"fourleg-{OBJECT}"
    split = load_json(out / "split.json")["assignments"][key]
    ev = tmp_path / "eval"
    # Six views of the unsmoothed level, with the default refinement (100 steps).
    run("rdsr-eval", "--shards", out / "shards", "--split", split, "--method", "sdnet", "--model", MODEL,
        "--levels", "0", "--every", "6", "--points", "4000", "--save-meshes", "--quiet", "--out", ev)
    rows = list(csv.DictReader(open(ev / "samples.csv")))
    assert len(rows) == 6, rows
    fronts = []
    for r in rows:
        pred = trimesh.load(ev / "meshes" / f"{r['key']}.obj", process=False)
        gt = trimesh.load(ev / "meshes" / f"{r['key']}.gt.obj", process=False)
        assert pred.is_watertight, f"{r['key']}: the prediction is not closed"
        scenes = [M.load_scene([{"type": "obj", "filename": str(ev / "meshes" / f"{r['key']}{s}.obj"),
                                 "face_normals": True, "bsdf": {"type": "diffuse"}}]) for s in ("", ".gt")]
        ious = []
        for name, pos, up in FRAME_CAMERAS:
            cam = {"position": pos, "target": [0, 0, 0], "up": up, "fov_y_deg": 50.0, "width": 128, "height": 128}
            hp, hg = (M.render(s, cam)[0] for s in scenes)
            iou = np.logical_and(hp, hg).sum() / max(np.logical_or(hp, hg).sum(), 1)
            ious.append(iou)
            assert abs(iou - float(r[f"iou_{name}"])) < 0.01, f"{r['key']} {name}: Mitsuba {iou:.4f}, rdsr-eval {r[f'iou_{name}']}"
        fronts.append(ious[0])
        ch = chamfer_trimesh(pred, gt)
        ours = float(r["chamfer_l2"])
        print(f"{r['key']}: Mitsuba IoU front {ious[0]:.3f}, six-view {np.mean(ious):.3f} (rdsr-eval {float(r['iou_mean']):.3f}); "
              f"Chamfer-L2 trimesh {ch:.5f}, rdsr-eval {ours:.5f}")
        assert abs(ch / ours - 1) < 0.10, f"{r['key']}: Chamfer-L2 trimesh {ch:.5f}, rdsr-eval {ours:.5f}"
    assert np.mean(fronts) >= 0.90, f"mean front IoU in Mitsuba {np.mean(fronts):.3f}"
