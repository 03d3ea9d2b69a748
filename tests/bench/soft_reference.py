"""Independent dense PyTorch reference for the SoftRas-style soft silhouette
renderer of npr/ (DESIGN.md section 6, "Differentiable rendering"), and its
command line.

The formula, evaluated densely over every pixel-face pair in float64:

1. camera space c = R v + t, depth w = -c_z;
2. screen (pixel centres: pixel (row i, column j) is at (u, v) = (j, i)):
   u = cx + fx c_x / w, v = cy - fy c_y / w;
3. distances in NDC units: d_ndc = d_px * 2 / min(W, H);
4. per pixel p and face f: delta = +1 if p is inside or on the screen triangle
   (either winding), else -1; d = distance from p to the triangle's boundary
   (minimum of the three point-to-segment distances); x = delta d^2 / sigma;
5. D = sigmoid(x) where x >= -T, T = ln((1 - eps) / eps), else 0 (support cut);
6. faces of zero screen area contribute nothing (faces behind the near plane
   are out of scope: the cases avoid them);
7. S = 1 - prod_f (1 - D), computed as 1 - exp(sum_f -softplus(x)) over the
   kept pairs.

With `"silhouette": "antialias"` in the case, the antialiased hard outline
(npr/src/render/antialias.rs, after Laine et al. 2020) instead, written
densely and without the renderer's binning or tiles:

1. as above, screen triangles in pixels; a pixel is covered when its centre
   is inside or on some triangle (either winding);
2. for every horizontally or vertically adjacent pair with one covered pixel
   p and one uncovered q, every triangle's parameter interval of the segment
   p + s (q - p) (Cyrus-Beck over its three edge lines), merged from s = 0
   (gaps up to 1e-3 px, rounding at shared edges, joined):
   the covered run ends at alpha < 1 on some triangle's edge (a, b), where
   alpha = -cross(b - a, p - a) / cross(b - a, q - p);
3. S = clamp(covered + sum of (alpha - 0.5) over the pairs, each added to p
   when alpha < 0.5 and to q otherwise, 0, 1).

Vertex gradients of L = sum(G * S) come from torch autograd. Pixels are
processed in chunks (a bounded number of pixel-face pairs at a time); each
chunk's graph is differentiated into the screen coordinates at once and freed,
then the accumulated screen-coordinate gradient is pulled back through the
projection to the vertices.

Command line (run from anywhere; torch is needed, see requirements-train.txt):
    python soft_reference.py check CASE.json [--tol-value 1e-5] [--tol-grad 1e-4]
    python soft_reference.py time CASE.json [--images N] [--reps R]
    python soft_reference.py synth --out CASE.json [--batch B] [--views K] [--subdiv S] [--res R]
"""

import argparse
import json
import math
import statistics
import sys
import time

try:
    import torch
except ImportError:  # the Rust tests treat this as "skipped"
    torch = None

DTYPE = None if torch is None else torch.float64
# Pixel-face pairs per chunk. One pair keeps about 40 float64 intermediates
# alive for the backward pass (~320 bytes): 64K pairs are ~20 MB, so that the
# elementwise passes run from the caches (measured on 2 cores: 4M-pair chunks
# were 20-40% slower per pair, and the peak memory would be ~1.3 GB). A chunk
# is never smaller than one pixel's row of faces.
DEFAULT_CHUNK_PAIRS = 65_536
# softplus is evaluated exactly (log1p(exp(x))) below this and as x above it;
# the difference, log1p(exp(-40)) ~ 4e-18, is below float64 resolution at 40.
SOFTPLUS_THRESHOLD = 40.0


def cut_threshold(eps):
    """T = ln((1 - eps) / eps): D = sigmoid(x) >= eps exactly when x >= -T."""
    return math.log((1.0 - eps) / eps)


# --- cases -------------------------------------------------------------------


