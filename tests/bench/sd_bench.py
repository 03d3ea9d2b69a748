"""The mesh generator (SD-Net + DM-Net + confidence net, DESIGN.md section 6)
in Burn (`rdsr-train sd-bench`, the flex CPU backend) next to the same
networks in PyTorch CPU at 2 threads, measured in the same run, at the
paper's sizes (configs/sd-paper.toml + configs/sr-paper.toml, batch 12,
128x128) and at the small preset's (configs/sd-small.toml +
configs/sr-small.toml, batch 8, 32x32). Writes tests/bench/results/sd.md.

The PyTorch peer, written here from the Rust sources (train/src/nets,
train/src/tasks/sd/, train/src/losses), sizes read from the TOMLs:

* SD-Net: ResNet trunk in torchvision's layout (hand-written: torchvision is
  not in the bench venv; random weights) on (sketch, mask, zeros),
  vertex-align pooling at the template's vertices (F.grid_sample, bilinear,
  align_corners=False, zeros outside, at the front camera's projection),
  xyz appended, graph convolutions `W0 f + b + W1 sum_{neighbours} f`
  (LeakyReLU 0.01; the neighbour sum is a torch.sparse.mm with the
  template's symmetric 0/1 adjacency, or `--neighbour-sum index_add`; W1 runs
  on the narrower side, as train/src/nets/graph.rs), Linear + tanh;
* DM-Net: the bilinear U-Net (2 -> 1) + tanh, sampled with grid_sample at
  the coarse mesh's projections, added along its detached vertex normals on
  the front-facing vertices;
* the confidence net (4x4 stride-2 convs + GroupNorm + LeakyReLU 0.2,
  transposed convs + GroupNorm + ReLU, 3x3 head, sigmoid, 6 maps);
* the loss's frozen part: SR-Net (U-Net 3 -> 2, eval mode, no gradients of
  its own) on a normal map, Eq. 9's masked L1 and the VGG16 perceptual term
  (four levels, random frozen weights) of Eq. 10-11, Eq. 7-8 on six
  silhouettes, and the regularisers of Eq. 12-14.

NOT in the peer: the soft rasteriser (PyTorch3D is not installed; ours is
timed separately in tests/bench/results/softras.md). The rendered normal map
and silhouettes are replaced by differentiable stand-ins of the same shapes
computed from the vertices (a fixed random image plus 0.1 x the batch item's
mean vertex, broadcast), so that the backward through the frozen SR-Net and
VGG16 into the vertices is included, but the renderer's own forward and
backward are not.

Each PyTorch preset runs in a subprocess of its own (`--worker`), so that
its peak memory (getrusage max RSS) is its own.

Run from the repository root with the bench venv (make bench-sd):
    .venv-bench/bin/python tests/bench/sd_bench.py [--skip-paper] [--paper-steps 1] [--torch-paper-steps 2]
"""

import argparse
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from benchlib import copy_bins, cpu_and_memory, failed_section, git_revision, load, write_report  # noqa: E402

ROOT = HERE.parents[1]
RESULTS = HERE / "results" / "sd.md"
CAMERA_DISTANCE = 3.0
FOV_DEG = 50.0


# --------------------------------------------------------------------------------------------
# The PyTorch peer (runs in the worker subprocess).


def read_obj(path):
    verts, faces = [], []
    for line in Path(path).read_text().splitlines():
        p = line.split()
        if not p:
            continue
        if p[0] == "v":
            verts.append([float(x) for x in p[1:4]])
        elif p[0] == "f":
            faces.append([int(x.split("/")[0]) - 1 for x in p[1:4]])
    return verts, faces


