"""Writes OUTDIR/gpu.md and OUTDIR/results.json from what scripts/gpu/check.sh
left in OUTDIR (steps.tsv, machine.txt, runs/, logs/, the JSON of the
benchmarks). Standard library only (Python 3.8+). The format is
tests/bench/results/gpu.md's, described in docs/gpu-check.md.

    python3 scripts/gpu/report.py OUTDIR BUNDLE [WORK]
"""

import csv
import json
import re
import statistics
import sys
from datetime import datetime
from pathlib import Path

NAN = float("nan")


def read_json(path):
    try:
        text = Path(path).read_text().strip()
        return json.loads(text[text.index("{"):]) if text else None
    except (OSError, ValueError):
        return None


def med(v):
    v = [x for x in (v or []) if x == x]
    return statistics.median(v) if v else NAN


def timing_median(t):
    """Burn's Timing ({"seconds", "median"}) or PyTorch's list of seconds, as a median in seconds."""
    if t is None:
        return NAN
    if isinstance(t, dict):
        return med(t.get("seconds")) if t.get("seconds") else t.get("median", NAN)
    return med(t)


def fmt(v, digits=1):
    return "-" if v is None or v != v else f"{v:.{digits}f}"


def ratio(a, b):
    return "-" if not (a == a and b == b and b > 0) else f"{a / b:.2f}"


def machine(outdir):
    m = {}
    for line in (outdir / "machine.txt").read_text().splitlines() if (outdir / "machine.txt").exists() else []:
        k, _, v = line.partition(": ")
        m[k] = v
    return m


def steps(outdir):
    rows = []
    p = outdir / "steps.tsv"
    if p.exists():
        with open(p) as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
    return {r["step"]: r for r in rows}, rows


def batch_of(config_toml):
    try:
        text = Path(config_toml).read_text()
    except OSError:
        return None
    m = re.search(r"(?ms)^\[train\].*?^batch_size\s*=\s*(\d+)", text)
    return int(m.group(1)) if m else None


def train_run(outdir, name, step, fallback_batch):
    """Steps/s of a training run from its metrics.csv (one row per epoch)."""
    d = outdir / "runs" / name
    r = {"run": name, "status": step["status"] if step else "not run",
         "wall_s": float(step["seconds"]) if step and step["seconds"] not in ("", "-") else NAN}
    batch = batch_of(d / "config.toml") or fallback_batch
    r["batch"] = batch
    try:
        with open(d / "metrics.csv") as fh:
            rows = list(csv.DictReader(fh))
    except OSError:
        rows = []
    prev, epochs = 0, []
    for row in rows:
        try:
            s, sps = int(row["step"]), float(row["samples_per_s"])
        except (KeyError, ValueError):
            continue
        n = s - prev
        prev = s
        if n > 0 and sps > 0:
            # The bundle's epochs are whole batches: train seconds = n * batch / samples_per_s.
            epochs.append({"epoch": int(row.get("epoch", len(epochs) + 1)), "steps": n, "samples_per_s": sps,
                           "train_s": n * batch / sps})
    r["epochs"] = epochs
    r["steps"] = prev
    if epochs:
        r["first_epoch_steps_per_s"] = epochs[0]["steps"] / epochs[0]["train_s"]
        later = epochs[1:]
        r["later_steps_per_s"] = (sum(e["steps"] for e in later) / sum(e["train_s"] for e in later)) if later else NAN
        r["overall_steps_per_s"] = sum(e["steps"] for e in epochs) / sum(e["train_s"] for e in epochs)
    summary = read_json(d / "summary.json") or {}
    r["summary_seconds"] = summary.get("seconds", NAN)
    log = outdir / "logs" / f"{step['step']}.log" if step else None
    r["line"] = ""
    if log and log.exists():
        lines = [x for x in log.read_text(errors="replace").splitlines() if x.startswith("rdsr-train ")]
        r["line"] = lines[-1] if lines else ""
    return r


def infer_run(outdir, name, step):
    r = {"run": name, "status": step["status"] if step else "not run"}
    log = outdir / "logs" / f"{name}.log"
    ms, total = [], ""
    if log.exists():
        for line in log.read_text(errors="replace").splitlines():
            m = re.search(r" -> .* in ([0-9.]+) ms$", line)
            if m:
                ms.append(float(m.group(1)))
            if re.match(r"\d+ of \d+ sketches done", line):
                total = line
    r.update(sketches=len(ms), ms=ms, first_ms=ms[0] if ms else NAN, median_ms=med(ms),
             median_after_first_ms=med(ms[1:]), total=total)
    return r