class Camera:
    """A pinhole camera: rotation R (3x3), translation t, intrinsics, size."""

    def __init__(self, rotation, translation, fx, fy, cx, cy, width, height):
        self.rotation = torch.as_tensor(rotation, dtype=DTYPE).reshape(3, 3)
        self.translation = torch.as_tensor(translation, dtype=DTYPE).reshape(3)
        self.fx, self.fy, self.cx, self.cy = float(fx), float(fy), float(cx), float(cy)
        self.width, self.height = int(width), int(height)

    @classmethod
    def from_json(cls, c):
        return cls(c["rotation"], c["translation"], c["fx"], c["fy"], c["cx"], c["cy"], c["width"], c["height"])

    def to_json(self):
        return {"rotation": self.rotation.tolist(), "translation": self.translation.tolist(),
                "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}


def load_case(path):
    """Reads a case JSON (see the README) into a dict of tensors and Cameras."""
    with open(path) as fh:
        raw = json.load(fh)
    case = {
        "sigma": float(raw["sigma"]), "eps": float(raw["eps"]), "near": float(raw.get("near", 0.0)),
        "silhouette": raw.get("silhouette", "soft_union"),
        "faces": torch.as_tensor(raw["faces"], dtype=torch.long).reshape(-1, 3),
        "vertices": torch.as_tensor(raw["vertices"], dtype=DTYPE),
        "cameras": [Camera.from_json(c) for c in raw["cameras"]],
    }
    if case["vertices"].dim() == 2:
        case["vertices"] = case["vertices"][None]
    for key in ("grad_output", "silhouettes", "grad_vertices"):
        if raw.get(key) is not None:
            case[key] = torch.as_tensor(raw[key], dtype=DTYPE)
    sizes = {(c.width, c.height) for c in case["cameras"]}
    if len(sizes) != 1:
        raise ValueError(f"all cameras must share one width and height, got {sorted(sizes)}")
    return case


def case_to_json(case):
    out = {"sigma": case["sigma"], "eps": case["eps"], "near": case["near"],
           "silhouette": case.get("silhouette", "soft_union"),
           "faces": case["faces"].tolist(), "vertices": case["vertices"].tolist(),
           "cameras": [c.to_json() for c in case["cameras"]]}
    for key in ("grad_output", "silhouettes", "grad_vertices"):
        if key in case:
            out[key] = case[key].tolist()
    return out


# --- the formula -------------------------------------------------------------


def project(verts, cam):
    """verts [V, 3] in the mesh frame -> (screen [V, 2] in pixels (u, v), depth w [V])."""
    c = verts @ cam.rotation.T + cam.translation
    w = -c[:, 2]
    u = cam.cx + cam.fx * c[:, 0] / w
    v = cam.cy - cam.fy * c[:, 1] / w
    return torch.stack([u, v], dim=1), w


def pair_terms(px, py, tri, sigma, cut):
    """log(1 - D) for every pair of the P pixels (px, py) [P] and the F triangles
    tri [F, 3, 2] (all in NDC units): a [P, F] tensor, exactly 0 at cut pairs,
    with a gradient that is exactly 0 (never NaN) there.

    Also returns x [P, F] (detached) for diagnostics."""
    px = px[:, None]
    py = py[:, None]
    d2 = None
    crosses = []
    for k in range(3):
        a = tri[:, k]
        b = tri[:, (k + 1) % 3]
        ex = (b[:, 0] - a[:, 0])[None, :]
        ey = (b[:, 1] - a[:, 1])[None, :]
        # Non-degenerate faces only reach here, so every edge has a positive length.
        inv_len2 = 1.0 / (ex * ex + ey * ey)
        dx = px - a[:, 0][None, :]
        dy = py - a[:, 1][None, :]
        t = ((dx * ex + dy * ey) * inv_len2).clamp(0.0, 1.0)
        qx = dx - t * ex
        qy = dy - t * ey
        dk = qx * qx + qy * qy
        d2 = dk if d2 is None else torch.minimum(d2, dk)
        crosses.append((ex * dy - ey * dx).detach())
    c0, c1, c2 = crosses
    inside = ((c0 >= 0) & (c1 >= 0) & (c2 >= 0)) | ((c0 <= 0) & (c1 <= 0) & (c2 <= 0))
    # delta / sigma, a constant of the pair (the inside test has no gradient).
    inv_sigma = torch.tensor(1.0 / sigma, dtype=DTYPE)
    x = d2 * torch.where(inside, inv_sigma, -inv_sigma)
    keep = x.detach() >= -cut
    # Mask the branch's input as well as its output: softplus at a cut pair
    # sees 0, so no inf/NaN can appear there, and where() routes it no gradient.
    xs = torch.where(keep, x, torch.zeros_like(x))
    sp = torch.nn.functional.softplus(xs, beta=1.0, threshold=SOFTPLUS_THRESHOLD)
    log_one_minus_d = torch.where(keep, -sp, torch.zeros_like(sp))
    return log_one_minus_d, x.detach()


def face_screen(screen, faces, scale):
    """Screen triangles [F, 3, 2] in NDC units and the mask of non-degenerate ones."""
    tri = screen[faces] * scale
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    area2 = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).detach()
    return tri, area2 != 0