def worker(args):
    import torch
    import torch.nn as nn
    import torch.nn.functional as F

    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    sd = tomllib.loads(Path(args.config).read_text())
    sr = tomllib.loads(Path(args.sr_config).read_text())
    m = sd["model"]
    r = m["resolution"]
    b = args.batch
    verts_l, faces_l = read_obj(args.template)
    nv = len(verts_l)
    template = torch.tensor(verts_l, dtype=torch.float32)
    faces = torch.tensor(faces_l, dtype=torch.long)

    # Topology: undirected edges, the two faces on each edge, the degree.
    edge_faces = {}
    for fi, f in enumerate(faces_l):
        for k in range(3):
            a, c = f[k], f[(k + 1) % 3]
            edge_faces.setdefault((min(a, c), max(a, c)), []).append(fi)
    edges = torch.tensor(sorted(edge_faces), dtype=torch.long)
    pairs = torch.tensor([edge_faces[e] for e in sorted(edge_faces) if len(edge_faces[e]) == 2], dtype=torch.long)
    src = torch.cat([edges[:, 0], edges[:, 1]])
    dst = torch.cat([edges[:, 1], edges[:, 0]])
    degree = torch.zeros(nv).index_add_(0, dst, torch.ones(dst.numel()))
    adjacency = torch.sparse_coo_tensor(torch.stack([dst, src]), torch.ones(dst.numel()), (nv, nv),
                                        check_invariants=False).coalesce()

    def neighbour_sum(f):
        """sum_{q in N(p)} f_q for f [B, V, C]."""
        if args.neighbour_sum == "sparse":
            bb, v, c = f.shape
            x = f.transpose(0, 1).reshape(v, bb * c)
            return torch.sparse.mm(adjacency, x).reshape(v, bb, c).transpose(0, 1)
        return torch.zeros_like(f).index_add_(1, dst, f.index_select(1, src))

    # The front camera (at (0, 0, d), looking at the origin, up +y), pixel centres at integers.
    half = math.tan(math.radians(FOV_DEG / 2))
    fx = fy = (r / 2) / half
    cx = cy = r / 2 - 0.5

    def grid(v):
        """grid_sample coordinates [B, 1, V, 2] of vertices [B, V, 3]."""
        depth = CAMERA_DISTANCE - v[..., 2]
        u = cx + fx * v[..., 0] / depth
        vv = cy - fy * v[..., 1] / depth
        return torch.stack([(2 * u + 1) / r - 1, (2 * vv + 1) / r - 1], -1).unsqueeze(1)

    def sample(fm, g):
        """[B, V, C] bilinear samples of fm [B, C, h, w] at g [B, 1, V, 2]."""
        return F.grid_sample(fm, g, mode="bilinear", padding_mode="zeros", align_corners=False).squeeze(2).transpose(1, 2)

    def vertex_normals(v):
        """Angle-weighted unit vertex normals [B, V, 3] (train/src/render.rs)."""
        p = [v[:, faces[:, k]] for k in range(3)]
        e01, e02, e12 = p[1] - p[0], p[2] - p[0], p[2] - p[1]
        cross = torch.cross(e01, e02, dim=2)
        ln = (cross * cross).sum(2, keepdim=True).add(1e-24).sqrt()
        unit = cross / ln
        dot = lambda a, c: (a * c).sum(2, keepdim=True)
        angles = [torch.atan2(ln, dot(e01, e02)), torch.atan2(ln, -dot(e01, e12)), torch.atan2(ln, dot(e02, e12))]
        s = torch.zeros_like(v)
        for k in range(3):
            s.index_add_(1, faces[:, k], unit * angles[k])
        return s / (s * s).sum(2, keepdim=True).add(1e-20).sqrt()

    # ---- networks
    class Bottleneck(nn.Module):
        def __init__(self, cin, width, stride, mom):
            super().__init__()
            cout = width * 4
            self.conv1 = nn.Conv2d(cin, width, 1, bias=False)
            self.bn1 = nn.BatchNorm2d(width, momentum=mom)
            self.conv2 = nn.Conv2d(width, width, 3, stride, 1, bias=False)
            self.bn2 = nn.BatchNorm2d(width, momentum=mom)
            self.conv3 = nn.Conv2d(width, cout, 1, bias=False)
            self.bn3 = nn.BatchNorm2d(cout, momentum=mom)
            self.downsample = None
            if stride != 1 or cin != cout:
                self.downsample = nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False),
                                                nn.BatchNorm2d(cout, momentum=mom))

        def forward(self, x):
            idn = x if self.downsample is None else self.downsample(x)
            y = F.relu(self.bn1(self.conv1(x)))
            y = F.relu(self.bn2(self.conv2(y)))
            return F.relu(self.bn3(self.conv3(y)) + idn)

    class ResNet(nn.Module):
        """torchvision's resnet50 layout (v1.5) without avgpool and fc."""

        def __init__(self, c):
            super().__init__()
            w, mom = c["width"], c["batch_norm_momentum"]
            self.stem_downsample = c["stem_downsample"]
            self.conv1 = nn.Conv2d(c["in_channels"], w, 7, 2 if self.stem_downsample else 1, 3, bias=False)
            self.bn1 = nn.BatchNorm2d(w, momentum=mom)
            cin = w
            layers = []
            for k, n in enumerate(c["blocks"]):
                blocks = []
                for i in range(n):
                    blocks.append(Bottleneck(cin, w << k, (1 if k == 0 else 2) if i == 0 else 1, mom))
                    cin = (w << k) * 4
                layers.append(nn.Sequential(*blocks))
            self.layer1, self.layer2, self.layer3, self.layer4 = layers
            self.out_channels = cin

        def forward(self, x):
            x = F.relu(self.bn1(self.conv1(x)))
            if self.stem_downsample:
                x = F.max_pool2d(x, 3, 2, 1)
            return self.layer4(self.layer3(self.layer2(self.layer1(x))))

    class GraphConv(nn.Module):
        def __init__(self, cin, cout):
            super().__init__()
            bound = 1 / math.sqrt(cin * 7.0)
            self.w0 = nn.Linear(cin, cout)
            self.w1 = nn.Linear(cin, cout, bias=False)
            for p in (self.w0.weight, self.w0.bias, self.w1.weight):
                nn.init.uniform_(p, -bound, bound)
            self.narrow_out = cout < cin

        def forward(self, f):
            nb = neighbour_sum(self.w1(f)) if self.narrow_out else self.w1(neighbour_sum(f))
            return self.w0(f) + nb

    align_grid = grid(template.unsqueeze(0)).expand(b, 1, nv, 2).contiguous()

    class SdNet(nn.Module):
        def __init__(self, c):
            super().__init__()
            self.trunk = ResNet(c["resnet"])
            cin = self.trunk.out_channels + 3
            self.graph = nn.ModuleList()
            for _ in range(c["graph_layers"]):
                self.graph.append(GraphConv(cin, c["graph_width"]))
                cin = c["graph_width"]
            self.head = nn.Linear(cin, 3)
            bound = 0.01 / math.sqrt(cin)
            nn.init.uniform_(self.head.weight, -bound, bound)
            nn.init.uniform_(self.head.bias, -bound, bound)
            self.offset_scale = c.get("offset_scale", 1.0)

        def forward(self, x):
            fm = self.trunk(x)
            f = torch.cat([sample(fm, align_grid[: x.shape[0]]), template.expand(x.shape[0], nv, 3)], 2)
            for g in self.graph:
                f = F.leaky_relu(g(f), 0.01)
            return torch.tanh(self.head(f)) * self.offset_scale

    class ConfidenceNet(nn.Module):
        def __init__(self, c):
            super().__init__()
            g, cin = c.get("groups", 8), 1
            self.down = nn.ModuleList()
            for w in c["encoder_widths"]:
                self.down.append(nn.Sequential(nn.Conv2d(cin, w, 4, 2, 1), nn.GroupNorm(g, w)))
                cin = w
            self.up = nn.ModuleList()
            for w in c["decoder_widths"]:
                self.up.append(nn.Sequential(nn.ConvTranspose2d(cin, w, 4, 2, 1), nn.GroupNorm(g, w)))
                cin = w
            self.head = nn.Conv2d(cin, 6, 3, padding=1)

        def forward(self, x):
            for d in self.down:
                x = F.leaky_relu(d(x), 0.2)
            for u in self.up:
                x = F.relu(u(x))
            return torch.sigmoid(self.head(x))

    from torch_nets import UNet, vgg16_features, vgg_features

    sdnet = SdNet(m["sdnet"])
    dmnet = UNet(m["dm"], 2, 1)
    conf = ConfidenceNet(m["confidence"])
    srnet = UNet(sr["model"], 3, 2).eval()
    vgg = vgg16_features().eval()
    for net in (srnet, vgg):
        for p in net.parameters():
            p.requires_grad_(False)
    nets = nn.ModuleList([sdnet, dmnet, conf]).train()
    opt = torch.optim.Adam(nets.parameters(), lr=1e-4, betas=(0.9, 0.999), eps=1e-8)
    disp_scale = m.get("displacement_scale", 0.05)
    eye = torch.tensor([0.0, 0.0, CAMERA_DISTANCE])

    def count(net):
        trainable = sum(p.numel() for p in net.parameters())
        stats = sum(t.numel() for n, t in net.named_buffers() if n.endswith(("running_mean", "running_var")))
        return {"trainable": trainable, "with_running_stats": trainable + stats}

    def predict(sketch, mask):
        x = torch.cat([sketch, mask, torch.zeros_like(sketch)], 1)
        coarse = template + sdnet(x)
        displacement = torch.tanh(dmnet(torch.cat([sketch, mask], 1))) * disp_scale
        with torch.no_grad():
            normals = vertex_normals(coarse)
            facing = ((normals * (eye - coarse)).sum(2, keepdim=True) > 0).float()
        d = sample(displacement, grid(coarse))
        verts = coarse + normals * (d * facing)
        return verts, displacement, conf(sketch)

    # Synthetic batch (the formula of train/src/bench.rs `synthetic`).
    rr = r * r
    idx = torch.arange(rr)
    fval = lambda k, c: ((k * 31 + c * 17 + idx * 7919) % 1000).float() / 1000
    sketch = torch.stack([(fval(k, 3) > 0.9).float() for k in range(b)]).view(b, 1, r, r)
    mask = torch.stack([(fval(k, 4) > 0.5).float() for k in range(b)]).view(b, 1, r, r)
    target_sil = mask.expand(b, 6, r, r).contiguous()
    inner = -F.max_pool2d(-F.pad(mask, (1, 1, 1, 1), value=0.0), 3, 1)  # 3x3 erosion, outside = background
    lines = torch.maximum(F.max_pool2d(mask, 3, 1, 1), (sketch > 0.5).float())
    g = torch.Generator().manual_seed(2)
    base_normal = torch.rand(b, 3, r, r, generator=g)
    base_sil = torch.rand(b, 6, r, r, generator=g) * 4 - 2

    def feats(x):
        return vgg_features(vgg, x)

    with torch.no_grad():
        target_feats = feats(sketch * lines)

    def loss_of(verts, conf_maps):
        w = sd["loss"]
        # Stand-ins for the renderer's outputs (see the module docstring).
        vm = verts.mean(1)  # [B, 3]
        normal = base_normal + 0.1 * vm[:, :, None, None]
        sil = torch.sigmoid(base_sil + vm.sum(1)[:, None, None, None])
        # Eq. 7, Eq. 8 (confidence detached).
        l_conf = (conf_maps * (sil - target_sil) ** 2).mean() + ((1 - conf_maps) ** 2).mean()
        cw = conf_maps.detach()
        inter = sil * target_sil
        union = sil + target_sil - inter
        l_iou = (1 - (inter * cw).flatten(2).sum(2) / ((union * cw).flatten(2).sum(2) + 1e-6)).mean()
        # Eq. 9-11 through the frozen SR-Net and VGG16.
        sk = torch.sigmoid(srnet(normal))[:, 0:1]
        l_sketch = ((sk - sketch).abs() * inner).mean()
        l_perc = sum(((p - q) ** 2).mean() for p, q in zip(feats(sk * lines), target_feats))
        # Eq. 12-14.
        lap = verts - neighbour_sum(verts) / degree[None, :, None]
        l_lap = lap.abs().sum(2).mean()
        d = verts[:, edges[:, 0]] - verts[:, edges[:, 1]]
        l_edge = (d * d).sum(2).mean()
        p = [verts[:, faces[:, k]] for k in range(3)]
        n = torch.cross(p[1] - p[0], p[2] - p[0], dim=2)
        n = n / (n * n).sum(2, keepdim=True).add(1e-20).sqrt()
        l_nc = (1 - (n[:, pairs[:, 0]] * n[:, pairs[:, 1]]).sum(2)).mean()
        return (l_conf + l_iou + w["sketch_weight"] * l_sketch + w["perceptual_weight"] * l_perc
                + w["laplacian_weight"] * l_lap + w["edge_weight"] * l_edge + w["normal_weight"] * l_nc)

    def networks_fb():
        t = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        verts, disp, c = predict(sketch, mask)
        (verts.sum() + disp.sum() + c.sum()).backward()
        return time.perf_counter() - t

    def step():
        t0 = time.perf_counter()
        opt.zero_grad(set_to_none=True)
        verts, disp, c = predict(sketch, mask)
        t1 = time.perf_counter()
        loss = loss_of(verts, c)
        loss.detach().item()
        t2 = time.perf_counter()
        loss.backward()
        t3 = time.perf_counter()
        opt.step()
        t4 = time.perf_counter()
        return {"networks_forward": t1 - t0, "frozen_and_losses_forward": t2 - t1, "backward": t3 - t2,
                "adam": t4 - t3, "step": t4 - t0}

    fb = [networks_fb() for _ in range(args.steps + 1)][1:]
    steps = [step() for _ in range(args.steps + 1)][1:]
    split = {k: [s[k] for s in steps] for k in steps[0]}
    ru = resource.getrusage(resource.RUSAGE_SELF)
    out = {"version": torch.__version__, "threads": torch.get_num_threads(), "batch": b, "resolution": r,
           "vertices": nv, "neighbour_sum": args.neighbour_sum, "networks_forward_backward": fb, **split,
           "parameters_sdnet": count(sdnet), "parameters_dmnet": count(dmnet), "parameters_confidence": count(conf),
           "peak_rss_mib": ru.ru_maxrss / 1024.0}
    print(json.dumps(out))


