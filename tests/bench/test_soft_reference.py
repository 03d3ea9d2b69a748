"""Self-test of the dense soft-silhouette reference (soft_reference.py):
analytic cases, central finite differences for the gradient, chunking, and
the command line. Runs in the bench venv (torch); skipped without torch.

    .venv-bench/bin/python -m pytest -q tests/bench/test_soft_reference.py
"""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import soft_reference as sr  # noqa: E402

D64 = torch.float64


def sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


def screen_camera(width, height):
    """R = I, t = 0, fx = fy = 1, cx = cy = 0: the vertex (u, -v, -1) projects to
    the screen point (u, v) in pixels, so that the triangles below are written in
    pixel coordinates (u = column, v = row)."""
    return sr.Camera(torch.eye(3, dtype=D64), torch.zeros(3, dtype=D64), 1.0, 1.0, 0.0, 0.0, width, height)


def mesh_from_screen(tris):
    """tris: list of triangles, each 3 (u, v) points -> (verts [3n, 3], faces [n, 3])."""
    verts, faces = [], []
    for tri in tris:
        faces.append([len(verts), len(verts) + 1, len(verts) + 2])
        verts += [[float(u), -float(v), -1.0] for u, v in tri]
    return torch.tensor(verts, dtype=D64), torch.tensor(faces, dtype=torch.long)


def render(tris, width=16, height=16, sigma=1e-4, eps=1e-4, grad=None, chunk_pairs=sr.DEFAULT_CHUNK_PAIRS):
    v, f = mesh_from_screen(tris)
    return sr.render_image(v, f, screen_camera(width, height), sigma, eps, grad, chunk_pairs)


# --- conventions -------------------------------------------------------------


def test_projection_convention():
    # A camera rotated 90 degrees about y with a translation; c = R v + t, w = -c_z,
    # u = cx + fx c_x / w, v = cy - fy c_y / w.
    R = torch.tensor([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]], dtype=D64)
    t = torch.tensor([0.1, -0.2, -3.0], dtype=D64)
    cam = sr.Camera(R, t, 100.0, 120.0, 31.5, 15.5, 64, 32)
    p = torch.tensor([[0.3, 0.4, -0.5]], dtype=D64)
    c = [-(-0.5) + 0.1, 0.4 - 0.2, 0.3 - 3.0]
    w = -c[2]
    uv, depth = sr.project(p, cam)
    assert float(depth[0]) == pytest.approx(w, abs=1e-15)
    assert float(uv[0, 0]) == pytest.approx(31.5 + 100.0 * c[0] / w, abs=1e-12)
    assert float(uv[0, 1]) == pytest.approx(15.5 - 120.0 * c[1] / w, abs=1e-12)


def test_six_cameras_see_the_origin_at_the_image_centre():
    for cam in sr.six_cameras(128):
        uv, w = sr.project(torch.zeros(1, 3, dtype=D64), cam)
        assert float(w[0]) == pytest.approx(3.0)
        assert uv[0].tolist() == pytest.approx([63.5, 63.5])
        assert cam.fx == pytest.approx(64.0 / math.tan(math.radians(25.0)))


def test_icosphere_counts():
    for s, nf in [(0, 20), (2, 320), (4, 5120)]:
        v, f = sr.icosphere(s, 0.5)
        assert f.shape == (nf, 3)
        assert v.shape[0] == nf // 2 + 2
        assert torch.allclose(v.norm(dim=1), torch.full((v.shape[0],), 0.5, dtype=D64))


# --- (a) analytic cases ------------------------------------------------------


def test_far_square_gives_zero_and_zero_gradient():
    square = [[(1000, 1000), (2000, 1000), (2000, 2000)], [(1000, 1000), (2000, 2000), (1000, 2000)]]
    g = torch.rand(16, 16, dtype=D64)
    s, grad = render(square, grad=g)
    assert torch.count_nonzero(s) == 0
    assert torch.isfinite(grad).all() and torch.count_nonzero(grad) == 0


