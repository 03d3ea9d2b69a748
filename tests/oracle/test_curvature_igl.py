"""Per-vertex curvature of `rdsr-npr curvature` (Rusinkiewicz 2004) against
libigl's `principal_curvature` (quadric fit, Panozzo et al. 2010) on the
psb-sample meshes, on the same vertices and faces (the cleaned mesh of the
JSON).

Conventions are checked first, on analytic surfaces, for both estimators:
a sphere of radius 2 (k1 = k2 = 1/2) gives the sign of libigl's values for
an outward mesh, and a torus (R = 2, r = 0.5: k1 = 1/r around the tube,
k2 = cos v / (R + r cos v) along it) its ordering (PV1 the maximum) and its
directions. Our values are compared with libigl's after that sign is
applied.

Scale. libigl's default neighbourhood is the 5-ring (`radius=5`); our
estimate is a 1-ring one (per-face fits averaged over the faces around a
vertex). On coarse meshes with thin parts (the octopus's tentacles, the
bird's wings, the four-legged animal's legs), a 5-ring reaches across the
part and the fit no longer describes the surface near the vertex, so the
assertions use `radius=2` (the 2-ring, the smallest libigl
accepts: it raises smaller values to 2 with a warning); the default is
printed next to it. A third, independent estimate, the cotangent
Laplacian's mean curvature (`igl.cotmatrix`, Voronoi `igl.massmatrix`: the
1-ring mean-curvature normal), says how well two unrelated estimators can
agree on each mesh at all: on meshes with slivers (the bearing's
fan-triangulated flat faces: aspect ratio up to 3500) or very uneven edges
(the bird: edges from 0.0004 to 0.2) no two estimators agree well, so the
per-mesh floor is low and a relative check says ours is as close to libigl
as the Laplacian is.

Mean curvature H = (k1 + k2) / 2. Agreement measures:
* rho: Spearman rank correlation of H over all vertices;
* sign share: the share of vertices with the same sign of H, over the
  vertices where both |H_ours| and |H_igl| lie above their own 10th
  percentile (SIGN_QUANTILE), so that the flat parts, where both are
  noise around 0, do not decide it;
* direction: median |cos| between our pdir1 and libigl's PD1 over the
  vertices where both estimators see a clear difference k1 - k2 (above
  their own median), and libigl returned a direction.
"""

import json
import statistics

import igl
import numpy as np
import pytest
import scipy.sparse as sp
import trimesh
from scipy.stats import spearmanr

from conftest import PSB_SAMPLE, need, run

RADIUS = 2  # libigl ring size used for the assertions (see the module docstring)
SIGN_QUANTILE = 0.10
# Limits: the figures measured when this test was written (rdsr-npr of
# 2026-12-12, commit 8f44672; printed by the test: pytest -s), with margin:
# rho min 0.57 (bearing 353: slivers, where libigl and the Laplacian agree
# only to 0.38), median 0.99; sign share min 0.70 (353), median 1.00;
# rho(Laplacian, igl) - rho(ours, igl) at most 0.03 (octopus 125);
# direction min 0.98 (bird 257, four-leg 398).
MIN_RHO = 0.45
MIN_MEDIAN_RHO = 0.95
MIN_SIGN = 0.60
MIN_MEDIAN_SIGN = 0.97
RELATIVE_MARGIN = 0.05  # rho(ours, igl) >= rho(Laplacian, igl) - margin
MIN_DIRECTION = 0.95


def write_off(path, v, f):
    lines = ["OFF", f"{len(v)} {len(f)} 0"]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in v]
    lines += [f"3 {a} {b} {c}" for a, b, c in f]
    path.write_text("\n".join(lines) + "\n")


def ours(mesh, tmp_path):
    out = tmp_path / (mesh.stem + ".curv.json")
    run("rdsr-npr", "curvature", mesh, "--out", out)
    d = json.loads(out.read_text())
    return {k: np.asarray(d[k], dtype=np.int64 if k == "faces" else np.float64)
            for k in ("positions", "faces", "normals", "k1", "k2", "pdir1", "pdir2")}


def igl_curvature(v, f, radius, sign):
    """libigl's (PD1, PD2, PV1, PV2) with our sign: k1 >= k2, convex > 0."""
    d1, d2, p1, p2, _bad = igl.principal_curvature(v, f, radius=radius)
    if sign < 0:  # negated, the maximum becomes the minimum
        return d2, d1, -p2, -p1
    return d1, d2, p1, p2


def laplacian_mean_curvature(v, f, n):
    """H from the cotangent Laplacian: Delta x = -2 H n, signed by our normals."""
    lap = igl.cotmatrix(v, f)
    mass = igl.massmatrix(v, f, igl.MASSMATRIX_TYPE_VORONOI)
    hn = -(sp.diags(1.0 / mass.diagonal()) @ (lap @ v)) / 2.0
    return (hn * n).sum(1)


def sign_share(a, b, q=SIGN_QUANTILE):
    m = (np.abs(a) > np.quantile(np.abs(a), q)) & (np.abs(b) > np.quantile(np.abs(b), q))
    return float(np.mean(np.sign(a[m]) == np.sign(b[m]))), int(m.sum())


