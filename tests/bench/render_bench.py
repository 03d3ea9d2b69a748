"""Benchmark of the render stage; run from the repository root:

    .venv/bin/python tests/bench/render_bench.py [--skip-full] [--full-cap SECONDS]

Writes tests/bench/results/render.md (overwritten) with
  a. per-image render time of `rdsr-render run` against Mitsuba 3
     (llvm_ad_rgb) on the psb-sample collection: same meshes, cameras and
     resolution, measured in the same run, object by object;
  b. wall time, CPU time, peak memory (max RSS) and shard bytes of
     `rdsr-render run` over the full Princeton collection (after
     `rdsr-prep run` and `rdsr-views run`, also timed).
Needs target/release/rdsr-{prep,views,render} (`make bins`), the test venv
with mitsuba (`make venv`) and the shared folder (../shared, or
RDSR_SHARED=/path/to/shared). The binaries are copied to a temporary folder
first, so a concurrent rebuild cannot change them mid-run.
"""

import argparse
import datetime
import hashlib
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import (TIME, copy_bins, cpu_and_memory, failed_section, git_revision, load, prepare,  # noqa: E402
                      tail, timed, write_report)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "oracle"))

from conftest import BIN, PSB_SAMPLE, PSB_ZIP, ROOT  # noqa: E402
import mitsuba_render as M  # noqa: E402

RESULTS = ROOT / "tests" / "bench" / "results" / "render.md"
REPEAT_OURS = 3  # `rdsr-render run` per object (median)
SAMPLES = 108  # 3 levels x 36 views
RAYCAST = 1  # front view: mask, normal, depth in one ray cast
RASTER = 5  # silhouettes 1..5 (sil0 is the front mask)
PNGS = 9  # depth, mask, normal, sil0..sil5
GOAL_RATIO = 2.0
GOAL_FULL_S = 300.0
BINS = ("rdsr-prep", "rdsr-views", "rdsr-render")


def log(msg):
    print(f"[render-bench {time.strftime('%H:%M:%S')}] {msg}", flush=True)










def machine(bins):
    cpu, mem = cpu_and_memory()
    render = bins / "rdsr-render"
    version = subprocess.run([str(render), "--version"], capture_output=True, text=True).stdout.strip()
    sha = hashlib.sha256(render.read_bytes()).hexdigest()[:16]
    try:
        import mitsuba
        import drjit
        mver = f"mitsuba {mitsuba.__version__}, drjit {drjit.__version__}"
    except Exception as e:  # reported, not fatal
        mver = f"not importable ({e})"
    return {
        "date": datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        "git revision": git_revision(ROOT),
        "rdsr-render": f"{version} (binary sha256 {sha}...)",
        "cores (nproc)": str(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()),
        "CPU": cpu,
        "memory": mem,
        "OS": f"{platform.system()} {platform.release()}",
        "Python": platform.python_version(),
        "Mitsuba": mver,
        "load average at start (1, 5, 15 min)": load(),
    }


def ms(x):
    return f"{1e3 * x:.2f}"


# --- a. per-image time against Mitsuba -----------------------------------------


def mitsuba_times(out, obj):
    """Median time (s) of one Mitsuba front render (depth + sh_normal AOVs)
    and one silhouette render (depth AOV only), scene loaded, on the 12
    views of object scale 1.0 of level 0 (12 front, 60 silhouette cameras,
    each rendered once after one warm-up render of each kind); plus the
    scene load time and the first (JIT) render time."""
    import mitsuba as mi

    views = json.loads((out / "views" / f"{obj}.json").read_text())["views"]
    views = [v for v in views if v["scale_index"] == 1]
    ply = out / "prep" / obj / "level0.ply"
    t = time.perf_counter()
    scene_n = M.load_scene([M.mesh_dict(ply, views[0]["object_scale"])], aovs=M.AOVS)
    t_load = time.perf_counter() - t
    scene_s = M.load_scene([M.mesh_dict(ply, views[0]["object_scale"])], aovs="dd:depth")
    fronts = [M.make_sensor(v["front"]) for v in views]
    sils = [M.make_sensor(v["silhouettes"][k]) for v in views for k in range(1, 6)]

    def one(scene, sensor):
        t = time.perf_counter()
        img = mi.render(scene, sensor=sensor, spp=1)
        M.np.array(img)  # the image in host memory, as ours are
        return time.perf_counter() - t

    t_first = one(scene_n, fronts[0])
    one(scene_s, sils[0])
    tf = [one(scene_n, s) for s in fronts]
    ts = [one(scene_s, s) for s in sils]
    return {"front": statistics.median(tf), "sil": statistics.median(ts), "load": t_load, "first": t_first,
            "n_front": len(tf), "n_sil": len(ts)}