def render_image(verts, faces, cam, sigma, eps, grad_image=None, chunk_pairs=DEFAULT_CHUNK_PAIRS,
                 timings=None, want_x=False):
    """The silhouette [H, W] of one mesh (verts [V, 3]) in one camera and, when
    grad_image [H, W] is given, d sum(grad_image * S) / d verts as a [V, 3] tensor
    (else None). timings, a dict, collects the forward and backward seconds.
    want_x: also returns the per-pixel smallest |x + T| over all pairs (how close
    the pixel is to a support-cut decision), [H, W]."""
    W, H = cam.width, cam.height
    scale = 2.0 / min(W, H)
    cut = cut_threshold(eps)
    need_grad = grad_image is not None
    t0 = time.perf_counter()
    v = verts.detach().clone().requires_grad_(need_grad)
    screen, _ = project(v, cam)
    tri_all, good = face_screen(screen, faces, scale)
    idx = torch.nonzero(good).flatten()
    tri_full = tri_all.detach()[idx].clone().requires_grad_(need_grad)
    F = tri_full.shape[0]
    P = H * W
    rows = torch.arange(H, dtype=DTYPE).repeat_interleave(W)
    cols = torch.arange(W, dtype=DTYPE).repeat(H)
    pxs, pys = cols * scale, rows * scale
    sil = torch.empty(P, dtype=DTYPE)
    margin = torch.full((P,), math.inf, dtype=DTYPE) if want_x else None
    gflat = grad_image.reshape(P).to(DTYPE) if need_grad else None
    step = max(1, chunk_pairs // max(F, 1))
    t_fwd = time.perf_counter() - t0
    t_bwd = 0.0
    for s in range(0, P, step):
        e = min(P, s + step)
        t1 = time.perf_counter()
        if F:
            with torch.set_grad_enabled(need_grad):
                terms, x = pair_terms(pxs[s:e], pys[s:e], tri_full, sigma, cut)
                log_prod = terms.sum(dim=1)
                sc = -torch.expm1(log_prod)  # 1 - prod(1 - D)
            if want_x:
                margin[s:e] = (x + cut).abs().amin(dim=1)
        else:
            sc = torch.zeros(e - s, dtype=DTYPE)
        sil[s:e] = sc.detach()
        t2 = time.perf_counter()
        t_fwd += t2 - t1
        if need_grad and F and sc.requires_grad:
            (sc * gflat[s:e]).sum().backward()
            t_bwd += time.perf_counter() - t2
        del sc
    grad = None
    if need_grad:
        t3 = time.perf_counter()
        if tri_full.grad is not None and F:
            g_tri = torch.zeros_like(tri_all)
            g_tri[idx] = tri_full.grad
            tri_all.backward(g_tri)
        grad = v.grad if v.grad is not None else torch.zeros_like(v)
        t_bwd += time.perf_counter() - t3
    if timings is not None:
        timings["forward"] = timings.get("forward", 0.0) + t_fwd
        timings["backward"] = timings.get("backward", 0.0) + t_bwd
    out = (sil.reshape(H, W), grad)
    if want_x:
        out += (margin.reshape(H, W),)
    return out


# Faces that share an edge meet there only up to rounding: a gap of up to this
# many pixels between two intervals does not end a covered run (as the renderer).
AA_JOIN = 1e-3


def render_image_antialias(verts, faces, cam, grad_image=None):
    """The antialiased silhouette [H, W] of one mesh in one camera and, when
    grad_image is given, d sum(grad_image * S) / d verts [V, 3] (else None)."""
    W, H = cam.width, cam.height
    need_grad = grad_image is not None
    v = verts.detach().clone().requires_grad_(need_grad)
    with torch.set_grad_enabled(need_grad):
        screen, _ = project(v, cam)
        tri = screen[faces]
    t = tri.detach()
    e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    keep = (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) != 0
    ys, xs = torch.meshgrid(torch.arange(H, dtype=DTYPE), torch.arange(W, dtype=DTYPE), indexing="ij")
    px, py = xs.reshape(-1, 1), ys.reshape(-1, 1)
    crosses = []
    for k in range(3):
        a, b = t[:, k][None], t[:, (k + 1) % 3][None]
        crosses.append((b[..., 0] - a[..., 0]) * (py - a[..., 1]) - (b[..., 1] - a[..., 1]) * (px - a[..., 0]))
    c0, c1, c2 = crosses
    inside = (((c0 >= 0) & (c1 >= 0) & (c2 >= 0)) | ((c0 <= 0) & (c1 <= 0) & (c2 <= 0))) & keep[None]
    covered = inside.any(dim=1).reshape(H, W)
    # Outward edge lines of every triangle: l(x) = n . x + c <= 0 inside (n not normalised).
    sign = torch.sign(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    lines = []
    for k in range(3):
        a, b = t[:, k], t[:, (k + 1) % 3]
        e = b - a
        n = torch.stack([sign * e[:, 1], -sign * e[:, 0]], dim=1)
        lines.append((n, -(n * a).sum(dim=1)))
    adj = []  # (pixel index, alpha as a differentiable scalar)
    for dy, dx in ((0, 1), (1, 0)):
        for i in range(H - dy):
            for j in range(W - dx):
                ca, cb = bool(covered[i, j]), bool(covered[i + dy, j + dx])
                if ca == cb:
                    continue
                (pi, pj), (qi, qj) = ((i, j), (i + dy, j + dx)) if ca else ((i + dy, j + dx), (i, j))
                p = torch.tensor([pj, pi], dtype=DTYPE)
                u = torch.tensor([qj - pj, qi - pi], dtype=DTYPE)
                s_in = torch.full((t.shape[0],), -math.inf, dtype=DTYPE)
                s_out = torch.full((t.shape[0],), math.inf, dtype=DTYPE)
                out_edge = torch.zeros(t.shape[0], dtype=torch.long)
                hit = keep.clone()
                for k, (n, c) in enumerate(lines):
                    at = n @ p + c
                    rate = n @ u
                    hit &= ~((rate == 0) & (at > 0))
                    s = torch.where(rate != 0, -at / torch.where(rate != 0, rate, torch.ones_like(rate)), s_in)
                    s_in = torch.where(rate < 0, torch.maximum(s_in, s), s_in)
                    better = (rate > 0) & (s < s_out)
                    s_out = torch.where(better, s, s_out)
                    out_edge = torch.where(better, torch.full_like(out_edge, k), out_edge)
                ok = hit & (s_in <= s_out) & (s_out >= 0) & (s_in <= 1) & torch.isfinite(s_out)
                cand = sorted((float(s_in[f]), f) for f in torch.nonzero(ok).flatten().tolist())
                reach, best = 0.0, None
                for si, f in cand:
                    if si > reach + AA_JOIN:
                        break
                    if best is None or float(s_out[f]) > reach:
                        reach, best = max(reach, float(s_out[f])), f
                if best is None or reach >= 1:
                    continue
                k = int(out_edge[best])
                a, b = tri[best, k], tri[best, (k + 1) % 3]
                e = b - a
                num = e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0])
                den = e[0] * u[1] - e[1] * u[0]
                alpha = -num / den
                pix = (pi * W + pj) if reach < 0.5 else (qi * W + qj)
                adj.append((pix, alpha))
    with torch.set_grad_enabled(need_grad):
        sil = covered.reshape(-1).to(DTYPE)
        if adj:
            index = torch.tensor([a for a, _ in adj], dtype=torch.long)
            sil = sil.index_add(0, index, torch.stack([al for _, al in adj]) - 0.5)
        raw = sil
        sil = sil.clamp(0.0, 1.0)
    grad = None
    if need_grad:
        # The clamp passes no gradient where it is active (the renderer's rule: 0 < raw < 1).
        live = ((raw.detach() > 0) & (raw.detach() < 1)).to(DTYPE)
        if raw.requires_grad:
            (raw * live * grad_image.reshape(-1).to(DTYPE)).sum().backward()
        grad = v.grad if v.grad is not None else torch.zeros_like(v)
    return sil.detach().reshape(H, W), grad