def gpu_use(outdir, rows):
    """Max and mean utilisation, max memory of the nvidia-smi samples inside each step."""
    p = outdir / "logs" / "nvidia-smi-samples.csv"
    samples = []
    if p.exists():
        for line in p.read_text(errors="replace").splitlines():
            parts = [x.strip() for x in line.split(",")]
            try:
                samples.append((datetime.strptime(parts[0], "%Y/%m/%d %H:%M:%S.%f"), float(parts[1]), float(parts[2])))
            except (ValueError, IndexError):
                continue
    out = {}
    for r in rows:
        try:
            a = datetime.strptime(r["start"], "%Y/%m/%d %H:%M:%S.%f")
            b = datetime.strptime(r["end"], "%Y/%m/%d %H:%M:%S.%f")
        except (ValueError, KeyError):
            continue
        inside = [s for s in samples if a <= s[0] <= b]
        if inside:
            out[r["step"]] = {"samples": len(inside), "max_util": max(s[1] for s in inside),
                              "mean_util": statistics.mean(s[1] for s in inside),
                              "max_mem_mib": max(s[2] for s in inside)}
    return out


def failure(outdir, step):
    """The line of a failed step's log that says why: a panic's message, an error line, else the last line."""
    log = outdir / "logs" / f"{step}.log"
    lines = [x.strip() for x in log.read_text(errors="replace").splitlines() if x.strip()] if log.exists() else []
    for i, x in enumerate(lines):
        if "panicked at" in x and i + 1 < len(lines):
            return f"{lines[i + 1]} ({x.split('panicked at')[-1].strip(' :')})"
    for x in reversed(lines):
        if re.match(r"(Error|error|rdsr-\w+:|RuntimeError|SystemExit|\w+Error)", x) and not x.startswith("$ "):
            return x
    last = [x for x in lines if not x.startswith("$ ")]
    return f"its last line: {last[-1]}" if last else "no output"