def bench_per_image(bins, work, logdir):
    out = work / "a"
    log(f"a: prep + views of {PSB_SAMPLE} -> {out}")
    prepare(bins, PSB_SAMPLE, out, logdir, "a", cwd=ROOT)
    objects = [o["object"] for o in json.loads((out / "objects.json").read_text())["objects"]]
    variant = M.set_variant(("llvm_ad_rgb",))
    rows = []
    for k, obj in enumerate(objects):
        meta = json.loads((out / "prep" / obj / "meta.json").read_text())
        runs = []
        for r in range(REPEAT_OURS):
            res = timed([bins / "rdsr-render", "run", "--out", out, "--object", obj, "--force", "--quiet",
                         "--no-summary"], logdir / f"a-render-{obj}.log", cwd=ROOT)
            if res["rc"] != 0:
                raise RuntimeError(f"rdsr-render on {obj} exited {res['rc']}:\n{tail(logdir / f'a-render-{obj}.log')}")
            runs.append(res)
        ours = statistics.median(r["wall"] for r in runs)
        cpu = statistics.median(r["user"] + r["sys"] for r in runs)
        mt = mitsuba_times(out, obj)
        ours_render = ours / (SAMPLES * (RAYCAST + RASTER))
        mi_sample = RAYCAST * mt["front"] + RASTER * mt["sil"]
        mi_render = mi_sample / (RAYCAST + RASTER)
        rows.append({"object": obj, "faces": meta["levels"][0]["faces"], "ours_s": ours, "ours_cpu": cpu,
                     "ours_sample": ours / SAMPLES, "ours_render": ours_render, **{f"mi_{a}": b for a, b in mt.items()},
                     "mi_sample": mi_sample, "mi_render": mi_render, "ratio": mi_render / ours_render,
                     "load": load()})
        log(f"a: {k + 1}/{len(objects)} {obj}: ours {ms(ours_render)} ms/render, Mitsuba {ms(mi_render)} "
            f"ms/render (front {ms(mt['front'])}, sil {ms(mt['sil'])}), ratio {mi_render / ours_render:.2f}")
    return {"variant": variant, "rows": rows}


