"""Soft silhouettes (the SoftRas-style renderer of npr/ with its analytic
backward) against the dense PyTorch reference (tests/bench/soft_reference.py)
measured in the same run, and PyTorch3D's published CPU figures. Writes
tests/bench/results/softras.md.

1. Ours: `rdsr-render soft-bench --batch 12 --views 6 --subdiv 4 --res 128
   --reps 7` (one training batch: 12 meshes x the 6 views of DESIGN.md section
   6), median forward, backward, total and normal-map milliseconds, against
   the goal "under 100 ms per batch".
2. The dense reference: `rdsr-render soft-case` writes the same batch's case
   (`--no-outputs`), `soft_reference.py time` times the first few images and
   the time is extrapolated to the 72 images (the dense cost is linear in the
   images: every image evaluates all H x W x F pixel-face pairs). Without
   soft-case, the reference is timed on its own icosphere of the same size.
3. PyTorch3D's CPU figures as published (not measured here), scaled to this
   batch by pixel-face pairs, against the goal "at least 20x faster".
4. Scaling: --subdiv 4, 5, 6 at 128x128, and --res 64, 128, 256 at subdiv 4.

Run from the repository root with the bench venv (make bench-soft does both):
    .venv-bench/bin/python tests/bench/soft_bench.py [--ref-images 3] [--skip-scaling]
"""

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from benchlib import copy_bins, cpu_and_memory, failed_section, git_revision, load, write_report  # noqa: E402

ROOT = HERE.parents[1]
RESULTS = HERE / "results" / "softras.md"
REFERENCE = HERE / "soft_reference.py"

GOAL_MS = 100.0
GOAL_VS_PT3D = 20.0

# PyTorch3D, published (not measured here). facebookresearch/pytorch3d issue #469
# ("GPU 500x faster than CPU!?", 2020-11-30): the unmodified tutorial
# camera_position_optimization_with_differentiable_rendering.ipynb on "a general
# Intel i7 CPU": 9.05 s/it, loss.backward() about 7 s and the forward about
# 0.8 s; on a GTX 1080Ti 40.98 it/s (forward 0.005 s, backward 0.090 s). The
# tutorial renders one 256x256 SoftSilhouetteShader image of its teapot
# (docs/tutorials/data/teapot.obj: 1,292 vertices, 2,464 faces) with
# sigma = 1e-4, faces_per_pixel = 100, blur_radius = ln(1/1e-4 - 1) * sigma.
PT3D = {
    "source": "facebookresearch/pytorch3d#469",
    "url": "https://github.com/facebookresearch/pytorch3d/issues/469",
    "iteration_s": 9.05, "backward_s": 7.0, "forward_s": 0.8,
    "gpu_iteration_s": 1 / 40.98, "gpu_forward_s": 0.005, "gpu_backward_s": 0.090,
    "res": 256, "faces": 2464, "vertices": 1292, "images": 1,
}
PT3D["pairs"] = PT3D["res"] ** 2 * PT3D["faces"] * PT3D["images"]


def short(e):
    """One line saying why a command failed: its first `error` line, else the first line."""
    lines = [x.strip() for x in str(e).splitlines() if x.strip()] or [type(e).__name__]
    pick = next((x for x in lines[1:] if "error" in x.lower()), None)
    text = lines[0]
    if pick:
        text = f"exited {lines[0].split(' exited ')[-1].rstrip(':')}: {pick}" if " exited " in lines[0] else pick
    return text[:300]


def med(v):
    return statistics.median(v) if v else float("nan")