def main():
    outdir = Path(sys.argv[1])
    bundle = Path(sys.argv[2])
    mach = machine(outdir)
    by, rows = steps(outdir)
    dry = mach.get("dry run") == "1"
    bk = "wgpu"
    for k in by:
        m = re.match(r"sr-train-(\w+)$", k)
        if m and m.group(1) != "cuda":
            bk = m.group(1)
            break

    res = {"machine": mach, "steps": rows}
    trains = [train_run(outdir, f"sr-{bk}", by.get(f"sr-train-{bk}"), 16),
              train_run(outdir, f"sd-{bk}", by.get(f"sd-train-{bk}"), 12)]
    if "sr-train-cuda" in by:
        trains.append(train_run(outdir, "sr-cuda", by.get("sr-train-cuda"), 16))
    res["training"] = trains
    burn = {b: {"sr": read_json(outdir / f"sr-bench-{b}.json"), "sd": read_json(outdir / f"sd-bench-{b}.json")}
            for b in (bk, "cuda")}
    torch = {"sr": read_json(outdir / "torch-sr.json"), "sd": read_json(outdir / "torch-sd.json")}
    res["burn_bench"], res["torch_bench"] = burn, torch
    names = list(dict.fromkeys((f"infer-{bk}", "infer-cuda", "infer-flex", f"infer-{bk}-refine")))
    infers = [infer_run(outdir, n, by.get(n)) for n in names if n in by]
    res["inference"] = infers
    use = gpu_use(outdir, rows)
    res["gpu_use"] = use

    tname = "PyTorch CUDA" if not dry else "PyTorch CPU"
    tinfo = torch["sr"] or torch["sd"] or {}

    def get(d, *keys):
        for k in keys:
            if not isinstance(d, dict):
                return None
            d = d.get(k)
        return d

    # Step benchmark rows: (label, burn path in sr|sd, torch path, ratio?)
    bench_rows = [
        ("SR-Net training step, L1 terms", ("sr", "step_l1"), ("sr", "step_l1"), True),
        ("SR-Net training step, whole loss with VGG16", ("sr", "step_full"), ("sr", "step_full"), True),
        ("SR-Net inference, batch 1", ("sr", "inference_batch1"), ("sr", "inference"), True),
        ("**SD networks forward + backward**", ("sd", "networks_forward_backward"), ("sd", "networks_forward_backward"), True),
        ("SD training step (Burn: with the renderer; PyTorch: stand-ins)", ("sd", "step"), ("sd", "step"), False),
        ("&nbsp;&nbsp;SD networks forward", ("sd", "networks_forward"), ("sd", "networks_forward"), True),
        ("&nbsp;&nbsp;renderer forward (Burn only)", ("sd", "render_forward"), None, False),
        ("&nbsp;&nbsp;frozen SR-Net + VGG16 + losses forward", ("sd", "frozen_and_losses_forward"), ("sd", "frozen_and_losses_forward"), True),
        ("&nbsp;&nbsp;backward (Burn: with the renderer's)", ("sd", "backward"), ("sd", "backward"), False),
        ("&nbsp;&nbsp;Adam", ("sd", "adam"), ("sd", "adam"), True),
    ]
    table = []
    for label, bp, tp, with_ratio in bench_rows:
        w = timing_median(get(burn[bk], *bp)) * 1e3
        c = timing_median(get(burn["cuda"], *bp)) * 1e3
        t = timing_median(get(torch, *tp)) * 1e3 if tp else NAN
        table.append((label, w, c, t, with_ratio))
    res["bench_table_ms"] = [{"measurement": l, f"burn_{bk}": w, "burn_cuda": c, "torch": t} for l, w, c, t, _ in table]

    date = mach.get("date", "")
    has_cuda = bool(burn["cuda"]["sr"] or burn["cuda"]["sd"] or "sr-bench-cuda" in by)
    L = ["# GPU check: Burn on wgpu (and cuda) against PyTorch on one GPU", "",
         "Written by `scripts/gpu/check.sh` (docs/gpu-check.md) from the bundle of `make gpu-bundle`; "
         "wall-clock figures of one run: compare rows of one report only."
         + (" **A `--cpu-dry-run`: a test of the script on a machine without a GPU, not a measurement.**" if dry else ""),
         "",
         f"* date: {date}",
         f"* commit: {mach.get('tree commit', '?')}; bundle: {mach.get('bundle', '?')}",
         f"* machine: {mach.get('cpu', '?')}, {mach.get('memory', '?')}; {mach.get('os', '?')}",
         f"* GPU: {mach.get('gpu', '?') or 'none'} (name, driver, memory); CUDA {mach.get('cuda (driver)', '?') or '-'} (driver's)",
         f"* Vulkan ICD: {mach.get('vulkan icd', '?')}; cuda backend: {mach.get('cuda backend', '?')}; "
         f"glibc: {mach.get('glibc runner', '?')}",
         f"* software: Burn 0.22.1 (backends `{bk}`" + (", `cuda`" if has_cuda else "")
         + f"); PyTorch {tinfo.get('torch', mach.get('torch', '?'))} (CUDA {tinfo.get('torch_cuda', '-')}, "
           f"cuDNN {tinfo.get('cudnn', '-')}, device {tinfo.get('device_name', tinfo.get('device', '-'))}), "
           f"Python {tinfo.get('python', mach.get('python', '?'))}",
         ""]

    L += ["## Training: the trainer on the bundle's shards", "",
          "`rdsr-train sr|sd` with the paper presets (configs/sr-paper.toml, configs/sd-paper.toml; validation "
          "only after the last step, on 24 samples) for the given steps on 432 train samples of the example data "
          "(27 steps an epoch at batch 16, 36 at batch 12); the mesh generator on the SR-Net just trained. Steps/s "
          "from metrics.csv's per-epoch samples/s (training time only: data waits included, validation and "
          "checkpoints not): the first epoch holds the warm-up (shader compilation, autotuning). The PyTorch column "
          "is 1 / its median synthetic step (SR: the whole loss; SD: with stand-ins for the renderer, so no ratio).",
          "",
          "| run | backend | steps | first epoch (steps/s) | later epochs (steps/s) | all (steps/s) | PyTorch peer (steps/s) | later / PyTorch | process (s) | status |",
          "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    t_sr = timing_median(get(torch, "sr", "step_full"))
    t_sd = timing_median(get(torch, "sd", "step"))
    for tr in trains:
        backend = tr["run"].split("-", 1)[1]
        peer = 1 / t_sr if tr["run"].startswith("sr") and t_sr == t_sr else (1 / t_sd if t_sd == t_sd else NAN)
        rat = ratio(tr.get("later_steps_per_s", NAN), peer) if tr["run"].startswith("sr") else "-"
        what = "SR-Net (sr-paper)" if tr["run"].startswith("sr") else "mesh generator (sd-paper)"
        L.append(f"| {what} | {backend} | {tr['steps']} | "
                 f"{fmt(tr.get('first_epoch_steps_per_s', NAN), 2)} | {fmt(tr.get('later_steps_per_s', NAN), 2)} | "
                 f"{fmt(tr.get('overall_steps_per_s', NAN), 2)} | {fmt(peer, 2)} | {rat} | {fmt(tr['wall_s'])} | {tr['status']} |")
    L += [""] + [f"* `{tr['line']}`" for tr in trains if tr["line"]] + [""]

    L += ["## Step benchmarks: the same synthetic batches in Burn and PyTorch", "",
          "`rdsr-train sr bench` (batch 16, paper widths, 128x128) and `rdsr-train sd-bench` (configs/sd-paper.toml "
          "+ configs/sr-paper.toml, batch 12) against scripts/gpu/torch_bench.py (tests/bench/train_bench.py's and "
          "sd_bench.py's PyTorch peers, unchanged, on the GPU). Milliseconds, median of the timed repetitions after "
          "one warm-up; ratio = Burn / PyTorch (below 1: Burn is faster). The SD step rows without a ratio are not "
          "like for like (PyTorch has no renderer: tests/bench/results/sd.md).", "",
          f"| measurement (ms) | Burn {bk} |" + (" Burn cuda |" if has_cuda else "") + f" {tname} | {bk} / PyTorch |"
          + (" cuda / PyTorch |" if has_cuda else ""),
          "|---|---:|---:|---:|" + ("---:|---:|" if has_cuda else "")]
    for label, w, c, t, with_ratio in table:
        L.append(f"| {label} | {fmt(w)} |" + (f" {fmt(c)} |" if has_cuda else "") + f" {fmt(t)} | "
                 f"{ratio(w, t) if with_ratio else '-'} |" + (f" {ratio(c, t) if with_ratio else '-'} |" if has_cuda else ""))
    L.append("")
    if any(get(torch, k, "max_memory_allocated_mib") is not None for k in ("sr", "sd")):
        L += [f"PyTorch's peak allocated GPU memory: SR {fmt(get(torch, 'sr', 'max_memory_allocated_mib'), 0)} MiB, "
              f"SD {fmt(get(torch, 'sd', 'max_memory_allocated_mib'), 0)} MiB.", ""]

    L += ["## Inference: `rdsr-infer --model models/fourleg-cpu`, one sketch at a time", "",
          "The bundle's 20 drawings (`--threads 1`; the refine row: the first 5 with the default 80 refinement "
          "steps, which run on the CPU). Per-sketch times from rdsr-infer's lines (preparing the drawing, the "
          "networks, writing the OBJ); the first sketch holds the warm-up.", "",
          "| run | sketches | median (ms per sketch) | median after the first | first (ms) | status | rdsr-infer's total |",
          "|---|---:|---:|---:|---:|---|---|"]
    for r in infers:
        L.append(f"| {r['run']} | {r['sketches']} | {fmt(r['median_ms'])} | {fmt(r['median_after_first_ms'])} | "
                 f"{fmt(r['first_ms'])} | {r['status']} | {r['total']} |")
    L.append("")

    if use:
        L += ["## GPU use during each step (nvidia-smi every 0.5 s)", "",
              "| step | samples | max utilisation (%) | mean utilisation (%) | max memory used (MiB) |",
              "|---|---:|---:|---:|---:|"]
        for k, u in use.items():
            L.append(f"| {k} | {u['samples']} | {u['max_util']:.0f} | {u['mean_util']:.0f} | {u['max_mem_mib']:.0f} |")
        L.append("")

    L += ["## Steps", "", "| step | status | exit | seconds |", "|---|---|---:|---:|"]
    for r in rows:
        L.append(f"| {r['step']} | {r['status']} | {r['rc']} | {r['seconds']} |")
    failed = [r for r in rows if r["status"] in ("failed", "timeout")]
    if failed:
        L += ["", "Why the failed steps failed (from their logs):", ""]
        for r in failed:
            why = failure(outdir, r["step"]).replace("|", "\\|")
            r["why"] = why
            L.append(f"* `{r['step']}` ({r['status']}, {r['seconds']} s): {why[:600]}")
    L += ["", "Logs: `logs/<step>.log` beside this file; `check.log`, `machine.txt`, `results.json`.", ""]

    (outdir / "gpu.md").write_text("\n".join(L))
    (outdir / "results.json").write_text(json.dumps(res, indent=1, default=str))


if __name__ == "__main__":
    main()