def test_pixel_on_an_edge_gives_one_half():
    # Pixel (row 2, column 5) is on the edge v = 2; (row 7, column 7) on u + v = 14;
    # (row 2, column 2) is a vertex. Only this face is near them.
    tri = [(2, 2), (12, 2), (2, 12)]
    for sigma in (1e-4, 1e-2):
        s, grad = render([tri], sigma=sigma, grad=torch.ones(16, 16, dtype=D64))
        for i, j in [(2, 5), (7, 7), (2, 2), (8, 2)]:
            assert float(s[i, j]) == pytest.approx(0.5, abs=1e-12), (sigma, i, j)
        assert torch.isfinite(grad).all()
    # Either winding.
    s2, _ = render([[tri[0], tri[2], tri[1]]], sigma=1e-2)
    s1, _ = render([tri], sigma=1e-2)
    assert torch.equal(s1, s2)


def test_deep_inside_a_large_triangle_is_one():
    s, _ = render([[(-100, -100), (300, -100), (-100, 300)]], sigma=1e-4)
    # Every pixel of the 16x16 image is at least ~7 px from the hypotenuse and
    # 100 px from the other edges: x >= (7 * 2/16)^2 / 1e-4 ~ 7600.
    assert float(s.min()) > 1.0 - 1e-12
    s, _ = render([[(0, 0), (15, 0), (0, 15)]], sigma=1e-4)
    assert float(s[4, 4]) > 1.0 - 1e-12  # 4 px from the two legs: x = 2500


def test_one_face_matches_the_formula():
    # Pixel (row 5, column 5) against the triangle (4, 4), (10, 4), (4, 10):
    # inside, nearest edges u = 4 and v = 4 at 1 px; d_ndc = 1 * 2 / 16.
    sigma = 1e-2
    s, _ = render([[(4, 4), (10, 4), (4, 10)]], sigma=sigma)
    x = (2.0 / 16) ** 2 / sigma
    assert float(s[5, 5]) == pytest.approx(sigmoid(x), abs=1e-14)
    # Pixel (row 5, column 2): outside, 2 px from the edge u = 4 (nearest point (4, 5)).
    x = -((2 * 2.0 / 16) ** 2) / sigma
    assert float(s[5, 2]) == pytest.approx(sigmoid(x), abs=1e-14)
    # Pixel (row 1, column 1): outside, nearest point is the vertex (4, 4): 3 sqrt(2) px.
    x = -(18 * (2.0 / 16) ** 2) / sigma
    d = sigmoid(x)
    expect = d if d >= 1e-4 else 0.0
    assert float(s[1, 1]) == pytest.approx(expect, abs=1e-14)


def test_distance_unit_uses_the_smaller_side():
    # 20 x 10 image: d_ndc = d_px * 2 / 10.
    sigma = 1e-1
    s, _ = render([[(4, 4), (10, 4), (4, 10)]], width=20, height=10, sigma=sigma)
    assert float(s[5, 5]) == pytest.approx(sigmoid((2.0 / 10) ** 2 / sigma), abs=1e-14)


def test_two_overlapping_triangles():
    sigma = 1e-2
    a = [(4, 4), (10, 4), (4, 10)]  # pixel (5, 5) inside, 1 px from the edges
    b = [(6.5, 0), (14, 0), (6.5, 14)]  # pixel (5, 5) outside, 1.5 px from u = 6.5
    d1 = sigmoid((2.0 / 16) ** 2 / sigma)
    d2 = sigmoid(-((1.5 * 2.0 / 16) ** 2) / sigma)
    assert d2 > 1e-4
    s, _ = render([a, b], sigma=sigma)
    assert float(s[5, 5]) == pytest.approx(1 - (1 - d1) * (1 - d2), abs=1e-14)
    # And the same as the product of the two faces rendered alone, everywhere.
    sa, _ = render([a], sigma=sigma)
    sb, _ = render([b], sigma=sigma)
    assert torch.allclose(s, 1 - (1 - sa) * (1 - sb), atol=1e-15, rtol=0)


