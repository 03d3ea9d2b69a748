"""Bilateral smoothing: denoising against known clean shapes and
pymeshlab's two-step filter, feature preservation, ordering of the levels
and volume preservation."""

import numpy as np

from conftest import face_areas_normals, load_json, read_ply
from smoothing_compare import compare, normal_variation_deg, table, volume


def test_smoothing_against_pymeshlab(tmp_path):
    rows = compare(tmp_path)
    print("\n" + table(rows))
    by = {r["shape"]: r for r in rows}
    for r in rows:
        # Both filters denoise.
        assert r["level1"]["normal_error_deg"] < 0.6 * r["noisy"]["normal_error_deg"], r["shape"]
        # Level 2 smoother than level 1 smoother than level 0.
        assert r["level2"]["variation_deg"] < r["level1"]["variation_deg"] < r["noisy"]["variation_deg"], r["shape"]
        assert r["level1"]["volume_change"] < 0.02, r["shape"]
    # Sharp edges: the cube's normals are closer to the clean cube than pymeshlab's.
    cube = by["cube"]
    assert cube["level1"]["normal_error_deg"] < cube["pymeshlab"]["normal_error_deg"]


def test_levels_on_clean_psb_sample(psb_sample_out):
    """On the clean benchmark meshes: level 1 keeps the volume within 2%,
    no level folds over more than 1% of the surface, and the levels get
    smoother on nearly all meshes. Known exceptions (at most 3 of 19),
    reported: CAD meshes made of long slivers (bearing, chair: smoothing
    tilts the slivers, which the dihedral measure counts as roughness) and
    very thin parts (octopus tentacles shrink to a few faces around at
    level 2)."""
    rows, unordered = [], []
    objects = load_json(psb_sample_out / "objects.json")["objects"]
    for o in objects:
        d = psb_sample_out / "prep" / o["object"]
        v = [read_ply(d / f"level{k}.ply") for k in range(3)]
        f = v[0][1]
        var = [normal_variation_deg(x[0], f) for x in v]
        vol = [volume(x[0], f) for x in v]
        _, n0 = face_areas_normals(v[0][0], f)
        a0, _ = face_areas_normals(v[0][0], f)
        folded = []
        for k in (1, 2):
            _, n = face_areas_normals(v[k][0], f)
            folded.append(a0[(n * n0).sum(1) < 0].sum() / a0.sum())
        rows.append((o["object"], var, vol[1] / vol[0] - 1, folded))
        assert abs(vol[1] / vol[0] - 1.0) < 0.02, (o["object"], vol)
        assert max(folded) < 0.01, (o["object"], folded)
        assert np.isfinite(v[2][0]).all()
        # Flat CAD parts converge at level 1 already: level 2 may only equal it (1%).
        if not (var[1] < var[0] and var[2] < 1.01 * var[1]):
            unordered.append(o["object"])
    print("\n| object | mean dihedral l0 / l1 / l2 (deg) | volume change l1 | folded area l1 / l2 |")
    for name, var, dv, fo in rows:
        print(f"| {name} | {var[0]:.2f} / {var[1]:.2f} / {var[2]:.2f} | {100 * dv:.2f}% | {fo[0]:.1e} / {fo[1]:.1e} |")
    print("not strictly smoother level by level:", unordered)
    assert len(unordered) <= 3, unordered