def report_per_image(a):
    rows = a["rows"]
    ratio = statistics.median(r["ratio"] for r in rows)
    ours_r = statistics.median(r["ours_render"] for r in rows)
    mi_r = statistics.median(r["mi_render"] for r in rows)
    L = [
        f"psb-sample ({len(rows)} objects, one Princeton mesh per category), 128x128. **Ours**: wall time of "
        f"`rdsr-render run --object <id> --force --quiet --no-summary` (median of {REPEAT_OURS} runs), the "
        f"whole stage for one object: {SAMPLES} samples = 3 levels x 36 views, each 1 ray-cast front render "
        f"(mask, normal, depth) + 5 rasterised silhouettes (sil1..sil5; sil0 is the mask) = "
        f"{RAYCAST + RASTER} renders, {PNGS} PNGs and a JSON per sample; it includes process start, reading "
        "the 3 level meshes, 3 BVH builds, PNG encoding, tar and SHA-256. per sample = wall / 108, per render "
        f"= wall / {SAMPLES * (RAYCAST + RASTER)}. **Mitsuba** ({a['variant']}, scene already loaded, "
        "`aov` integrator, 1 spp, box filter, 128x128 `hdrfilm`): median time of `mi.render` plus the copy "
        "to a numpy array, over the 12 front cameras of object scale 1.0 on level 0 (AOVs `depth` + "
        "`sh_normal`) and their 60 silhouette cameras (AOV `depth` only), after one warm-up render each; "
        "Mitsuba per sample = front + 5 x silhouette, per render = that / 6. Both use all cores. "
        "ratio = Mitsuba per render / ours per render (> 1: ours faster).",
        "",
        "| object | faces | ours s / object (CPU s) | ours ms / sample | ours ms / render | Mitsuba front ms "
        "| Mitsuba silhouette ms | Mitsuba ms / sample | Mitsuba ms / render | ratio | Mitsuba scene load ms "
        "| Mitsuba first render ms | load avg |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        L.append(f"| {r['object']} | {r['faces']} | {r['ours_s']:.2f} ({r['ours_cpu']:.2f}) | {ms(r['ours_sample'])} "
                 f"| {ms(r['ours_render'])} | {ms(r['mi_front'])} | {ms(r['mi_sil'])} | {ms(r['mi_sample'])} "
                 f"| {ms(r['mi_render'])} | {r['ratio']:.2f} | {ms(r['mi_load'])} | {ms(r['mi_first'])} "
                 f"| {r['load']} |")
    L += [
        "",
        f"**Median over objects: ours {ms(ours_r)} ms per render "
        f"({ms(statistics.median(r['ours_sample'] for r in rows))} ms per sample), Mitsuba {ms(mi_r)} ms per render "
        f"({ms(statistics.median(r['mi_sample'] for r in rows))} ms per sample); median ratio {ratio:.2f} "
        f"(goal >= {GOAL_RATIO:.0f}: {'met' if ratio >= GOAL_RATIO else 'NOT met'}).** "
        f"Mitsuba front {ms(statistics.median(r['mi_front'] for r in rows))} ms, silhouette "
        f"{ms(statistics.median(r['mi_sil'] for r in rows))} ms (medians).",
    ]
    return L


# --- b. full collection ---------------------------------------------------------


def shard_stats(out):
    tars = sorted((out / "shards").rglob("*.tar"))
    return len(tars), sum(p.stat().st_size for p in tars)


def bench_full(bins, work, logdir, cap):
    out = work / "b"
    log(f"b: prep + views of {PSB_ZIP} -> {out}")
    pv = prepare(bins, PSB_ZIP, out, logdir, "b", cwd=ROOT)
    n_obj = len(json.loads((out / "objects.json").read_text())["objects"])
    load0 = load()
    log(f"b: rdsr-render run over {n_obj} objects (cap {cap:.0f} s), load {load0}")
    cmd = [bins / "rdsr-render", "run", "--out", out, "--quiet"]
    logfile = logdir / "b-render.log"
    capped = False
    if cap > 0:
        cmd = ["timeout", "--signal=INT", str(int(cap))] + cmd
    r = timed(cmd, logfile, cwd=ROOT)
    if cap > 0 and r["rc"] == 124:
        capped = True
    elif r["rc"] != 0:
        raise RuntimeError(f"rdsr-render exited {r['rc']}:\n{tail(logfile)}")
    n_shards, total = shard_stats(out)
    summary = {}
    if (out / "summary" / "render.json").is_file():
        summary = json.loads((out / "summary" / "render.json").read_text())
    return {"prep": pv["prep"], "views": pv["views"], "render": r, "objects": n_obj, "shards": n_shards,
            "bytes": total, "capped": capped, "cap": cap, "load_before": load0, "load_after": load(),
            "summary": {k: summary.get(k) for k in ("done", "failed") if k in summary}}