def render_case(case, with_grad=True, chunk_pairs=DEFAULT_CHUNK_PAIRS, images=None, want_x=False,
                progress=False):
    """Silhouettes [B, K, H, W] and vertex gradients [B, V, 3] (of sum(G * S),
    G = case["grad_output"] or ones) of a whole case; images limits it to the
    first N (mesh, camera) pairs, in (b, k) order (the rest stay 0)."""
    verts, faces, cams = case["vertices"], case["faces"], case["cameras"]
    B, K = verts.shape[0], len(cams)
    H, W = cams[0].height, cams[0].width
    sil = torch.zeros(B, K, H, W, dtype=DTYPE)
    margin = torch.full((B, K, H, W), math.inf, dtype=DTYPE) if want_x else None
    grad = torch.zeros_like(verts) if with_grad else None
    n = 0
    for b in range(B):
        for k in range(K):
            if images is not None and n >= images:
                break
            g = None
            if with_grad:
                g = case["grad_output"][b, k] if "grad_output" in case else torch.ones(H, W, dtype=DTYPE)
            if case.get("silhouette", "soft_union") == "antialias":
                r = render_image_antialias(verts[b], faces, cams[k], g)
                if want_x:  # no support cut: nothing is near one
                    r = r + (torch.full((H, W), math.inf, dtype=DTYPE),)
            else:
                r = render_image(verts[b], faces, cams[k], case["sigma"], case["eps"], g, chunk_pairs,
                                 want_x=want_x)
            sil[b, k] = r[0]
            if with_grad:
                grad[b] += r[1]
            if want_x:
                margin[b, k] = r[2]
            n += 1
            if progress:
                print(f"  image {n}/{B * K} done", file=sys.stderr, flush=True)
    return {"silhouettes": sil, "grad_vertices": grad, "cut_margin": margin}