def test_support_cut():
    # Outside pixel at distance d from the face: D = sigmoid(-d_ndc^2/sigma) is
    # kept at D >= eps, else 0. Pixel (row 5, column 2), 2 px from u = 4.
    eps = 1e-4
    cut = sr.cut_threshold(eps)
    d2 = (2 * 2.0 / 16) ** 2
    tri = [[(4, 4), (10, 4), (4, 10)]]
    sigma_in = d2 / (cut * (1 - 1e-9))  # x = -cut * (1 - 1e-9): just kept
    sigma_out = d2 / (cut * (1 + 1e-9))  # x = -cut * (1 + 1e-9): just cut
    s, _ = render(tri, sigma=sigma_in, eps=eps)
    assert float(s[5, 2]) == pytest.approx(eps, rel=1e-6)
    s, g = render(tri, sigma=sigma_out, eps=eps, grad=torch.ones(16, 16, dtype=D64))
    assert float(s[5, 2]) == 0.0
    assert torch.isfinite(g).all()
    assert sr.cut_threshold(1e-4) == pytest.approx(math.log(9999.0))


def test_degenerate_face_contributes_nothing():
    line = [(2, 5), (8, 5), (12, 5)]  # collinear: zero screen area; pixel (5, 5) lies on it
    g = torch.ones(16, 16, dtype=D64)
    s, grad = render([line], grad=g)
    assert torch.count_nonzero(s) == 0
    assert torch.count_nonzero(grad) == 0
    s2, _ = render([line, [(4, 4), (10, 4), (4, 10)]], sigma=1e-2)
    s1, _ = render([[(4, 4), (10, 4), (4, 10)]], sigma=1e-2)
    assert torch.equal(s1, s2)


# --- (b) finite differences ---------------------------------------------------


def random_case(seed, batch=2, views=2, res=20, sigma=1e-2, eps=1e-4):
    """A few random triangles in a ball of radius 0.8 seen by the first `views`
    cameras at distance 3 (all vertices far in front of the near plane)."""
    gen = torch.Generator().manual_seed(seed)
    nv, nf = 9, 5
    verts = []
    for _ in range(batch):
        v = torch.randn(nv, 3, generator=gen, dtype=D64)
        v = v / v.norm(dim=1, keepdim=True) * 0.8 * torch.rand(nv, 1, generator=gen, dtype=D64) ** (1 / 3)
        verts.append(v)
    faces = torch.stack([torch.randperm(nv, generator=gen)[:3] for _ in range(nf)])
    cams = sr.six_cameras(res)[:views]
    case = {"sigma": sigma, "eps": eps, "near": 0.1, "faces": faces, "vertices": torch.stack(verts),
            "cameras": cams, "grad_output": torch.rand(batch, views, res, res, generator=gen, dtype=D64) * 2 - 1}
    return case


def loss(case, verts):
    c = dict(case, vertices=verts)
    s = sr.render_case(c, with_grad=False)["silhouettes"]
    return float((s * case["grad_output"]).sum())


@pytest.mark.parametrize("sigma,h", [(1e-2, 1e-6), (1e-3, 1e-7), (1e-4, 1e-8)])
def test_gradient_against_central_differences(sigma, h):
    # Draw cases until every pair is clear of the support cut by more than a
    # perturbation of size h could move it (the cut is a jump of eps in D).
    for seed in range(50):
        case = random_case(seed, sigma=sigma)
        ref = sr.render_case(case, with_grad=True, want_x=True)
        if float(ref["cut_margin"].min()) > 1e-2 and float(ref["silhouettes"].max()) > 0.5:
            break
    else:
        pytest.fail("no random case clear of the support cut")
    g = ref["grad_vertices"]
    assert torch.isfinite(g).all()
    fd = torch.zeros_like(g)
    v0 = case["vertices"]
    for b in range(v0.shape[0]):
        for i in range(v0.shape[1]):
            for c in range(3):
                vp, vm = v0.clone(), v0.clone()
                vp[b, i, c] += h
                vm[b, i, c] -= h
                fd[b, i, c] = (loss(case, vp) - loss(case, vm)) / (2 * h)
    rel = float((fd - g).abs().max()) / max(float(g.abs().max()), 1e-12)
    print(f"sigma {sigma:g}, h {h:g}, seed {seed}: max |g| {float(g.abs().max()):.3e}, "
          f"FD relative error {rel:.2e}")
    assert rel < 1e-5


