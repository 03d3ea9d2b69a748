"""Our render stage against Mitsuba 3 (an independent ray tracer) on the
psb-sample collection: for every object, three samples (level 0 view 0,
level 1 view 16, level 2 view 35: all three viewpoints, three up vectors and
the three object scales) re-rendered by Mitsuba from the cameras and level
mesh recorded in the sample's JSON:

* the front mask and the rasterised silhouettes (top or bottom camera for
  each sample, all five rasterised ones for the last): <= 0.1% of pixels
  differ from Mitsuba's hit mask;
* the normal map: mean angle to Mitsuba's camera-space shading normal
  < 0.5 degrees over the pixels both call foreground (RGB8 quantisation
  alone is ~0.2 degrees);
* depth: mean absolute error (world units) over the common foreground
  < 1e-3.

Mitsuba's camera conventions are first checked on a closed-form scene
(mitsuba_render.check_conventions). Skipped when mitsuba is not installed.
"""

import time

import numpy as np
import pytest

import mitsuba_render as M
from conftest import load_json, run

if M.mi is None:
    pytest.skip(f"mitsuba cannot be imported ({M.IMPORT_ERROR}); `pip install -r tests/requirements.txt`",
                allow_module_level=True)
pytest.importorskip("PIL", reason="pillow (PNG decoder) missing; `pip install -r tests/requirements.txt`")

# (level, view, rasterised silhouettes compared)
PICKS = [(0, 0, (4,)), (1, 16, (5,)), (2, 35, (1, 2, 3, 4, 5))]
MAX_MASK_MISMATCH = 1e-3  # fraction of pixels
MAX_NORMAL_MEAN_DEG = 0.5
MAX_DEPTH_MAE = 1e-3


def test_mitsuba_camera_conventions(variant, tmp_path):
    figs = M.check_conventions(tmp_path)
    print("\nMitsuba convention check:", figs)


def compare_sample(out, sample, scenes):
    """Figures of one sample: rows of (image, mismatch fraction, normal mean
    angle, depth MAE) for the front view and each compared silhouette."""
    meta = sample["json"]
    key = (meta["level_mesh"], meta["object_scale"])
    if key not in scenes:
        scenes[key] = M.load_scene([M.mesh_dict(out / meta["level_mesh"], meta["object_scale"])])
    scene = scenes[key]
    front = meta["front"]
    hit, z, n = M.render(scene, front)
    mask = sample["mask.png"] > 127
    assert (sample["sil0.png"] == sample["mask.png"]).all(), meta["key"]
    both = mask & hit
    ours_n = M.decode_normal(sample["normal.png"])
    ours_z = M.decode_depth(sample["depth.png"], meta["depth"])
    assert ((sample["depth.png"] > 0) == mask).all() and ((sample["normal.png"].max(-1) > 0) | ~mask).all()
    rows = [{
        "image": "front",
        "mismatch": float((mask != hit).mean()),
        "mismatch_px": int((mask != hit).sum()),
        "normal_deg": float(M.angle_deg(ours_n[both], n[both]).mean()) if both.any() else 0.0,
        "normal_p99_deg": float(np.percentile(M.angle_deg(ours_n[both], n[both]), 99)) if both.any() else 0.0,
        "normal_gt5": int((M.angle_deg(ours_n[both], n[both]) > 5).sum()),
        "depth_mae": float(np.abs(ours_z[both] - z[both]).mean()) if both.any() else 0.0,
        "pixels": int(mask.sum()),
    }]
    for s in sample["sils"]:
        cam = meta["silhouettes"][s]
        hit_s, _, _ = M.render(scene, cam)
        ours_s = sample[f"sil{s}.png"] > 127
        rows.append({"image": f"sil{s}", "mismatch": float((ours_s != hit_s).mean()),
                     "mismatch_px": int((ours_s != hit_s).sum()), "pixels": int(ours_s.sum())})
    return rows


def test_render_against_mitsuba(variant, psb_sample_out):
    out = psb_sample_out
    t0 = time.time()
    run("rdsr-render", "run", "--out", out, "--quiet")
    t_render = time.time() - t0
    objects = load_json(out / "objects.json")["objects"]
    assert len(objects) == 19
    scenes = {}
    table = []
    t0 = time.time()
    for o in objects:
        shard = out / "shards" / o["split"] / f"{o['object']}.tar"
        keys = {f"{o['object']}_l{lv}_v{v:02d}": sils for lv, v, sils in PICKS}
        samples = M.read_samples(shard, set(keys))
        assert set(samples) == set(keys), (shard, sorted(samples))
        rows = []
        for k, sils in keys.items():
            samples[k]["sils"] = sils
            for r in compare_sample(out, samples[k], scenes):
                rows.append({**r, "key": k})
        scenes.clear()
        front = [r for r in rows if r["image"] == "front"]
        sil = [r for r in rows if r["image"] != "front"]
        table.append({
            "object": o["object"],
            "renders": len(rows),
            "mask": max(r["mismatch"] for r in front),
            "mask_px": max(r["mismatch_px"] for r in front),
            "sil": max(r["mismatch"] for r in sil),
            "sil_worst": max(sil, key=lambda r: r["mismatch"]),
            "normal": max(r["normal_deg"] for r in front),
            "normal_p99": max(r["normal_p99_deg"] for r in front),
            "normal_gt5": sum(r["normal_gt5"] for r in front),
            "depth": max(r["depth_mae"] for r in front),
            "pixels": min(r["pixels"] for r in front),
        })
    t_mi = time.time() - t0
    print(f"\nrdsr-render on {len(objects)} objects: {t_render:.1f} s; Mitsuba ({variant}) "
          f"{sum(r['renders'] for r in table)} renders + compare: {t_mi:.1f} s")
    print("(mismatch: pixels of 128x128 where our mask/silhouette and Mitsuba's hit mask differ; "
          "normal and depth over the pixels both call foreground; depth in world units)")
    print("| object | renders | mask mismatch (worst) | silhouette mismatch (worst, image) "
          "| normal mean angle (worst) | normal p99 angle | normal pixels > 5 deg | depth MAE (worst) "
          "| min front pixels |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in table:
        w = r["sil_worst"]
        print(f"| {r['object']} | {r['renders']} | {r['mask_px']} px ({100 * r['mask']:.3f}%) "
              f"| {w['mismatch_px']} px ({100 * r['sil']:.3f}%, {w['key'][-7:]} {w['image']}) "
              f"| {r['normal']:.3f} deg | {r['normal_p99']:.2f} deg | {r['normal_gt5']} | {r['depth']:.2e} "
              f"| {r['pixels']} |")
    print(f"| **worst** | | {100 * max(r['mask'] for r in table):.3f}% | {100 * max(r['sil'] for r in table):.3f}% "
          f"| {max(r['normal'] for r in table):.3f} deg | {max(r['normal_p99'] for r in table):.2f} deg "
          f"| {sum(r['normal_gt5'] for r in table)} (total) | {max(r['depth'] for r in table):.2e} | |")
    bad = [(r["object"], k) for r in table for k, lim in
           [("mask", MAX_MASK_MISMATCH), ("sil", MAX_MASK_MISMATCH), ("normal", MAX_NORMAL_MEAN_DEG),
            ("depth", MAX_DEPTH_MAE)] if r[k] > lim]
    assert not bad, bad