def faces_behind_near(case):
    """How many (mesh, camera, face) triples have a vertex at depth w <= near:
    out of the reference's scope (the renderer may clip or cull them)."""
    n = 0
    for b in range(case["vertices"].shape[0]):
        for cam in case["cameras"]:
            _, w = project(case["vertices"][b], cam)
            n += int((w[case["faces"]] <= case["near"]).any(dim=1).sum())
    return n


# --- synthetic cases ---------------------------------------------------------


def icosphere(subdiv, radius=1.0):
    """A subdivided icosahedron: (vertices [V, 3] float64, faces [20 * 4^subdiv, 3]),
    counter-clockwise seen from outside."""
    p = (1.0 + 5.0 ** 0.5) / 2.0
    verts = [(-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p), (0, -1, -p),
             (0, 1, -p), (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1)]
    verts = [tuple(c / math.sqrt(sum(q * q for q in v)) for c in v) for v in verts]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(subdiv):
        mid = {}

        def midpoint(i, j):
            key = (min(i, j), max(i, j))
            if key not in mid:
                a, b = verts[i], verts[j]
                m = [(a[q] + b[q]) / 2 for q in range(3)]
                n = math.sqrt(sum(c * c for c in m))
                verts.append(tuple(c / n for c in m))
                mid[key] = len(verts) - 1
            return mid[key]

        nf = []
        for a, b, c in faces:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            nf += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = nf
    v = torch.tensor(verts, dtype=torch.float64) * radius
    return v, torch.tensor(faces, dtype=torch.long)


