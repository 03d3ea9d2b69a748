"""Normalisation and PCA against an independent numpy computation of the
same area-weighted quantities, on every psb-sample mesh."""

import numpy as np

from conftest import PSB_SAMPLE, face_areas_normals, load_json, read_off, read_ply


def reference(v, f):
    a, _ = face_areas_normals(v, f)
    tri = v[f]  # (F, 3, 3)
    centroid = (a[:, None] * tri.mean(axis=1)).sum(0) / a.sum()
    radius = np.linalg.norm(v - centroid, axis=1).max()
    x = (v - centroid) / radius
    t = x[f]
    s = t.sum(axis=1)
    # Exact second moment of each triangle: A/12 (sum v v^T + s s^T).
    m = np.einsum("fki,fkj->fij", t, t) + np.einsum("fi,fj->fij", s, s)
    aa = a / radius**2
    cov = (aa[:, None, None] * m).sum(0) / 12.0 / aa.sum()
    w, vec = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    return centroid, radius, w[order], vec[:, order].T


def test_normalisation_and_pca(psb_sample_out):
    objects = load_json(psb_sample_out / "objects.json")["objects"]
    assert len(objects) == 19
    worst = dict(center=0.0, radius=0.0, axis=0.0)
    for o in objects:
        v, f = read_off(PSB_SAMPLE / o["path"])
        c, r, w, axes = reference(v, f)
        meta = load_json(psb_sample_out / "prep" / o["object"] / "meta.json")
        n = meta["normalisation"]
        worst["center"] = max(worst["center"], np.abs(np.array(n["center"]) - c).max() / r)
        worst["radius"] = max(worst["radius"], abs(1.0 / n["scale"] - r) / r)
        assert np.allclose(n["center"], c, atol=1e-9 * r), o["object"]
        assert abs(1.0 / n["scale"] - r) < 1e-9 * r, o["object"]
        # The written level 0 is the normalised mesh (f32).
        lv, lf, _ = read_ply(psb_sample_out / "prep" / o["object"] / "level0.ply")
        assert np.array_equal(lf, f)
        assert np.abs(lv - (v - c) / r).max() < 1e-6
        assert abs(np.linalg.norm(lv, axis=1).max() - 1.0) < 1e-6
        # PCA (from level 0 as written, in f32) within 1e-4 up to sign.
        views = load_json(psb_sample_out / "views" / f"{o['object']}.json")
        ours = np.array(views["pca"]["axes"])
        _, _, w32, axes32 = reference(lv, lf)
        for k in range(3):
            d = min(np.abs(ours[k] - axes32[k]).max(), np.abs(ours[k] + axes32[k]).max())
            worst["axis"] = max(worst["axis"], d)
            assert d < 1e-4, (o["object"], k, ours[k], axes32[k])
        assert np.allclose(views["pca"]["eigenvalues"], w32, rtol=1e-6, atol=1e-12)
    print("worst relative errors:", worst)