@pytest.fixture(scope="module")
def igl_sign(tmp_path_factory):
    """Checks both estimators on a sphere and a torus; returns libigl's sign
    factor (+1 when it already reports convex as positive)."""
    tmp = tmp_path_factory.mktemp("analytic")
    # Sphere, radius 2, outward (trimesh's icosphere is counter-clockwise seen from outside).
    s = trimesh.creation.icosphere(subdivisions=4, radius=2.0)
    assert s.volume > 0
    write_off(tmp / "sphere.off", s.vertices, s.faces)
    o = ours(tmp / "sphere.off", tmp)
    assert np.allclose(o["k1"], 0.5, rtol=0.04) and np.allclose(o["k2"], 0.5, rtol=0.04), \
        (o["k1"].min(), o["k1"].max(), o["k2"].min(), o["k2"].max())
    _, _, p1, p2, bad = igl.principal_curvature(o["positions"], o["faces"], radius=RADIUS)
    assert not bad and (p1 >= p2 - 1e-12).all(), "libigl: PV1 is not the maximum"
    sign = 1.0 if np.mean(p1 + p2) > 0 else -1.0
    for p in (p1, p2):
        assert np.allclose(sign * p, 0.5, rtol=0.10), (p.min(), p.max())
    # Torus, R = 2, r = 0.5, axis z: k1 = 2 (around the tube), k2 = cos v / (R + r cos v)
    # along the big circle, pdir2 = the big circle's tangent.
    t = trimesh.creation.torus(major_radius=2.0, minor_radius=0.5, major_sections=128, minor_sections=48)
    assert t.volume > 0
    write_off(tmp / "torus.off", t.vertices, t.faces)
    o = ours(tmp / "torus.off", tmp)
    p = o["positions"]
    rho = np.hypot(p[:, 0], p[:, 1])
    cosv = (rho - 2.0) / 0.5
    k2_exact = cosv / (2.0 + 0.5 * cosv)
    tangent = np.stack([-p[:, 1], p[:, 0], np.zeros_like(rho)], 1) / rho[:, None]
    d1, d2, i1, i2 = igl_curvature(p, o["faces"], RADIUS, sign)
    for name, k1, k2, dir2, tol in [("ours", o["k1"], o["k2"], o["pdir2"], 0.01),
                                    ("igl", i1, i2, d2, 0.03)]:
        assert np.allclose(k1, 2.0, rtol=tol), (name, k1.min(), k1.max())
        assert np.abs(k2 - k2_exact).max() < 4 * tol, (name, np.abs(k2 - k2_exact).max())
        cos = np.abs((dir2 * tangent).sum(1)) / np.linalg.norm(dir2, axis=1)
        assert cos.min() > 0.99, (name, cos.min())
    print(f"libigl sign factor for outward meshes: {sign:+.0f}; PV1 is the maximum")
    return sign


def test_curvature_matches_igl(igl_sign, tmp_path):
    need(PSB_SAMPLE)
    cats = dict(line.split("\t") for line in (PSB_SAMPLE / "categories.tsv").read_text().splitlines()[1:] if line)
    meshes = sorted(PSB_SAMPLE.glob("*.off"), key=lambda p: int(p.stem))
    assert len(meshes) >= 19
    rows = []
    for mesh in meshes:
        o = ours(mesh, tmp_path)
        v, f = o["positions"], o["faces"]
        h = (o["k1"] + o["k2"]) / 2
        d1, _, i1, i2 = igl_curvature(v, f, RADIUS, igl_sign)
        hi = (i1 + i2) / 2
        _, _, j1, j2 = igl_curvature(v, f, 5, igl_sign)  # libigl's default ring
        hl = laplacian_mean_curvature(v, f, o["normals"])
        share, n_share = sign_share(h, hi)
        aniso_o, aniso_i = o["k1"] - o["k2"], i1 - i2
        m = (aniso_o > np.median(aniso_o)) & (aniso_i > np.median(aniso_i)) & (np.linalg.norm(d1, axis=1) > 0.5)
        cos = np.abs((o["pdir1"][m] * d1[m]).sum(1)) / np.linalg.norm(d1[m], axis=1)
        rows.append({
            "mesh": f"{mesh.stem} {cats.get(mesh.stem, '?').strip()}", "nv": len(v),
            "rho": spearmanr(h, hi).statistic, "rho5": spearmanr(h, (j1 + j2) / 2).statistic,
            "rho_lap_igl": spearmanr(hl, hi).statistic, "rho_ours_lap": spearmanr(h, hl).statistic,
            "sign": share, "n_sign": n_share, "sign5": sign_share(h, (j1 + j2) / 2)[0],
            "dir": float(np.median(cos)) if m.any() else float("nan"),
        })
    table = [f"{'mesh':<14} {'verts':>6} {'rho r2':>7} {'rho r5':>7} {'lap~igl':>8} {'ours~lap':>8} "
             f"{'sign r2':>8} {'sign r5':>8} {'dir':>6}"]
    for r in rows:
        table.append(f"{r['mesh']:<14} {r['nv']:>6} {r['rho']:>7.3f} {r['rho5']:>7.3f} {r['rho_lap_igl']:>8.3f} "
                     f"{r['rho_ours_lap']:>8.3f} {r['sign']:>8.3f} {r['sign5']:>8.3f} {r['dir']:>6.3f}")
    med = {k: statistics.median(r[k] for r in rows) for k in ("rho", "rho5", "sign", "sign5", "dir")}
    table.append(f"median: rho r2 {med['rho']:.3f}, rho r5 {med['rho5']:.3f}, sign r2 {med['sign']:.3f}, "
                 f"sign r5 {med['sign5']:.3f}, direction {med['dir']:.3f}")
    text = "\n".join(table)
    print("\n" + text)
    for r in rows:
        assert r["rho"] > MIN_RHO, (r, text)
        assert r["rho"] >= r["rho_lap_igl"] - RELATIVE_MARGIN, (r, text)
        assert r["sign"] > MIN_SIGN, (r, text)
        assert r["dir"] > MIN_DIRECTION, (r, text)
    assert med["rho"] > MIN_MEDIAN_RHO, text
    assert med["sign"] > MIN_MEDIAN_SIGN, text
