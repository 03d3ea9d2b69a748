"""Benchmark of the prep stages; run by `make bench` from the repository root:

    .venv/bin/python tests/bench/prep_bench.py

Writes tests/bench/results/prep.md (overwritten) with
  1. prep + views over the full Princeton zip: wall time and peak memory of
     the binaries (3 runs each, into fresh folders), and one `make -j2 views`;
  2. our smoothing filter against pymeshlab's two-step smoothing, per mesh,
     on a fixed subset of the Princeton meshes (every 10th id);
  3. the smoothing quality table of tests/oracle/smoothing_compare.py.
Needs target/release/rdsr-{prep,views} (`make bins`) and the shared folder
(../shared, or RDSR_SHARED=/path/to/shared).
"""

import datetime
import hashlib
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tomllib
import traceback
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import TIME, cpu_and_memory, git_revision, load, tail, timed  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "oracle"))

import conftest  # noqa: E402
from conftest import BIN, PSB_ZIP, ROOT, read_off  # noqa: E402
import smoothing_compare  # noqa: E402

RESULTS = ROOT / "tests" / "bench" / "results" / "prep.md"
RUNS = 3  # runs of each full-collection command
REPEAT = 3  # filter repetitions per mesh (median)
SUBSET_STEP = 10  # every 10th Princeton id (sorted): 38 meshes
GOAL_S = 60.0
RSS_HOW = "`/usr/bin/time -f %M`" if TIME.is_file() else "`os.wait4`, an upper bound: it includes this Python process"
USED_CONFIG = None  # the config recorded by section 1's outputs (for section 2's text)
CATEGORIES = ["human", "cup", "glasses", "airplane", "ant", "chair", "octopus", "table",
              "teddy", "hand", "plier", "fish", "bird", "spring", "armadillo", "bust",
              "mech", "bearing", "vase", "fourleg"]