def report_full(b):
    r = b["render"]
    L = [
        f"`rdsr-prep run --collection {os.path.relpath(PSB_ZIP, ROOT)} --out TMP --quiet`, "
        "`rdsr-views run --out TMP --quiet`, then `rdsr-render run --out TMP --quiet` "
        f"({b['objects']} objects x {SAMPLES} samples x ({RAYCAST} ray cast + {RASTER} rasterised renders; "
        f"{PNGS} PNGs + JSON)); wall and CPU (user + sys) time, max RSS from "
        f"{'GNU time' if TIME.is_file() else 'os.wait4'}.",
        "",
        "| stage | wall s | CPU s | CPU / wall | max RSS MiB |",
        "|---|---|---|---|---|",
    ]
    for name in ("prep", "views", "render"):
        x = b[name]
        cpu = x["user"] + x["sys"]
        L.append(f"| {name} | {x['wall']:.1f} | {cpu:.1f} | {cpu / max(x['wall'], 1e-9):.2f} | {x['rss']:.0f} |")
    L.append("")
    per_obj = r["wall"] / max(b["shards"], 1)
    if b["capped"]:
        est = per_obj * b["objects"]
        L.append(f"**Stopped at the cap of {b['cap']:.0f} s after {b['shards']} of {b['objects']} shards: "
                 f"EXTRAPOLATED full render {est:.0f} s ({est / 60:.1f} min) = {per_obj:.2f} s per object x "
                 f"{b['objects']} (goal < {GOAL_FULL_S:.0f} s: {'met' if est < GOAL_FULL_S else 'NOT met'}).**")
    else:
        L.append(f"**Full render: {r['wall']:.1f} s ({r['wall'] / 60:.1f} min) for {b['shards']} shards, "
                 f"{1e3 * r['wall'] / max(b['shards'] * SAMPLES, 1):.2f} ms per sample "
                 f"(goal < {GOAL_FULL_S:.0f} s: {'met' if r['wall'] < GOAL_FULL_S else 'NOT met'}); "
                 f"peak memory {r['rss']:.0f} MiB.**")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    cpu = r["user"] + r["sys"]
    if cpu / max(r["wall"], 1e-9) < 0.8 * cores:
        L.append(f"The render kept {cpu / max(r['wall'], 1e-9):.2f} of {cores} cores busy: with a load average "
                 f"of {b['load_before'].split()[0]} before it, other processes had the rest. ESTIMATE, not a "
                 f"measurement: on an otherwise idle machine, CPU time / cores = {cpu / cores:.0f} s "
                 f"({cpu / cores / 60:.1f} min), assuming the CPU time stays the same and all cores are kept busy.")
    L += [
        "",
        f"Shards: {b['shards']} files, {b['bytes'] / 2**20:.1f} MiB in all "
        f"({b['bytes'] / max(b['shards'], 1) / 2**10:.0f} KiB per shard, "
        f"{b['bytes'] / max(b['shards'] * SAMPLES, 1) / 2**10:.1f} KiB per sample). "
        f"Summary: {b['summary']}. Load average before / after the render: {b['load_before']} / {b['load_after']}.",
    ]
    return L


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip-full", action="store_true", help="skip section b (full collection)")
    ap.add_argument("--full-cap", type=float, default=float(os.environ.get("RDSR_BENCH_FULL_CAP", 1800)),
                    help="stop the full render after this many seconds and extrapolate (0: no cap)")
    args = ap.parse_args()
    if M.mi is None:
        sys.exit(f"render_bench: mitsuba cannot be imported ({M.IMPORT_ERROR}); `make venv`")
    for p in (PSB_SAMPLE, PSB_ZIP):
        if not p.exists():
            sys.exit(f"render_bench: {p} not found; set RDSR_SHARED to the shared folder")
    work = Path(tempfile.mkdtemp(prefix="rdsr-render-bench-"))
    logdir = work / "logs"
    logdir.mkdir()
    try:
        bins = copy_bins(BIN, BINS, work, "render_bench")
        info = machine(bins)
        sections = []
        for title, fn, rep in [
            ("a. Per-image render time: ours against Mitsuba 3", lambda: bench_per_image(bins, work, logdir),
             report_per_image),
            ("b. Full Princeton collection", None if args.skip_full else
             (lambda: bench_full(bins, work, logdir, args.full_cap)), report_full),
        ]:
            if fn is None:
                sections.append((title, ["Skipped (`--skip-full`)."]))
                continue
            try:
                sections.append((title, rep(fn())))
            except Exception:
                log(f"{title} FAILED")
                traceback.print_exc()
                sections.append((title, failed_section()))
        info["load average at end (1, 5, 15 min)"] = load()
        write_report(RESULTS, "Render benchmark", "tests/bench/render_bench.py", info, sections)
        log(f"wrote {RESULTS}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