def test_gradient_is_zero_for_a_face_that_touches_no_pixel():
    near = [(4, 4), (10, 4), (4, 10)]
    far = [(500, 500), (600, 500), (500, 600)]
    s, grad = render([near, far], sigma=1e-2, grad=torch.rand(16, 16, dtype=D64))
    assert torch.count_nonzero(grad[:3]) > 0
    assert torch.count_nonzero(grad[3:]) == 0


# --- (c) chunking ---------------------------------------------------------------


def test_chunked_and_unchunked_agree():
    case = sr.synthetic_case(batch=1, views=2, subdiv=2, res=24, jitter=0.05, seed=3, grad_output=True)
    one = sr.render_case(case, True, chunk_pairs=1)  # one pixel per chunk
    odd = sr.render_case(case, True, chunk_pairs=7 * 320 + 5)  # 7 pixels, ragged last chunk
    whole = sr.render_case(case, True, chunk_pairs=10 ** 9)  # the whole image at once
    assert torch.equal(one["silhouettes"], whole["silhouettes"])
    assert torch.equal(odd["silhouettes"], whole["silhouettes"])
    # The vertex gradient sums the chunks in another order: equal to rounding.
    gmax = float(whole["grad_vertices"].abs().max())
    assert gmax > 0
    for r in (one, odd):
        assert float((r["grad_vertices"] - whole["grad_vertices"]).abs().max()) <= 1e-12 * gmax


# --- the command line ---------------------------------------------------------


def run_cli(*args, env=None):
    return subprocess.run([sys.executable, str(HERE / "soft_reference.py"), *map(str, args)],
                          capture_output=True, text=True, env=env)


def test_cli_check_and_time(tmp_path):
    case = sr.synthetic_case(batch=2, views=2, subdiv=1, res=16, jitter=0.05, seed=1, grad_output=True)
    ref = sr.render_case(case, True)
    case["silhouettes"] = ref["silhouettes"]
    case["grad_vertices"] = ref["grad_vertices"]
    path = tmp_path / "case.json"
    path.write_text(json.dumps(sr.case_to_json(case)))
    r = run_cli("check", path)
    assert r.returncode == 0, r.stdout + r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["max_abs_value_err"] < 1e-12 and out["max_rel_grad_err"] < 1e-12
    assert out["pixels"] == 2 * 2 * 16 * 16 and out["faces"] == 80

    # A wrong silhouette value and a wrong gradient are reported with where they are.
    bad = sr.case_to_json(case)
    bad["silhouettes"][1][0][7][9] += 1e-3
    bad["grad_vertices"][0][5][2] += 0.1 * float(ref["grad_vertices"].abs().max())
    path.write_text(json.dumps(bad))
    r = run_cli("check", path)
    assert r.returncode == 1
    assert "batch 1, camera 0, pixel (row 7, column 9)" in r.stderr
    assert "batch 0, vertex 5, coordinate z" in r.stderr

    r = run_cli("time", path, "--images", 2, "--reps", 1)
    assert r.returncode == 0, r.stderr
    t = json.loads(r.stdout)
    assert t["images_timed"] == 2 and t["images_in_case"] == 4
    assert t["extrapolated_case_s"] == pytest.approx(4 * t["median_s_per_image"])
    assert t["threads"] >= 1 and t["torch"] == torch.__version__


def test_cli_without_torch_says_skipped(tmp_path):
    (tmp_path / "torch.py").write_text("raise ImportError('no torch here')\n")
    r = run_cli("time", "whatever.json", env={"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"})
    assert r.returncode == 0
    assert r.stdout.startswith("skipped: torch is not installed in ")