# --------------------------------------------------------------------------------------------
# The driver.


def run_json(cmd, log, timeout):
    t = time.perf_counter()
    r = subprocess.run([str(c) for c in cmd], cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    Path(log).write_text(f"$ {' '.join(str(c) for c in cmd)}\n{r.stdout}\n--- stderr\n{r.stderr}")
    if r.returncode != 0:
        raise RuntimeError(f"{Path(str(cmd[0])).name} exited {r.returncode}:\n{r.stderr.strip()[-3000:]}")
    text = r.stdout.strip()
    return json.loads(text[text.index("{"):]), time.perf_counter() - t


def med(v):
    return statistics.median(v) if v else float("nan")


def fmt_s(v):
    return f"{v:.3f}" if v < 10 else f"{v:.1f}"


def preset_section(name, rust, torch_r, args, one_thread=None):
    br, bt = rust, torch_r
    rows = []

    def row(label, rv, tv, ratio=True):
        rm = rv["median"] if isinstance(rv, dict) else (rv if rv is not None else float("nan"))
        rs = rv["seconds"] if isinstance(rv, dict) else []
        tm = med(tv) if isinstance(tv, list) else (tv if tv is not None else float("nan"))
        ts = tv if isinstance(tv, list) else []
        rcell = f"{fmt_s(rm)} [{', '.join(fmt_s(x) for x in rs)}]" if rs else (fmt_s(rm) if rm == rm else "-")
        tcell = f"{fmt_s(tm)} [{', '.join(fmt_s(x) for x in ts)}]" if ts else (fmt_s(tm) if tm == tm else "-")
        rat = f"{rm / tm:.2f}" if ratio and rm == rm and tm == tm and tm > 0 else "-"
        rows.append(f"| {label} | {rcell} | {tcell} | {rat} |")
        return rm, tm

    nr, nt = row("**networks forward + backward** (s)", br["networks_forward_backward"],
                 bt["networks_forward_backward"])
    row("training step (s; Rust: with the renderer, PyTorch: stand-ins)", br["step"], bt["step"], ratio=False)
    row("&nbsp;&nbsp;networks forward", br["networks_forward"], bt["networks_forward"])
    row("&nbsp;&nbsp;renderer forward (soft silhouettes x 6 + front maps)", br["render_forward"], None, ratio=False)
    row("&nbsp;&nbsp;frozen SR-Net + VGG16 + losses forward", br["frozen_and_losses_forward"],
        bt["frozen_and_losses_forward"])
    row("&nbsp;&nbsp;backward (Rust: with the renderer's)", br["backward"], bt["backward"], ratio=False)
    row("&nbsp;&nbsp;Adam", br["adam"], bt["adam"])
    rows.append(f"| peak memory, max RSS of the process (MiB) | {br['peak_rss_mib']:.0f} | {bt['peak_rss_mib']:.0f} | "
                f"{br['peak_rss_mib'] / bt['peak_rss_mib']:.2f} |")
    pt = lambda k: bt[k]
    params = (f"Parameters (Burn's `num_params`, which counts BatchNorm running statistics / PyTorch trainable, "
              f"and PyTorch with running mean and variance): SD-Net {br['parameters_sdnet']:,} / "
              f"{pt('parameters_sdnet')['trainable']:,} ({pt('parameters_sdnet')['with_running_stats']:,}), "
              f"DM-Net {br['parameters_dmnet']:,} / {pt('parameters_dmnet')['trainable']:,} "
              f"({pt('parameters_dmnet')['with_running_stats']:,}), confidence net {br['parameters_confidence']:,} / "
              f"{pt('parameters_confidence')['trainable']:,}.")
    best, against = nt, "PyTorch at 2 threads"
    if one_thread is not None and med(one_thread["networks_forward_backward"]) < nt:
        best, against = med(one_thread["networks_forward_backward"]), "PyTorch at 1 thread, its faster run here"
    goal = "met" if nr <= best else "not met"
    body = [
        f"Batch {br['batch']}, {br['resolution']}x{br['resolution']}, {br['vertices']} template vertices; Burn "
        f"backend `{br['backend']}` ({br['threads']} rayon threads), PyTorch {bt['version']} ({bt['threads']} "
        f"threads, neighbour sum by `{'torch.sparse.mm' if bt['neighbour_sum'] == 'sparse' else 'index_add_'}`). "
        f"Median of the timed repetitions after one warm-up (all of them in brackets): Burn {len(br['step']['seconds'])}, "
        f"PyTorch {len(bt['step'])}.",
        "",
        "| measurement | Burn (flex) | PyTorch CPU | Burn / PyTorch |",
        "|---|---:|---:|---:|",
        *rows,
        "",
        params,
        "",
    ]
    if one_thread is not None:
        t1 = one_thread["networks_forward_backward"]
        body += [f"The same PyTorch preset at **1 thread** (a check on thread contention: on a shared 2-core machine, "
                 f"2 OpenMP threads can lose much more than half the machine): networks forward + backward "
                 f"{fmt_s(med(t1))} s [{', '.join(fmt_s(x) for x in t1)}], step {fmt_s(med(one_thread['step']))} s; "
                 f"Burn / PyTorch (1 thread) = {nr / med(t1):.2f} for the networks.", ""]
    body += [f"Goal \"networks forward + backward no slower than PyTorch\" (Burn / PyTorch <= 1.0, against "
             f"{against}): **{goal}** ({nr / best:.2f})."]
    return body, {"ratio": nr / nt, "rust": nr, "torch": nt, "best": best, "against": against}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin-dir", default=str(ROOT / "target" / "release"))
    ap.add_argument("--paper-steps", type=int, default=1, help="Rust timed steps at paper size (after a warm-up)")
    ap.add_argument("--torch-paper-steps", type=int, default=2, help="PyTorch timed steps at paper size")
    ap.add_argument("--small-steps", type=int, default=3, help="Rust timed steps of the small preset")
    ap.add_argument("--torch-small-steps", type=int, default=5, help="PyTorch timed steps of the small preset")
    ap.add_argument("--no-one-thread", action="store_true",
                    help="skip the extra PyTorch run of the small preset at 1 thread")
    ap.add_argument("--skip-paper", action="store_true")
    ap.add_argument("--skip-small", action="store_true")
    ap.add_argument("--neighbour-sum", choices=["sparse", "index_add"], default="sparse")
    ap.add_argument("--timeout", type=int, default=3600, help="seconds for each command")
    ap.add_argument("--out", default=str(RESULTS))
    ap.add_argument("--shared-note", default="",
                    help="a sentence on what else ran on the machine (written into the report)")
    # Worker mode (one PyTorch preset in this process).
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--config")
    ap.add_argument("--sr-config")
    ap.add_argument("--template")
    ap.add_argument("--batch", type=int)
    ap.add_argument("--steps", type=int)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    if args.worker:
        worker(args)
        return

    load0 = load()
    work = Path(tempfile.mkdtemp(prefix="sd-bench-"))
    logs = work / "logs"
    logs.mkdir()
    bins = copy_bins(Path(args.bin_dir), ["rdsr-train"], work, "sd_bench")
    train = bins / "rdsr-train"
    presets = []
    if not args.skip_small:
        presets.append(("Small preset", "configs/sd-small.toml", "configs/sr-small.toml", 8, args.small_steps,
                        args.torch_small_steps))
    if not args.skip_paper:
        presets.append(("Paper size", "configs/sd-paper.toml", "configs/sr-paper.toml", 12, args.paper_steps,
                        args.torch_paper_steps))
    sections, summary, walls, torch_version = [], [], {}, "n/a"
    for name, cfg, srcfg, batch, rsteps, tsteps in presets:
        try:
            level = tomllib.loads((ROOT / cfg).read_text())["model"]
            obj = work / f"template-{level['template_level']}.obj"
            run_json_plain = subprocess.run(
                [str(train), "template", "--level", str(level["template_level"]), "--radius",
                 str(level["template_radius"]), "--out", str(obj)], cwd=ROOT, capture_output=True, text=True)
            if run_json_plain.returncode != 0:
                raise RuntimeError(f"rdsr-train template: {run_json_plain.stderr}")
            tag = name.split()[0].lower()
            print(f"[sd_bench] {name}: rdsr-train sd-bench ...", file=sys.stderr, flush=True)
            l0 = load()
            rust, rw = run_json([train, "sd-bench", "--config", cfg, "--sr-config", srcfg, "--batch", batch,
                                 "--steps", rsteps], logs / f"{tag}-rust.log", args.timeout)
            print(f"[sd_bench] {name}: Rust done in {rw:.0f} s; PyTorch ...", file=sys.stderr, flush=True)
            l1 = load()
            tr, tw = run_json([sys.executable, __file__, "--worker", "--config", cfg, "--sr-config", srcfg,
                               "--template", obj, "--batch", batch, "--steps", tsteps, "--threads", 2,
                               "--neighbour-sum", args.neighbour_sum], logs / f"{tag}-torch.log", args.timeout)
            print(f"[sd_bench] {name}: PyTorch done in {tw:.0f} s", file=sys.stderr, flush=True)
            torch_version = tr["version"]
            walls[name] = (rw, tw)
            t1 = None
            if tag == "small" and not args.no_one_thread:
                t1, _ = run_json([sys.executable, __file__, "--worker", "--config", cfg, "--sr-config", srcfg,
                                  "--template", obj, "--batch", batch, "--steps", tsteps, "--threads", 1,
                                  "--neighbour-sum", args.neighbour_sum], logs / f"{tag}-torch-1thread.log",
                                 args.timeout)
            body, s = preset_section(name, rust, tr, args, t1)
            body += ["", f"Whole processes: `rdsr-train sd-bench` {rw:.0f} s, the PyTorch worker {tw:.0f} s "
                         f"(configs `{cfg}` + `{srcfg}`); load average before Burn {l0}, before PyTorch {l1}, "
                         f"after {load()}."]
            summary.append((name, s))
        except Exception:
            body = failed_section()
        sections.append((f"{name} ({cfg}, batch {batch})", body))

    cpu, mem = cpu_and_memory()
    info = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "revision": git_revision(ROOT),
        "machine": f"{os.cpu_count()} cores (nproc), {cpu}, {mem}",
        "load average": f"before {load0}, after {load()}",
        "software": f"Python {platform.python_version()}, Burn 0.22.1 (flex backend), PyTorch {torch_version} "
                    "(2 threads)",
    }
    if args.shared_note:
        info["shared machine"] = args.shared_note
    scope = [
        "The Rust side is `rdsr-train sd-bench` (train/src/bench.rs `sd_run`): synthetic sketch and mask, the "
        "model of the config (SD-Net + DM-Net + confidence net), the renderer (six soft silhouettes and the front "
        "normal/depth/mask maps), the frozen SR-Net (random weights of the SR config's widths) and VGG16, the loss "
        "of Eq. 6, backward and Adam; then, separately, the networks alone forward + backward of the sum of their "
        "outputs (`networks_forward_backward`).",
        "",
        "The PyTorch peer (tests/bench/sd_bench.py) is the same architecture at the same sizes, written from the "
        "Rust sources. **The renderer is not in it** (PyTorch3D is not installed; ours is timed in "
        "tests/bench/results/softras.md): the rendered normal map and silhouettes are replaced by differentiable "
        "stand-ins of the same shapes computed from the vertices (a fixed random image plus 0.1 x the item's "
        "mean vertex, broadcast), so that its step includes the frozen SR-Net + VGG16 forward and backward into "
        "the vertices but no rasterisation. The PyTorch step is therefore lighter than Burn's by the renderer's "
        "forward and backward: only the networks row is like for like, and the step rows carry no ratio. "
        "Each PyTorch preset runs in its own process (its max RSS includes the interpreter and libtorch); "
        "Burn's max RSS is that of `rdsr-train sd-bench`.",
    ]
    if summary:
        scope += ["", "Summary, networks forward + backward (Burn / PyTorch): "
                  + "; ".join(f"{n}: {s['rust']:.2f} s / {s['torch']:.2f} s = **{s['ratio']:.2f}**"
                              + (f" (against {s['against']}: {s['rust']:.2f} s / {s['best']:.2f} s = "
                                 f"**{s['rust'] / s['best']:.2f}**)" if s['best'] != s['torch'] else "")
                              for n, s in summary) + "."]
    write_report(Path(args.out), "Mesh generator (SD-Net + DM-Net + confidence net) step time",
                 "tests/bench/sd_bench.py", info, [("What is timed", scope)] + sections)
    print(Path(args.out).read_text())


if __name__ == "__main__":
    main()
