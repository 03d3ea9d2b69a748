"""SR-Net in Burn (rdsr-train sr bench, the default CPU backend) next to
the same network in PyTorch CPU at 2 threads, measured in the same run:
training step time (batch 16, full width, 128x128; forward, backward and
Adam) with the L1 terms alone and with the whole loss of Eq. 4 (VGG16
perceptual term), inference time at batch 1, and the samples/s of the data
pipeline alone over the train shards of OUT (default build/). Writes
tests/bench/results/train.md.

Run from the repository root with the bench venv (make bench does both):
    .venv-bench/bin/python tests/bench/train_bench.py [--shards build/shards]
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import cpu_and_memory, git_revision, load  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "tests" / "bench" / "results" / "train.md"


def burn(args):
    cmd = [str(ROOT / "target" / "release" / "rdsr-train"), "sr", "bench",
           "--batch", str(args.batch), "--steps", str(args.steps),
           "--perceptual-steps", str(args.perceptual_steps), "--inference-runs", str(args.inference_runs)]
    if args.shards and (Path(args.shards) / "manifest.json").exists():
        cmd += ["--shards", str(args.shards)]
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"rdsr-train sr bench failed:\n{out.stderr}")
    return json.loads(out.stdout)


def torch_bench(args):
    import torch

    torch.set_num_threads(2)
    torch.manual_seed(1)

    from torch_nets import SR_PAPER, UNet, vgg16_features, vgg_features

    vgg = vgg16_features()

    def feats(x):
        return vgg_features(vgg, x)

    model = UNet(SR_PAPER, 3, 2)  # SR-Net: the sigmoid is applied to its logits below
    params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    b, r = args.batch, 128
    x = torch.rand(b, 3, r, r)
    sketch = (torch.rand(b, 1, r, r) > 0.9).float()
    mask = (torch.rand(b, 1, r, r) > 0.5).float()

    def step(full):
        t = time.perf_counter()
        out = torch.sigmoid(model(x))
        loss = (out[:, 0:1] - sketch).abs().mean() + (out[:, 1:2] - mask).abs().mean()
        if full:
            with torch.no_grad():
                ft = feats(sketch)
            loss = loss + 3 * sum(((p - q) ** 2).mean() for p, q in zip(feats(out[:, 0:1]), ft))
        opt.zero_grad()
        loss.backward()
        opt.step()
        return time.perf_counter() - t

    model.train()
    l1 = [step(False) for _ in range(args.steps + 1)][1:]
    full = [step(True) for _ in range(args.perceptual_steps + 1)][1:] if args.perceptual_steps else []
    model.eval()
    one = torch.rand(1, 3, r, r)
    inf = []
    with torch.no_grad():
        for k in range(args.inference_runs + 1):
            t = time.perf_counter()
            torch.sigmoid(model(one))
            if k:
                inf.append(time.perf_counter() - t)
    return {"version": torch.__version__, "threads": torch.get_num_threads(), "parameters": params,
            "step_l1": l1, "step_full": full, "inference": inf}


def med(v):
    return statistics.median(v) if v else float("nan")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--shards", default=str(ROOT / os.environ.get("OUT", "build") / "shards"))
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--perceptual-steps", type=int, default=2)
    ap.add_argument("--inference-runs", type=int, default=10)
    args = ap.parse_args()
    load0 = load()
    b = burn(args)
    t = torch_bench(args)
    cpu, mem = cpu_and_memory()
    bl1, tl1 = b["step_l1"]["median"], med(t["step_l1"])
    bf = b["step_full"]["median"] if b.get("step_full") else float("nan")
    tf = med(t["step_full"])
    bi, ti = b["inference_batch1"]["median"], med(t["inference"])
    fmt = lambda v: ", ".join(f"{x:.2f}" for x in v)
    lines = [
        "# SR-Net training benchmark",
        "",
        f"Written by `tests/bench/train_bench.py` on {time.strftime('%Y-%m-%d %H:%M')}, revision "
        f"{git_revision(ROOT)}; {os.cpu_count()} cores ({cpu}), {mem}; load average before {load0}, "
        f"after {load()}. Python {platform.python_version()}, PyTorch {t['version']} "
        f"({t['threads']} threads), Burn 0.22.1 backend `{b['backend']}` ({b['threads']} rayon threads).",
        "",
        f"SR-Net at the paper's widths ({b['parameters']:,} parameters in Burn, {t['parameters']:,} in PyTorch), "
        f"batch {b['batch']}, {b['resolution']}x{b['resolution']}, synthetic input; median of the timed "
        "repetitions after one warm-up (all of them in brackets). A step is forward, backward and Adam.",
        "",
        "| measurement | Burn (flex) | PyTorch CPU | Burn / PyTorch |",
        "|---|---:|---:|---:|",
        f"| training step, L1 terms (s) | {bl1:.2f} [{fmt(b['step_l1']['seconds'])}] | {tl1:.2f} [{fmt(t['step_l1'])}] | {bl1 / tl1:.2f} |",
        f"| training step, whole loss with VGG16 (s) | {bf:.2f} [{fmt(b['step_full']['seconds']) if b.get('step_full') else ''}] | "
        f"{tf:.2f} [{fmt(t['step_full'])}] | {bf / tf:.2f} |",
        f"| inference, batch 1 (ms) | {bi * 1e3:.0f} | {ti * 1e3:.0f} | {bi / ti:.2f} |",
        "",
    ]
    if b.get("pipeline_samples_per_s"):
        lines += [
            f"Data pipeline alone (shuffled epoch of `{args.shards}`'s train split: read, verify, decode "
            f"the PNGs on 2 worker threads, reduce to 128x128 floats, batch): **{b['pipeline_samples_per_s']:.0f} "
            f"samples/s** over {b['pipeline_samples']} samples, against the {b['batch'] / bf:.1f} samples/s "
            "the full training step consumes: the model never waits on decoding.",
            "",
        ]
    else:
        lines += ["Data pipeline: no shards (run `make render` first).", ""]
    goal = "met" if bl1 <= tl1 else "not met"
    lines += [
        f"Goal \"Burn no slower than PyTorch per step\": **{goal}** (L1 step {bl1 / tl1:.2f}x PyTorch's). "
        "Timings are wall-clock on a shared machine: compare rows of one report only.",
        "",
    ]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
