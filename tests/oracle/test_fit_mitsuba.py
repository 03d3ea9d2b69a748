"""`rdsr-train fit` checked by an independent renderer: the written
`fit.obj` (in the front camera's frame) rendered by Mitsuba 3 with the six
fixed cameras of DESIGN.md section 6 against the shard's `sil0..5`.

The sample is the one of the issue that found the soft union's shrinkage:
psb-sample 398 as `fourleg/398.off` with 175 as `teddy/175.off` beside it,
key `fourleg-398_l1_v13`. With the antialiased outline the fitted mesh
must reach a six-view IoU >= 0.90 in Mitsuba's hit masks with its pixel
count within 3% of the target's (with SoftRas' union at sigma 1e-4 it
covered 78% of the target's pixels, IoU 0.754). Our own hard rasteriser
(`fit.csv`) must agree with Mitsuba's figures.
"""

import csv
import shutil

import numpy as np
import pytest

import mitsuba_render as M
from conftest import PSB_SAMPLE, need, run

if M.mi is None:
    pytest.skip(f"mitsuba cannot be imported ({M.IMPORT_ERROR}); `pip install -r tests/requirements.txt`",
                allow_module_level=True)
pytest.importorskip("PIL", reason="pillow (PNG decoder) missing; `pip install -r tests/requirements.txt`")

KEY = "fourleg-398_l1_v13"
STEPS = 300

# DESIGN.md section 6: the six cameras of every sample in the front camera's frame.
FRAME_CAMERAS = [
    ([0, 0, 3], [0, 1, 0]),
    ([0, 0, -3], [0, 1, 0]),
    ([-3, 0, 0], [0, 1, 0]),
    ([3, 0, 0], [0, 1, 0]),
    ([0, 3, 0], [0, 0, -1]),
    ([0, -3, 0], [0, 0, 1]),
]


def test_fit_obj_has_the_targets_size_in_mitsuba(variant, tmp_path):
    need(PSB_SAMPLE)
    col = tmp_path / "col"
    for cat, mesh in (("fourleg", "398.off"), ("teddy", "175.off")):
        (col / cat).mkdir(parents=True)
        shutil.copy(PSB_SAMPLE / mesh, col / cat / mesh)
    out = tmp_path / "out"
    run("rdsr-prep", "run", "--collection", col, "--out", out, "--quiet")
    run("rdsr-views", "run", "--out", out, "--quiet")
    run("rdsr-render", "run", "--out", out, "--object", "fourleg-398", "--quiet")
    run("rdsr-render", "manifest", "--out", out)
    fit = tmp_path / "fit"
    run("rdsr-train", "fit", "--shards", out / "shards", "--key", KEY, "--out", fit, "--steps", STEPS, "--quiet")

    shard = next((out / "shards").glob("*/fourleg-398.tar"))
    sample = M.read_samples(shard, keys={KEY})[KEY]
    targets = [sample[f"sil{k}.png"] > 127 for k in range(6)]
    w, h = targets[0].shape[1], targets[0].shape[0]

    # fit.obj is a plain v/f OBJ in the front camera's frame; Mitsuba reads it itself.
    scene = M.load_scene([{"type": "obj", "filename": str(fit / "fit.obj"), "face_normals": True,
                           "bsdf": {"type": "diffuse"}}])
    ious, ratios = [], []
    for (pos, up), target in zip(FRAME_CAMERAS, targets):
        cam = {"position": pos, "target": [0, 0, 0], "up": up, "fov_y_deg": 50.0, "width": w, "height": h}
        hit, _, _ = M.render(scene, cam)
        inter, union = np.logical_and(hit, target).sum(), np.logical_or(hit, target).sum()
        ious.append(inter / max(union, 1))
        ratios.append(hit.sum() / max(target.sum(), 1))
    iou = float(np.mean(ious))
    ratio = float(np.sum([r * t.sum() for r, t in zip(ratios, targets)]) / sum(t.sum() for t in targets))
    last = list(csv.DictReader(open(fit / "fit.csv")))[-1]
    print(f"\n{KEY}: Mitsuba six-view IoU {iou:.3f} (per view {np.round(ious, 3).tolist()}), "
          f"{100 * ratio:.1f}% of the target's pixels; fit.csv (our z-buffer) IoU {float(last['iou']):.3f}, "
          f"{100 * float(last['pixel_ratio']):.1f}%")
    assert iou >= 0.90, f"Mitsuba six-view IoU {iou:.3f}"
    assert abs(ratio - 1) <= 0.03, f"the fit has {100 * ratio:.1f}% of the target's pixels in Mitsuba"
    # Our hard silhouettes of the same mesh say the same (the written OBJ is f32, as the fit).
    assert abs(float(last["iou"]) - iou) < 0.01
    assert abs(float(last["pixel_ratio"]) - ratio) < 0.01