def run_json(cmd, log, timeout, want_json=True):
    """Runs cmd; returns the last JSON line of its stdout (None when not want_json),
    raises with the output's tail."""
    cmd = [str(c) for c in cmd]
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise RuntimeError(f"`{' '.join(cmd)}` ran past {timeout} s") from e
    log.write_text(f"$ {' '.join(cmd)}\n--- stdout\n{p.stdout}\n--- stderr\n{p.stderr}\n")
    if p.returncode != 0:
        tail = "\n".join((p.stdout + p.stderr).strip().splitlines()[-15:])
        raise RuntimeError(f"`{' '.join(cmd)}` exited {p.returncode}:\n{tail}")
    if not want_json:
        return None
    for line in reversed(p.stdout.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise RuntimeError(f"`{' '.join(cmd)}` printed no JSON line:\n{p.stdout[-2000:]}")


class Rust:
    """The copied rdsr-render, or the reason it is missing (raised by every use)."""

    def __init__(self, bin_dir, work):
        self.path, self.missing = None, None
        try:
            self.path = copy_bins(bin_dir, ["rdsr-render"], work, "soft_bench") / "rdsr-render"
        except SystemExit as e:  # copy_bins exits with a message when the binary is missing
            self.missing = str(e)

    def run(self, args, log, timeout, want_json=True):
        if self.path is None:
            raise RuntimeError(self.missing)
        return run_json([self.path, *args], log, timeout, want_json)


def soft_bench(rust, logs, batch, views, subdiv, res, reps, timeout):
    args = ["soft-bench", "--batch", batch, "--views", views, "--subdiv", subdiv, "--res", res, "--reps", reps]
    r = rust.run(args, logs / f"soft-bench-b{batch}-v{views}-s{subdiv}-r{res}.log", timeout)
    for key in ("forward_ms", "backward_ms", "total_ms", "faces"):
        if key not in r:
            raise RuntimeError(f"rdsr-render soft-bench printed no \"{key}\": {json.dumps(r)[:500]}")
    r["args"] = dict(batch=batch, views=views, subdiv=subdiv, res=res, reps=reps)
    r["dense_pairs"] = batch * views * res * res * int(r["faces"])
    return r


def fmt_s(x):
    """Seconds with a sensible number of digits."""
    return f"{x:.0f}" if x >= 100 else f"{x:.1f}" if x >= 1 else f"{x:.3g}"


def fmt_ms(v):
    return f"{med(v):.1f}" if v else "n/a"


def all_ms(v):
    return ", ".join(f"{x:.1f}" for x in v)


def section_ours(main, args):
    L = [f"`rdsr-render soft-bench --batch {args.batch} --views {args.views} --subdiv {args.subdiv} "
         f"--res {args.res} --reps {args.reps}`: {main['faces']:,} faces, {main.get('vertices', '?'):,} "
         f"vertices per mesh, {args.batch} meshes x {args.views} views = {args.batch * args.views} images of "
         f"{args.res}x{args.res}; {main.get('threads', '?')} threads. Median of the {args.reps} repetitions "
         "(all of them in brackets), milliseconds per batch.",
         "",
         "| pass | median ms | all repetitions (ms) |",
         "|---|---:|---|"]
    for key, name in [("forward_ms", "soft silhouettes, forward"), ("backward_ms", "soft silhouettes, backward"),
                      ("total_ms", "soft silhouettes, forward + backward"), ("normal_ms", "front normal map (hard raster)")]:
        if main.get(key):
            L.append(f"| {name} | {fmt_ms(main[key])} | {all_ms(main[key])} |")
    pairs = main.get("pairs")
    L += ["",
          f"Dense pixel-face pairs of the batch: {main['dense_pairs']:,}"
          + (f"; pairs evaluated, as rdsr-render reports them: {int(pairs):,}." if pairs is not None else "."),
          "",
          f"Goal \"under {GOAL_MS:.0f} ms per batch\" (forward + backward): "
          f"**{'met' if med(main['total_ms']) < GOAL_MS else 'not met'}** ({fmt_ms(main['total_ms'])} ms)."]
    return L


def section_reference(ref, main, args):
    n_img = args.batch * args.views
    L = []
    if ref["case"] == "soft-case":
        L.append(f"Case written by `rdsr-render soft-case --batch {args.batch} --views {args.views} --subdiv "
                 f"{args.subdiv} --res {args.res} --no-outputs` (the meshes and cameras of the batch above).")
    else:
        L += [f"**`rdsr-render soft-case` failed** ({ref['case_error']}); the reference was timed on its "
              f"own case instead: an icosphere of subdivision {args.subdiv} ({ref['t']['faces']:,} faces, "
              f"radius 0.5) in the six cameras at distance 3 (50 degrees), {args.res}x{args.res}. The dense "
              "cost does not depend on the geometry, only on H x W x F per image."]
    t = ref["t"]
    L += ["",
          f"`soft_reference.py time` (float64, all {t['pairs_per_image']:,} pixel-face pairs of an image, "
          f"chunks of {t['chunk_pairs']:,} pairs, torch autograd for the backward; PyTorch {t['torch']}, "
          f"{t['threads']} thread(s) of {os.cpu_count()} cores) on the first {t['images_timed']} of the {t['images_in_case']} images, "
          f"{t['reps']} repetition(s): median **{fmt_s(t['median_s_per_image'])} s per image** (forward "
          f"{fmt_s(t['median_forward_s_per_image'])} s, backward {fmt_s(t['median_backward_s_per_image'])} s; all: "
          f"{', '.join(fmt_s(x) for x in t['all_s'])} s; CPU time {fmt_s(t.get('median_cpu_s_per_image', float('nan')))} s), "
          f"{t['ns_per_pair']:.0f} ns per pair.",
          "",
          f"**Extrapolated** to the batch of {n_img} images (the dense cost is linear in the images: each "
          f"evaluates all its pairs whatever the mesh): **{fmt_s(t['median_s_per_image'] * n_img)} s per batch**."]
    if main is not None:
        ours = med(main["total_ms"]) / 1e3
        L += ["", f"| | per batch of {n_img} images (s) | reference / ours |", "|---|---:|---:|",
              f"| ours, forward + backward (measured) | {ours:.3f} | 1 |",
              f"| dense PyTorch reference, forward + backward (extrapolated) | {fmt_s(t['median_s_per_image'] * n_img)} "
              f"| {t['median_s_per_image'] * n_img / ours:,.0f} |"]
    return L


def section_pytorch3d(main, args):
    p = PT3D
    ns = p["iteration_s"] / p["pairs"] * 1e9
    L = ["Published figures, **not measured here** (other machine, other year): "
         f"[{p['source']}]({p['url']}) (\"GPU 500x faster than CPU!?\"), a user running PyTorch3D's unmodified "
         "tutorial `camera_position_optimization_with_differentiable_rendering.ipynb` (one 256x256 "
         f"`SoftSilhouetteShader` image of the teapot, {p['vertices']:,} vertices and {p['faces']:,} faces, "
         "sigma = 1e-4, `faces_per_pixel=100`, `blur_radius = ln(1/1e-4 - 1) * sigma`, per iteration):",
         "",
         "| device | per iteration (1 image) | forward | backward |",
         "|---|---:|---:|---:|",
         f"| \"a general Intel i7 CPU\" | {p['iteration_s']:.2f} s | ~{p['forward_s']} s | ~{p['backward_s']:.0f} s |",
         f"| GTX 1080Ti | {p['gpu_iteration_s'] * 1e3:.1f} ms (40.98 it/s) | {p['gpu_forward_s'] * 1e3:.0f} ms | "
         f"{p['gpu_backward_s'] * 1e3:.0f} ms |",
         "",
         "A maintainer answered there (jcjohnson) that the CPU rasterizers are naive and not well optimised: "
         "a brute-force comparison of every pixel with every face. The face count is that of the tutorial's "
         "`docs/tutorials/data/teapot.obj`, the settings those of the tutorial.",
         "",
         f"Scaled by pixel-face pairs (brute force: {p['pairs']:,} pairs per iteration, "
         f"{ns:.0f} ns per pair), this batch's {args.batch * args.views} images of {args.res}x{args.res} "
         "would take PyTorch3D on that CPU about "]
    if main is not None:
        pairs = main["dense_pairs"]
    else:  # the icosphere of the bench: 20 * 4^subdiv faces
        pairs = args.batch * args.views * args.res ** 2 * 20 * 4 ** args.subdiv
    pt = pairs * ns * 1e-9
    L[-1] += (f"**{fmt_s(pt)} s** per batch ({pairs:,} pairs); the goal \"at least {GOAL_VS_PT3D:.0f}x faster than "
              f"PyTorch3D on CPU\" needs under {fmt_s(pt / GOAL_VS_PT3D)} s per batch. ")
    if main is not None:
        ours = med(main["total_ms"]) / 1e3
        L[-1] += (f"Ours: {ours * 1e3:.1f} ms, **{pt / ours:,.0f}x**: "
                  f"**{'met' if pt / ours >= GOAL_VS_PT3D else 'not met'}**. ")
    else:
        L[-1] += "Ours: no figure (our side did not run). "
    L[-1] += "Different CPUs and a scaling estimate: read it as an order of magnitude."
    L += ["",
          "Another CPU figure, for hard rendering (no gradients, mesh and resolution not given): "
          "[facebookresearch/frankmocap#188](https://github.com/facebookresearch/frankmocap/issues/188), "
          "\"pytorch3d need about 40ms to render\" on CPU."]
    return L


def section_scaling(rows, what):
    L = [f"| {what} | faces | pixels per image | dense pairs per batch | forward ms | backward ms | total ms | "
         "normal ms | total / first row |",
         "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    base = None
    for key, r in rows:
        if isinstance(r, str):
            L.append(f"| {key} | FAILED: {r} | | | | | | | |")
            continue
        tot = med(r["total_ms"])
        base = base or tot
        a = r["args"]
        L.append(f"| {key} | {r['faces']:,} | {a['res'] ** 2:,} | {r['dense_pairs']:,} | {fmt_ms(r['forward_ms'])} | "
                 f"{fmt_ms(r['backward_ms'])} | {fmt_ms(r['total_ms'])} | {fmt_ms(r.get('normal_ms'))} | "
                 f"{tot / base:.2f} |")
    return L


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin-dir", default=str(ROOT / "target" / "release"))
    ap.add_argument("--batch", type=int, default=12)
    ap.add_argument("--views", type=int, default=6)
    ap.add_argument("--subdiv", type=int, default=4)
    ap.add_argument("--res", type=int, default=128)
    ap.add_argument("--reps", type=int, default=7)
    ap.add_argument("--ref-images", type=int, default=3, help="images the dense reference times")
    ap.add_argument("--ref-reps", type=int, default=1)
    ap.add_argument("--ref-threads", type=int, default=1,
                    help="torch threads of the reference (default 1: on 2 cores, 2 torch threads ran 5x slower "
                         "than 1 as soon as anything else ran; 0: torch's own default)")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--skip-reference", action="store_true")
    ap.add_argument("--timeout", type=int, default=1800, help="seconds for each command")
    ap.add_argument("--out", default=str(RESULTS))
    args = ap.parse_args()

    load0 = load()
    work = Path(tempfile.mkdtemp(prefix="soft-bench-"))
    logs = work / "logs"
    logs.mkdir()
    rust = Rust(Path(args.bin_dir), work)
    sections = []

    main_run = None
    try:
        main_run = soft_bench(rust, logs, args.batch, args.views, args.subdiv, args.res, args.reps, args.timeout)
        body = section_ours(main_run, args)
    except Exception:
        body = failed_section()
    sections.append((f"Ours: soft silhouettes, batch of {args.batch} x {args.views} views", body))

    if not args.skip_reference:
        try:
            ref = {"case": "soft-case"}
            case = work / "case.json"
            try:
                rust.run(["soft-case", "--batch", args.batch, "--views", args.views, "--subdiv", args.subdiv,
                          "--res", args.res, "--no-outputs", "--out", case], logs / "soft-case.log", args.timeout,
                         want_json=False)
                if not case.is_file():
                    raise RuntimeError(f"rdsr-render soft-case wrote no {case}")
            except Exception as e:
                ref = {"case": "synthetic", "case_error": short(e)}
                run_json([sys.executable, REFERENCE, "synth", "--out", case, "--batch", args.batch,
                          "--views", args.views, "--subdiv", args.subdiv, "--res", args.res, "--jitter", 0.05],
                         logs / "synth.log", args.timeout)
            cmd = [sys.executable, REFERENCE, "time", case, "--images", args.ref_images, "--reps", args.ref_reps]
            if args.ref_threads > 0:
                cmd += ["--threads", args.ref_threads]
            r = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=args.timeout * 4)
            if r.returncode != 0 or r.stdout.startswith("skipped"):
                raise RuntimeError(f"soft_reference.py time: {r.stdout.strip()}\n{r.stderr.strip()[-2000:]}")
            ref["t"] = json.loads(r.stdout.strip().splitlines()[-1])
            body = section_reference(ref, main_run, args)
        except Exception:
            body = failed_section()
        sections.append(("Dense PyTorch reference (same batch, measured here, extrapolated)", body))

    try:
        body = section_pytorch3d(main_run, args)
    except Exception:
        body = failed_section()
    sections.append(("PyTorch3D on CPU (published figures, not measured here)", body))

    if not args.skip_scaling:
        for title, what, runs in [
            ("Scaling with the faces (128x128)", "subdiv", [(s, dict(subdiv=s, res=128)) for s in (4, 5, 6)]),
            ("Scaling with the resolution (subdiv 4)", "res", [(r, dict(subdiv=4, res=r)) for r in (64, 128, 256)]),
        ]:
            rows = []
            for key, kw in runs:
                try:
                    same = kw["subdiv"] == args.subdiv and kw["res"] == args.res
                    r = main_run if same and main_run is not None else soft_bench(
                        rust, logs, args.batch, args.views, kw["subdiv"], kw["res"], args.reps, args.timeout)
                    rows.append((key, r))
                except Exception as e:
                    rows.append((key, short(e)))
            body = [f"`rdsr-render soft-bench --batch {args.batch} --views {args.views} --reps {args.reps}` "
                    "with the column's setting; medians in ms per batch."]
            body += [""] + section_scaling(rows, what)
            sections.append((title, body))

    cpu, mem = cpu_and_memory()
    try:
        import torch
        tv = f"PyTorch {torch.__version__} ({torch.get_num_threads()} threads by default)"
    except ImportError:
        tv = "PyTorch not installed in this Python"
    info = {
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "revision": git_revision(ROOT),
        "machine": f"{os.cpu_count()} cores, {cpu}, {mem}",
        "load average (1, 5, 15 min)": f"before {load0}, after {load()}",
        "Python": f"{platform.python_version()}, {tv}",
        "goals": f"under {GOAL_MS:.0f} ms per batch of {args.batch} x {args.views} views (forward + backward); "
                 f"at least {GOAL_VS_PT3D:.0f}x faster than PyTorch3D on CPU",
        "logs": str(logs),
    }
    out = Path(args.out)
    write_report(out, "Soft silhouette benchmark", "tests/bench/soft_bench.py", info, sections)
    print(out.read_text())


if __name__ == "__main__":
    main()