def look_at(position, target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0)):
    """(R, t) of a camera at position looking at target (OpenGL camera space:
    x right, y up, looking down -z)."""
    pos = torch.tensor(position, dtype=torch.float64)
    fwd = torch.tensor(target, dtype=torch.float64) - pos
    fwd = fwd / fwd.norm()
    right = torch.linalg.cross(fwd, torch.tensor(up, dtype=torch.float64))
    right = right / right.norm()
    upv = torch.linalg.cross(right, fwd)
    R = torch.stack([right, upv, -fwd])
    return R, -R @ pos


def six_cameras(res=128, fov_deg=50.0, distance=3.0):
    """The six fixed cameras of DESIGN.md section 6 (front, back, left, right, top, bottom)."""
    f = (res / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
    c = (res - 1) / 2.0
    d = distance
    spec = [((0, 0, d), (0, 1, 0)), ((0, 0, -d), (0, 1, 0)), ((-d, 0, 0), (0, 1, 0)),
            ((d, 0, 0), (0, 1, 0)), ((0, d, 0), (0, 0, -1)), ((0, -d, 0), (0, 0, 1))]
    cams = []
    for pos, up in spec:
        R, t = look_at(tuple(float(q) for q in pos), up=tuple(float(q) for q in up))
        cams.append(Camera(R, t, f, f, c, c, res, res))
    return cams


def synthetic_case(batch=1, views=1, subdiv=4, res=128, radius=0.5, sigma=1e-4, eps=1e-4, near=0.1,
                   jitter=0.0, seed=0, grad_output=False):
    """An icosphere of radius `radius` (20 * 4^subdiv faces) seen by the first
    `views` of the six cameras at distance 3 (50 degrees: fx = fy = (res/2) /
    tan(25 deg), cx = cy = (res-1)/2); each of the `batch` meshes gets its own
    radial jitter (relative amplitude `jitter`)."""
    gen = torch.Generator().manual_seed(seed)
    v, f = icosphere(subdiv, radius)
    meshes = []
    for _ in range(batch):
        s = 1.0 + jitter * (2.0 * torch.rand(v.shape[0], 1, generator=gen, dtype=DTYPE) - 1.0)
        meshes.append(v * s)
    cams = six_cameras(res)
    cams = [cams[k % 6] for k in range(views)]
    case = {"sigma": sigma, "eps": eps, "near": near, "faces": f, "vertices": torch.stack(meshes),
            "cameras": cams}
    if grad_output:
        case["grad_output"] = torch.rand(batch, views, res, res, generator=gen, dtype=DTYPE) * 2 - 1
    return case


# --- command line ------------------------------------------------------------


def cmd_check(args):
    case = load_case(args.case)
    for key in ("silhouettes", "grad_vertices"):
        if key not in case:
            print(f"{args.case}: no \"{key}\" to check (a timing case?)", file=sys.stderr)
            return 2
    behind = faces_behind_near(case)
    if behind:
        print(f"warning: {behind} (mesh, camera, face) triples have a vertex at w <= near = {case['near']:g}: "
              "out of the reference's scope, where the two may differ", file=sys.stderr)
    t = time.perf_counter()
    ref = render_case(case, True, args.chunk_pairs, want_x=True, progress=args.verbose)
    seconds = time.perf_counter() - t
    S, G = ref["silhouettes"], ref["grad_vertices"]
    S_rust, G_rust = case["silhouettes"].reshape(S.shape), case["grad_vertices"].reshape(G.shape)
    verr = (S - S_rust).abs()
    near_cut = ref["cut_margin"] <= args.cut_band
    verr_checked = torch.where(near_cut, torch.zeros_like(verr), verr) if args.cut_band > 0 else verr
    gerr = (G - G_rust).abs()
    gmax = max(float(G.abs().max()), 1e-12) if G.numel() else 1e-12
    out = {
        "max_abs_value_err": float(verr.max()),
        "max_abs_grad_err": float(gerr.max()) if gerr.numel() else 0.0,
        "max_rel_grad_err": (float(gerr.max()) if gerr.numel() else 0.0) / gmax,
        "max_abs_ref_grad": gmax,
        "pixels": int(S.numel()),
        "faces": int(case["faces"].shape[0]),
        "images": int(S.shape[0] * S.shape[1]),
        "faces_behind_near": behind,
        "seconds": seconds,
    }
    if args.cut_band > 0:
        out["cut_band"] = args.cut_band
        out["pixels_near_cut"] = int(near_cut.sum())
        out["max_abs_value_err_off_cut"] = float(verr_checked.max())
    print(json.dumps(out))
    ok = True
    if float(verr_checked.max()) > args.tol_value or not torch.isfinite(S_rust).all():
        ok = False
        b, k, i, j = [int(q) for q in torch.unravel_index(torch.argmax(torch.nan_to_num(verr_checked, nan=math.inf)),
                                                        verr.shape)]
        print(f"value error {float(verr[b, k, i, j]):.3e} > {args.tol_value:g} at batch {b}, camera {k}, "
              f"pixel (row {i}, column {j}): reference {float(S[b, k, i, j]):.9g}, rust "
              f"{float(S_rust[b, k, i, j]):.9g}; nearest support-cut decision there |x + T| = "
              f"{float(ref['cut_margin'][b, k, i, j]):.3e} (see --cut-band)", file=sys.stderr)
    if out["max_rel_grad_err"] > args.tol_grad or not torch.isfinite(G_rust).all():
        ok = False
        b, vi, c = [int(q) for q in torch.unravel_index(torch.argmax(torch.nan_to_num(gerr, nan=math.inf)), gerr.shape)]
        print(f"gradient error {float(gerr[b, vi, c]):.3e} (relative {out['max_rel_grad_err']:.3e} > "
              f"{args.tol_grad:g}, relative to the largest reference gradient {gmax:.3e}) at batch {b}, "
              f"vertex {vi}, coordinate {'xyz'[c]}: reference {float(G[b, vi, c]):.9g}, rust "
              f"{float(G_rust[b, vi, c]):.9g}", file=sys.stderr)
    return 0 if ok else 1


def cmd_time(args):
    case = load_case(args.case)
    B, K = case["vertices"].shape[0], len(case["cameras"])
    total = B * K
    n = total if args.images is None else max(1, min(args.images, total))
    H, W = case["cameras"][0].height, case["cameras"][0].width
    F = int(case["faces"].shape[0])
    fwd, bwd, tot, cpu = [], [], [], []
    for _ in range(args.reps):
        for m in range(n):
            b, k = divmod(m, K)
            g = case["grad_output"][b, k] if "grad_output" in case else torch.ones(H, W, dtype=DTYPE)
            tm = {}
            t, c = time.perf_counter(), time.process_time()
            render_image(case["vertices"][b], case["faces"], case["cameras"][k], case["sigma"], case["eps"],
                         g, args.chunk_pairs, timings=tm)
            tot.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
            fwd.append(tm["forward"])
            bwd.append(tm["backward"])
    med = statistics.median(tot)
    out = {
        "median_s_per_image": med,
        "median_forward_s_per_image": statistics.median(fwd),
        "median_backward_s_per_image": statistics.median(bwd),
        "all_s": tot,
        "median_cpu_s_per_image": statistics.median(cpu),  # this process's CPU time, all threads
        "images_timed": n, "reps": args.reps,
        "images_in_case": total,
        "extrapolated_case_s": med * total,
        "faces": F, "width": W, "height": H,
        "pairs_per_image": H * W * F,
        "ns_per_pair": med / (H * W * F) * 1e9,
        "chunk_pairs": args.chunk_pairs,
        "torch": torch.__version__,
        "threads": torch.get_num_threads(),
        "dtype": "float64",
    }
    print(json.dumps(out))
    return 0


def cmd_synth(args):
    case = synthetic_case(args.batch, args.views, args.subdiv, args.res, args.radius, args.sigma, args.eps,
                          jitter=args.jitter, seed=args.seed, grad_output=True)
    if args.with_outputs:
        ref = render_case(case, True, args.chunk_pairs)
        case["silhouettes"] = ref["silhouettes"]
        case["grad_vertices"] = ref["grad_vertices"]
    with open(args.out, "w") as fh:
        json.dump(case_to_json(case), fh)
    print(json.dumps({"out": args.out, "faces": int(case["faces"].shape[0]),
                      "vertices": int(case["vertices"].shape[1]), "images": args.batch * args.views}))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check", help="compare a case's Rust silhouettes and gradients with the reference")
    c.add_argument("case")
    c.add_argument("--tol-value", type=float, default=1e-5)
    c.add_argument("--tol-grad", type=float, default=1e-4,
                   help="on max |g_ref - g| / max |g_ref|")
    c.add_argument("--cut-band", type=float, default=0.0,
                   help="leave out of the value tolerance the pixels that have a pair with |x + T| <= this "
                        "(a support-cut decision that rounding may flip); 0: check every pixel")
    c.add_argument("--chunk-pairs", type=int, default=DEFAULT_CHUNK_PAIRS)
    c.add_argument("--verbose", action="store_true")
    c.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own)")
    t = sub.add_parser("time", help="time the dense forward + backward per image")
    t.add_argument("case")
    t.add_argument("--images", type=int, default=None, help="first N (mesh, camera) images (default all)")
    t.add_argument("--reps", type=int, default=1)
    t.add_argument("--chunk-pairs", type=int, default=DEFAULT_CHUNK_PAIRS)
    t.add_argument("--threads", type=int, default=None, help="torch threads (default: torch's own)")
    s = sub.add_parser("synth", help="write a synthetic icosphere case")
    s.add_argument("--out", required=True)
    s.add_argument("--batch", type=int, default=1)
    s.add_argument("--views", type=int, default=1)
    s.add_argument("--subdiv", type=int, default=4)
    s.add_argument("--res", type=int, default=128)
    s.add_argument("--radius", type=float, default=0.5)
    s.add_argument("--sigma", type=float, default=1e-4)
    s.add_argument("--eps", type=float, default=1e-4)
    s.add_argument("--jitter", type=float, default=0.0)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--with-outputs", action="store_true",
                   help="also store the reference's silhouettes and gradients (a case `check` accepts)")
    s.add_argument("--chunk-pairs", type=int, default=DEFAULT_CHUNK_PAIRS)
    args = ap.parse_args(argv)
    if torch is None:
        print(f"skipped: torch is not installed in {sys.executable}")
        return 0
    if getattr(args, "threads", None):
        torch.set_num_threads(args.threads)
    return {"check": cmd_check, "time": cmd_time, "synth": cmd_synth}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