def log(msg):
    print(f"[bench {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def rel(p):
    p = Path(p).resolve()
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return os.path.relpath(p, ROOT)






def binaries_digest(where=None):
    h = hashlib.sha256()
    for b in ("rdsr-prep", "rdsr-views"):
        h.update(((where or BIN) / b).read_bytes())
    return h.hexdigest()[:12]




def check_inputs():
    missing = [b for b in ("rdsr-prep", "rdsr-views") if not (BIN / b).is_file()]
    if missing:
        sys.exit(f"prep_bench: {', '.join(str(BIN / b) for b in missing)} not found; build them with `make bins`")
    if not PSB_ZIP.is_file():
        sys.exit(f"prep_bench: {PSB_ZIP} not found; set RDSR_SHARED to the shared folder "
                 "(the folder holding data/MeshsegBenchmark-1.0.zip), or download it with `make fetch-psb` "
                 "(into data/) and use RDSR_SHARED=.")




def machine():
    cpu, mem = cpu_and_memory()
    version = subprocess.run([str(BIN / "rdsr-prep"), "--version"], capture_output=True, text=True).stdout.strip()
    return {
        "date": datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        "git revision": git_revision(ROOT),
        "binaries": f"{version}, target/release",
        "cores (nproc)": str(os.cpu_count() if not hasattr(os, "sched_getaffinity") else len(os.sched_getaffinity(0))),
        "CPU": cpu,
        "memory": mem,
        "OS": f"{platform.system()} {platform.release()}",
        "Python": platform.python_version(),
    }


# --- 1. full collection ------------------------------------------------------

def object_times(logfile):
    """(object, seconds) of the `<stage> <object>: ok (<t> s)` lines of a --quiet run."""
    pat = re.compile(r"^\w+ (\S+): ok \(([0-9.]+) s\)")
    out = []
    for line in Path(logfile).read_text(errors="replace").splitlines():
        m = pat.match(line)
        if m:
            out.append((m.group(1), float(m.group(2))))
    return out


def tree_files(root):
    """Relative path -> bytes of the files that must be reproducible (all but summaries and logs)."""
    out = {}
    for sub in ["objects.json", "split.json", "prep", "views"]:
        p = root / sub
        files = [p] if p.is_file() else sorted(q for q in p.rglob("*") if q.is_file())
        for q in files:
            out[str(q.relative_to(root))] = q.read_bytes()
    return out


def bench_collection(work):
    res = {"prep": [], "views": [], "load_before": load()}
    last_out = None
    for i in range(RUNS):
        out = work / f"run{i}"
        if last_out is not None:
            shutil.rmtree(last_out)  # keep only the last run, for the comparison with make
        for stage, cmd in [
            ("prep", [BIN / "rdsr-prep", "run", "--collection", PSB_ZIP, "--out", out, "--quiet", "--force"]),
            ("views", [BIN / "rdsr-views", "run", "--out", out, "--quiet", "--force"]),
        ]:
            lf = work / f"{stage}{i}.log"
            log(f"{stage} run {i + 1}/{RUNS} ...")
            t = timed(cmd, lf, cwd=ROOT)
            if t["rc"] != 0:
                raise RuntimeError(f"{' '.join(map(str, cmd))} exited {t['rc']}:\n{tail(lf)}")
            log(f"{stage} run {i + 1}/{RUNS}: {t['wall']:.1f} s wall, {t['cpu']:.1f} s CPU, {t['rss']:.0f} MiB "
                f"(load {load()})")
            res[stage].append(t)
            res[f"{stage}_objects"] = object_times(lf)
        last_out = out
    res["last_out"] = last_out
    res["load_after"] = load()
    global USED_CONFIG
    meta = next((last_out / "prep").glob("*/meta.json"), None)
    if meta is not None:
        USED_CONFIG = json.loads(meta.read_text()).get("config")
    return res


def bench_make(work, direct_out):
    """One `make -j2 views` into a fresh folder; never raises."""
    res = {"load_before": load()}
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    out = work / "make-out"
    # CARGO=true BIN=<the copy>: the `bins` step is a no-op, and make runs the very
    # binaries measured above (and times no build) even if the sources changed meanwhile.
    cmd = ["make", "--no-print-directory", "-j2", "views", f"COLLECTION={PSB_ZIP}", f"OUT={out}", "CARGO=true",
           f"BIN={BIN}"]
    res["cmd"] = f"make -j2 views COLLECTION={rel(PSB_ZIP)} OUT=$TMP CARGO=true BIN=$COPY"
    lf = work / "make-views.log"
    log("make -j2 views ...")
    try:
        t = timed(cmd, lf, env=env, cwd=ROOT)
    except OSError as e:
        res["error"] = f"could not run make: {e}"
        return res
    res.update(t, load_after=load())
    log(f"make -j2 views: {t['wall']:.1f} s wall, {t['cpu']:.1f} s CPU, exit {t['rc']} (load {load()})")
    if t["rc"] != 0:
        res["error"] = f"exited {t['rc']}; last lines:\n{tail(lf)}"
        return res
    # Check what it made: every object done, and the same files as the direct run.
    res["views_files"] = len(list((out / "views").glob("*.json")))
    try:
        a, b = tree_files(direct_out), tree_files(out)
        res["compared"] = len(set(a) | set(b))
        res["differ"] = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    except OSError as e:
        res["compare_error"] = str(e)
    return res


def section_collection(work):
    r = bench_collection(work)
    m = bench_make(work, r["last_out"])
    lines = ["## 1. Full Princeton collection", ""]
    n_obj = len(r.get("prep_objects", []))
    lines.append(f"Collection `{rel(PSB_ZIP)}` ({n_obj} objects prepared, read from the zip). Each command ran {RUNS} times "
                 "into a fresh folder (`--quiet --force`), prep then views; peak memory is the maximum "
                 f"resident set size of the process ({RSS_HOW}). Threads: the default (all cores).")
    lines.append(f"Load average (1, 5, 15 min) before: {r['load_before']}, after: {r['load_after']}.")
    lines.append("")
    lines.append("| command | wall, runs (s) | wall, median (s) | CPU user + sys, median (s) | CPU / wall "
                 "| peak memory, median / max (MiB) |")
    lines.append("|---|---|---|---|---|---|")
    med = {}
    for stage, cmd in [("prep", f"target/release/rdsr-prep run --collection {rel(PSB_ZIP)} --out $TMP --quiet --force"),
                       ("views", "target/release/rdsr-views run --out $TMP --quiet --force")]:
        runs = r[stage]
        med[stage] = {k: statistics.median(t[k] for t in runs) for k in ("wall", "cpu", "rss")}
        med[stage]["rss_max"] = max(t["rss"] for t in runs)
        q = med[stage]
        walls = ", ".join(f"{t['wall']:.1f}" for t in runs)
        lines.append(f"| `{cmd}` | {walls} | {q['wall']:.1f} | {q['cpu']:.1f} | {q['cpu'] / q['wall']:.2f} | "
                     f"{q['rss']:.0f} / {q['rss_max']:.0f} |")
    total = med["prep"]["wall"] + med["views"]["wall"]
    cpu = med["prep"]["cpu"] + med["views"]["cpu"]
    ncores = os.cpu_count()
    met = "met" if total < GOAL_S else "**not met**"
    lines.append("")
    lines.append(f"**prep + views: {total:.1f} s** (sum of the median walls), peak memory "
                 f"{max(med['prep']['rss_max'], med['views']['rss_max']):.0f} MiB. Goal \"< {GOAL_S:.0f} s on 2 cores\": "
                 f"{met}" + ("" if ncores == 2 else f" (this machine has {ncores} cores)") + ".")
    lines.append("")
    lines.append(f"CPU time (user + sys) of the two: {cpu:.1f} s, i.e. {cpu / ncores:.1f} s on {ncores} cores "
                 "with perfect use of them: what an idle machine would approach. A CPU / wall below "
                 f"{ncores} means cores were idle or taken by other processes (see the load average).")
    objs = r.get("prep_objects", [])
    if objs:
        ts = [t for _, t in objs]
        slow = sorted(objs, key=lambda x: -x[1])[:5]
        lines.append("")
        lines.append(f"Per object (prep, last run): median {statistics.median(ts):.2f} s, max {max(ts):.2f} s, "
                     f"sum {sum(ts):.1f} s = {sum(ts) / r['prep'][-1]['wall']:.2f} x the wall time (objects in flight "
                     f"on average). Slowest: " + ", ".join(f"{o} {t:.2f} s" for o, t in slow) + ".")
    lines.append("")
    lines.append("### Through make")
    lines.append("")
    lines.append("How users run it: one process per object and stage (`--threads 1`), two at a time, plus "
                 "`rdsr-prep list` and the summaries. `CARGO=true BIN=<the copy>` skip make's `cargo build` step "
                 "and run the binaries measured above, so no build is timed.")
    lines.append("")
    if "cmd" in m:
        lines.append(f"`{m['cmd']}`")
        lines.append("")
    if "error" in m:
        lines.append("**Failed:**")
        lines.append("")
        lines.append("```")
        lines.append(m["error"])
        lines.append("```")
    else:
        lines.append(f"* wall time **{m['wall']:.1f} s** (one run), CPU user + sys {m['cpu']:.1f} s "
                     f"(CPU / wall {m['cpu'] / m['wall']:.2f}), peak memory of any one process {m['rss']:.0f} MiB")
        lines.append(f"* load average before {m['load_before']}, after {m['load_after']}")
        lines.append(f"* {m['views_files']} view files written")
        if "compare_error" in m:
            lines.append(f"* comparison with the direct run failed: {m['compare_error']}")
        elif m["differ"]:
            lines.append(f"* **{len(m['differ'])} of {m['compared']} files differ** from the direct run's "
                         f"(objects.json, split.json, prep/, views/), e.g. " + ", ".join(f"`{d}`" for d in m["differ"][:5]))
        else:
            lines.append(f"* all {m['compared']} files (objects.json, split.json, prep/, views/) byte-identical "
                         "to the direct run's")
    headline = dict(objects=n_obj, total=total, cpu=cpu, prep=med["prep"], views=med["views"],
                    make=m.get("wall"), make_error="error" in m)
    return "\n".join(lines), headline


# --- 2. smoothing time per mesh ----------------------------------------------

def subset(z):
    ids = sorted(int(Path(n).stem) for n in z.namelist()
                 if re.fullmatch(r".*/data/off/\d+\.off", n))
    return ids[::SUBSET_STEP]


def smoothing_params():
    """The smoothing parameters of the measured binaries: the config recorded in a
    meta.json of section 1 (their built-in defaults, as `smooth` runs without --config),
    else configs/prep.toml."""
    try:
        if USED_CONFIG is not None:
            cfg, where = USED_CONFIG, "the binaries' built-in defaults, as recorded in meta.json"
        else:
            cfg, where = tomllib.loads((ROOT / "configs" / "prep.toml").read_text()), "`configs/prep.toml`"
        return "; ".join(
            f"level {i}: {c['outer_iterations']} rounds of {c['normal_iterations']} normal + "
            f"{c['vertex_iterations']} vertex iterations, sigma_r {c['sigma_r']}, sigma_s x {c['sigma_s_factor']}"
            for i, c in ((1, cfg["level1"]), (2, cfg["level2"]))) + f" ({where})"
    except (OSError, KeyError, tomllib.TOMLDecodeError) as e:
        return f"(parameters unknown: {e})"


def ours(mesh, out, level, threads=None):
    env = dict(os.environ)
    if threads is not None:
        env["RAYON_NUM_THREADS"] = str(threads)
    else:
        env.pop("RAYON_NUM_THREADS", None)
    cmd = [str(BIN / "rdsr-prep"), "smooth", str(mesh), "--out", str(out), "--level", str(level),
           "--repeat", str(REPEAT)]
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {p.returncode}\n{p.stdout}\n{p.stderr}")
    return float(p.stdout.split()[-1])


def section_smoothing_time(work):
    load_before = load()
    rows = []
    with zipfile.ZipFile(PSB_ZIP) as z:
        ids = subset(z)
        for k, i in enumerate(ids):
            data = z.read(f"MeshsegBenchmark-1.0/data/off/{i}.off")
            mesh = work / f"{i}.off"
            mesh.write_bytes(data)
            v, f = read_off(mesh)
            out = work / f"{i}.ply"
            r = dict(id=i, category=CATEGORIES[(i - 1) // 20], faces=len(f))
            r["l1"] = ours(mesh, out, 1)
            r["l2"] = ours(mesh, out, 2)
            r["l1_1t"] = ours(mesh, out, 1, threads=1)
            r["l2_1t"] = ours(mesh, out, 2, threads=1)
            r["pm"] = statistics.median(smoothing_compare.pymeshlab_two_step(v, f)[1] for _ in range(REPEAT))
            mesh.unlink()
            out.unlink(missing_ok=True)
            log(f"smoothing {k + 1}/{len(ids)}: {i} ({len(f)} faces) L1 {r['l1']:.3f} s, L2 {r['l2']:.3f} s, "
                f"L1 1 thread {r['l1_1t']:.3f} s, pymeshlab {r['pm']:.3f} s")
            rows.append(r)
    ratio = [r["pm"] / r["l1"] for r in rows]
    ratio_1t = [r["pm"] / r["l1_1t"] for r in rows]
    ratio_l2 = [r["pm"] / r["l2"] for r in rows]
    ratio_l2_1t = [r["pm"] / r["l2_1t"] for r in rows]
    lines = ["## 2. Smoothing time per mesh", ""]
    lines.append(
        f"Every {SUBSET_STEP}th Princeton id ({len(rows)} meshes, read from the zip, not normalised). Ours: "
        f"`target/release/rdsr-prep smooth MESH.off --out X.ply --level L --repeat {REPEAT}`, which prints the "
        "median time of the filter alone (adjacency precomputation included, reading and writing excluded). "
        "pymeshlab: `apply_coord_two_steps_smoothing("
        + ", ".join(f"{k}={v}" for k, v in smoothing_compare.PYMESHLAB_TWO_STEP.items())
        + f")` on `pymeshlab.Mesh(v, f)` from `conftest.read_off`, only the filter call timed, median of {REPEAT}.")
    lines.append("")
    lines.append(f"Our binary smooths one mesh with several threads (rayon, {os.cpu_count()} on this machine); "
                 "pymeshlab's filter is single-threaded. The 1-thread columns run ours with "
                 "`RAYON_NUM_THREADS=1`, the fair single-core comparison (and what each process does under "
                 "`make -j2`, where objects, not faces, are spread over the cores). The two filters do not do the "
                 f"same amount of work: ours is {smoothing_params()}; pymeshlab's is "
                 f"{smoothing_compare.PYMESHLAB_TWO_STEP['stepsmoothnum']} steps of "
                 f"{smoothing_compare.PYMESHLAB_TWO_STEP['stepnormalnum']} normal + "
                 f"{smoothing_compare.PYMESHLAB_TWO_STEP['stepfitnum']} fitting iterations.")
    lines.append("")
    lines.append(f"Load average before this section: {load_before}, after: {load()}.")
    lines.append("")
    n_faster = sum(x > 1 for x in ratio)
    n_faster_1t = sum(x > 1 for x in ratio_1t)
    summary = (f"**Median ratio pymeshlab / ours level 1: {statistics.median(ratio):.2f} x** with all cores "
               f"(ours faster on {n_faster} of {len(rows)} meshes), **{statistics.median(ratio_1t):.2f} x with "
               f"one thread** (faster on {n_faster_1t} of {len(rows)}). Level 2: "
               f"{statistics.median(ratio_l2):.2f} x, one thread {statistics.median(ratio_l2_1t):.2f} x. "
               f"Goal \"our smoothing faster per mesh than pymeshlab's\" (level 1, one thread): "
               + ("met" if n_faster_1t == len(rows) else
                  "met on the median" if statistics.median(ratio_1t) > 1 else "**not met**") + ".")
    lines.append(summary)
    lines.append("")
    lines.append("| id | category | faces | ours L1 (s) | ours L2 (s) | ours L1, 1 thread (s) | ours L2, 1 thread (s) "
                 "| pymeshlab (s) | pymeshlab / ours L1 | pymeshlab / ours L1, 1 thread |")
    lines.append("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        lines.append(f"| {r['id']} | {r['category']} | {r['faces']} | {r['l1']:.4f} | {r['l2']:.4f} | "
                     f"{r['l1_1t']:.4f} | {r['l2_1t']:.4f} | {r['pm']:.4f} | {r['pm'] / r['l1']:.2f} | "
                     f"{r['pm'] / r['l1_1t']:.2f} |")
    tot = {k: sum(r[k] for r in rows) for k in ("l1", "l2", "l1_1t", "l2_1t", "pm")}
    lines.append(f"| **sum** | | {sum(r['faces'] for r in rows)} | {tot['l1']:.3f} | {tot['l2']:.3f} | "
                 f"{tot['l1_1t']:.3f} | {tot['l2_1t']:.3f} | {tot['pm']:.3f} | {tot['pm'] / tot['l1']:.2f} | "
                 f"{tot['pm'] / tot['l1_1t']:.2f} |")
    headline = dict(ratio=statistics.median(ratio), ratio_1t=statistics.median(ratio_1t),
                    ratio_l2=statistics.median(ratio_l2), ratio_l2_1t=statistics.median(ratio_l2_1t))
    return "\n".join(lines), headline


# --- 3. smoothing quality ----------------------------------------------------

def section_quality(work):
    rows = smoothing_compare.compare(work)
    lines = ["## 3. Smoothing quality", ""]
    lines.append(
        "From `tests/oracle/smoothing_compare.py` (also checked by `tests/oracle/test_smoothing.py`): a sphere, a "
        "subdivided cube and the Princeton armadillo (`psb-sample/293.off`) with Gaussian noise along the vertex "
        "normals (sigma = 0.25 x mean edge length, seed 0), run through `rdsr-prep run`; pymeshlab's two-step "
        "smoothing on our level 0. Normal error: mean angle between each face normal and the clean mesh's; "
        "mean dihedral: mean angle between edge-adjacent faces (lower = smoother); volume change against level 0; "
        "Hausdorff: one-sided distance to level 0 (max / mean, unit bounding sphere).")
    lines.append("")
    lines.append(smoothing_compare.table(rows))
    return "\n".join(lines)


# --- main --------------------------------------------------------------------

def run_section(name, fn, work):
    """Runs one section; an error becomes a paragraph of the report.
    Returns (markdown, headline or None)."""
    t = time.perf_counter()
    try:
        out = fn(work)
    except Exception as e:  # noqa: BLE001 - reported, the other sections still run
        log(f"{name} FAILED: {e}")
        traceback.print_exc()
        out = (f"## {name}\n\n**Failed:**\n\n```\n{''.join(traceback.format_exception_only(type(e), e)).strip()}\n```", None)
    log(f"{name}: {time.perf_counter() - t:.0f} s")
    return out if isinstance(out, tuple) else (out, None)


def snapshot_binaries(tmp):
    """Copies the binaries to tmp/bin and points this script (and the oracle helpers) at the
    copy, so that a rebuild of target/release during the run changes nothing measured."""
    global BIN
    dst = tmp / "bin"
    dst.mkdir()
    for b in ("rdsr-prep", "rdsr-views"):
        shutil.copy2(BIN / b, dst / b)
    BIN = dst
    conftest.BIN = dst  # conftest.run(), used by smoothing_compare.compare()


def main():
    check_inputs()
    log(f"collection {PSB_ZIP}, binaries {BIN}, results -> {rel(RESULTS)}")
    info = machine()
    digest = binaries_digest()
    info["binaries"] += f" (sha256 of rdsr-prep + rdsr-views: {digest}), copied at the start and run from the copy"
    load_start = load()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="rdsr-bench-") as tmp:
        tmp = Path(tmp)
        for d in ("collection", "smoothing", "quality"):
            (tmp / d).mkdir()
        snapshot_binaries(tmp)
        s1, h1 = run_section("1. Full Princeton collection", section_collection, tmp / "collection")
        s2, h2 = run_section("2. Smoothing time per mesh", section_smoothing_time, tmp / "smoothing")
        s3, _ = run_section("3. Smoothing quality", section_quality, tmp / "quality")
        rebuilt = binaries_digest(ROOT / "target" / "release") != digest
    elapsed = time.perf_counter() - t0

    lines = ["# Prep benchmark", ""]
    lines.append("Written by `make bench` (`tests/bench/prep_bench.py`); do not edit by hand, rerun it. "
                 "Timings are wall-clock on a shared machine: compare runs only on the same machine and "
                 "mind the load average.")
    lines.append("")
    lines.append("| | |")
    lines.append("|---|---|")
    for k, v in info.items():
        lines.append(f"| {k} | {v} |")
    lines.append(f"| load average (1, 5, 15 min) | start {load_start}, end {load()} |")
    lines.append(f"| benchmark wall time | {elapsed / 60:.1f} min |")
    if rebuilt:
        lines.append("")
        lines.append("Note: target/release was rebuilt while the benchmark ran; what was measured throughout is "
                     "the copy taken at the start (the digest above).")
    lines.append("")
    lines.append("## Headline")
    lines.append("")
    if h1:
        lines.append(f"* prep + views over the {h1['objects']} Princeton meshes: **{h1['total']:.1f} s** wall (medians: "
                     f"prep {h1['prep']['wall']:.1f} s, views {h1['views']['wall']:.1f} s; peak memory "
                     f"{h1['prep']['rss_max']:.0f} / {h1['views']['rss_max']:.0f} MiB); goal < {GOAL_S:.0f} s on 2 cores: "
                     + ("met" if h1["total"] < GOAL_S else "**not met**")
                     + f"; CPU time {h1['cpu']:.1f} s = {h1['cpu'] / os.cpu_count():.1f} s on {os.cpu_count()} idle cores")
        lines.append("* `make -j2 views`: " + ("failed" if h1["make_error"] else f"{h1['make']:.1f} s wall"))
    else:
        lines.append("* full collection: failed (section 1)")
    if h2:
        lines.append(f"* smoothing, median ratio pymeshlab / ours level 1: **{h2['ratio']:.2f} x** all cores, "
                     f"**{h2['ratio_1t']:.2f} x** one thread (level 2: {h2['ratio_l2']:.2f} x / "
                     f"{h2['ratio_l2_1t']:.2f} x)")
    else:
        lines.append("* smoothing time: failed (section 2)")
    lines += ["", s1, "", s2, "", s3, ""]
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text("\n".join(lines))
    log(f"wrote {rel(RESULTS)} ({elapsed / 60:.1f} min)")


if __name__ == "__main__":
    main()
