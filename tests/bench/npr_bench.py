"""Benchmark of the NPR (sketch) stage; run from the repository root:

    .venv/bin/python tests/bench/npr_bench.py [--skip-full] [--full-cap SECONDS] [--no-install] [--objects ID...]

Writes tests/bench/results/npr.md (overwritten) and its contact sheet
tests/bench/results/npr-sheet.png with
  a. wall time, CPU time and peak memory (max RSS) of `rdsr-npr run` over
     the full Princeton collection (380 objects x 3 levels x 36 views =
     41,040 sketches) after untimed `rdsr-prep run` and `rdsr-views run`;
     the failed objects and the sketches without a line pixel, counted from
     the tars themselves;
  b. per-image time of `rdsr-npr draw` (median of --repeat, so without the
     process start; and the whole process) against Blender Freestyle
     (silhouette + suggestive contours, headless, tests/bench/freestyle_render.py:
     time of bpy.ops.render.render inside Blender, median of several; and
     the whole `blender -b` process), same meshes (psb-sample, level 0),
     cameras (3 front views per object) and 128x128 resolution, measured in
     the same run, with the agreement of the two drawings;
  c. the contact sheet: ours beside Freestyle's for 6 objects.
Needs target/release/rdsr-{prep,views,npr} (`make bins`), the test venv
(`make venv`), the shared folder (../shared, or RDSR_SHARED=/path/to/shared)
and `blender` (Debian package; installed with apt-get when missing and this
runs as root, unless --no-install). The binaries and configs/npr.toml are
copied to a temporary folder first, so a concurrent rebuild or edit cannot
change them mid-run.
"""

import argparse
import datetime
import hashlib
import io
import json
import os
import platform
import re
import shutil
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont
from scipy.ndimage import binary_erosion, distance_transform_edt

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import (TIME, copy_bins, cpu_and_memory, failed_section, git_revision, load, prepare,  # noqa: E402
                      tail, timed, write_report)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "oracle"))
from conftest import BIN, PSB_SAMPLE, PSB_ZIP, ROOT, read_ply  # noqa: E402

RESULTS = ROOT / "tests" / "bench" / "results" / "npr.md"
SHEET = RESULTS.with_name("npr-sheet.png")
FREESTYLE = ROOT / "tests" / "bench" / "freestyle_render.py"
CONFIG = ROOT / "configs" / "npr.toml"
BINS = ("rdsr-prep", "rdsr-views", "rdsr-npr")
LEVELS, VIEWS = 3, 36
GOAL_FULL_S = 300.0
GOAL_RATIO = 20.0
REPEAT_OURS = 9  # `rdsr-npr draw --repeat` (median, in the process)
REPEAT_FS = 3  # timed Freestyle renders per image (median), after one warm-up render per Blender process
WHOLE_RUNS = 3  # whole-process runs of `rdsr-npr draw` per image (median)
FS_WHOLE_OBJECTS = 6  # objects whose first camera gets a whole-process Blender run (each a few seconds)
CAMERA_VIEWS = (1, 13, 25)  # viewpoints 0, 1, 2; up 0; object scale 1.0 (views = (viewpoint*4+up)*3+scale)
SHEET_OBJECTS = ("human-9", "airplane-74", "octopus-125", "teddy-175", "bust-309", "fourleg-398")
SOLID = np.ones((3, 3), bool)
SOLID_MANY = 20  # a sketch with this many solid pixels has a filled area
TOLERANCE_PX = 1.5  # agreement: a line pixel counts as matched within this distance of the other's lines


def log(msg):
    print(f"[npr-bench {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def rel(p):
    try:
        return str(Path(p).resolve().relative_to(ROOT))
    except ValueError:
        return os.path.relpath(Path(p).resolve(), ROOT)


def ms(x):
    return f"{1e3 * x:.1f}"


def sha(path, n=16):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:n]


def ensure_blender(install):
    """The blender executable, installing the Debian package when allowed."""
    b = shutil.which("blender")
    if b or not install:
        return b
    cmd = ["apt-get", "install", "-y", "--no-install-recommends", "blender"]
    if os.geteuid() != 0:
        if not shutil.which("sudo"):
            return None
        cmd = ["sudo", "-n"] + cmd
    log("blender not found: " + " ".join(cmd))
    env = dict(os.environ, DEBIAN_FRONTEND="noninteractive")
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if p.returncode != 0:
        log(f"apt-get exited {p.returncode}: {p.stderr.strip()[-500:]}")
    return shutil.which("blender")


def blender_version(blender):
    if not blender:
        return "not available"
    p = subprocess.run([blender, "-b", "--factory-startup", "--version"], capture_output=True, text=True)
    return (p.stdout.strip().splitlines() or ["?"])[0]


def machine(bins, cfg, blender):
    cpu, mem = cpu_and_memory()
    npr = bins / "rdsr-npr"
    version = subprocess.run([str(npr), "--version"], capture_output=True, text=True).stdout.strip()
    return {
        "date": datetime.datetime.now().astimezone().strftime("%Y-%m-%d %H:%M %Z"),
        "git revision": git_revision(ROOT),
        "rdsr-npr": f"{version} (binary sha256 {sha(npr)}...)",
        "configuration": f"configs/npr.toml (sha256 {sha(cfg)}...)",
        "Blender": blender_version(blender),
        "cores (nproc)": str(len(os.sched_getaffinity(0))),
        "CPU": cpu,
        "memory": mem,
        "OS": f"{platform.system()} {platform.release()}",
        "Python": platform.python_version(),
        "load average at start (1, 5, 15 min)": load(),
    }


def copy_inputs(work):
    d = copy_bins(BIN, BINS, work, "npr_bench")
    cfg = work / "npr.toml"
    shutil.copy2(CONFIG, cfg)
    return d, cfg


# --- a. full collection ----------------------------------------------------------


def count_sketches(out):
    """Decodes every sketch PNG of OUT/sketches/*.tar: counts, empties, line pixels, bad images, and
    dense areas: "solid" pixels, line pixels whose 3x3 neighbourhood is all line (a 1.25 px line has
    none but where lines cross or run side by side)."""
    n = 0
    solid = {}  # object -> solid pixel counts of its sketches
    empty = []
    bad = []
    pixels = []
    per_level = {lv: [0, 0] for lv in range(LEVELS)}  # level -> [sketches, empty]
    json_empty = 0
    tars = sorted((out / "sketches").glob("*.tar"))
    for tar in tars:
        meta = out / "sketches" / (tar.stem + ".json")
        if meta.is_file():
            json_empty += sum(lv.get("empty_views", 0) for lv in json.loads(meta.read_text()).get("levels", []))
        with tarfile.open(tar) as tf:
            for m in tf.getmembers():
                if not m.name.endswith(".sketch.png"):
                    continue
                a = np.asarray(Image.open(io.BytesIO(tf.extractfile(m).read())))
                n += 1
                lv = int(re.search(r"_l(\d+)_v\d+", m.name).group(1))
                per_level.setdefault(lv, [0, 0])[0] += 1
                if a.shape != (128, 128) or not set(np.unique(a)) <= {0, 255}:
                    bad.append(m.name)
                k = int((a > 0).sum())
                pixels.append(k)
                solid.setdefault(tar.stem, []).append(int(binary_erosion(a > 0, SOLID).sum()))
                if k == 0:
                    empty.append(m.name)
                    per_level[lv][1] += 1
    return {"tars": len(tars), "sketches": n, "empty": empty, "bad": bad, "pixels": pixels, "solid": solid,
            "per_level": per_level, "json_empty": json_empty}


def bench_full(bins, cfg, work, logdir, cap):
    out = work / "a"
    log(f"a: prep + views of {PSB_ZIP} -> {out} (untimed)")
    pv = prepare(bins, PSB_ZIP, out, logdir, "a", cwd=ROOT)
    n_obj = len(json.loads((out / "objects.json").read_text())["objects"])
    load0 = load()
    log(f"a: rdsr-npr run over {n_obj} objects (cap {cap:.0f} s), load {load0}")
    cmd = [bins / "rdsr-npr", "run", "--out", out, "--config", cfg, "--threads", "0", "--quiet"]
    logfile = logdir / "a-npr.log"
    if cap > 0:
        cmd = ["timeout", "--signal=INT", str(int(cap))] + cmd
    r = timed(cmd, logfile, cwd=ROOT)
    capped = cap > 0 and r["rc"] == 124
    load1 = load()
    summary = {}
    if (out / "summary" / "sketches.json").is_file():
        summary = json.loads((out / "summary" / "sketches.json").read_text())
    if r["rc"] != 0 and not capped:
        log(f"a: rdsr-npr run exited {r['rc']}:\n{tail(logfile)}")
    log("a: decoding the sketches")
    c = count_sketches(out)
    return {"prep": pv["prep"], "views": pv["views"], "npr": r, "objects": n_obj, "capped": capped, "cap": cap,
            "load_before": load0, "load_after": load1, "summary": summary, "count": c, "log_tail": tail(logfile)}


def report_full(b):
    r, c, s = b["npr"], b["count"], b["summary"]
    expected = b["objects"] * LEVELS * VIEWS
    cores = len(os.sched_getaffinity(0))
    cpu = r["user"] + r["sys"]
    failed = s.get("failed", [])
    L = [
        f"`rdsr-prep run --collection {rel(PSB_ZIP)} --out TMP --quiet` and `rdsr-views run --out TMP --quiet` "
        f"(untimed: prep {b['prep']['wall']:.1f} s, views {b['views']['wall']:.1f} s), then, timed, "
        "`rdsr-npr run --out TMP --config configs/npr.toml --threads 0 --quiet`: "
        f"{b['objects']} objects x {LEVELS} levels x {VIEWS} views = {expected} sketches (curvature once per level, "
        "then per view occluding + suggestive contours, BVH visibility, chaining, 4x4 supersampled raster, PNG, "
        f"tar, JSON). Wall and CPU (user + sys) time, max RSS from {'GNU time' if TIME.is_file() else 'os.wait4'}.",
        "",
        "| stage | wall s | CPU s | CPU / wall | max RSS MiB | sketches / s |",
        "|---|---|---|---|---|---|",
        f"| rdsr-npr run | {r['wall']:.1f} | {cpu:.1f} | {cpu / max(r['wall'], 1e-9):.2f} | {r['rss']:.0f} "
        f"| {c['sketches'] / max(r['wall'], 1e-9):.0f} |",
        "",
    ]
    if b["capped"]:
        est = r["wall"] * expected / max(c["sketches"], 1)
        L.append(f"**Stopped at the cap of {b['cap']:.0f} s after {c['sketches']} of {expected} sketches: "
                 f"EXTRAPOLATED full stage {est:.0f} s ({est / 60:.1f} min) (goal < {GOAL_FULL_S:.0f} s: "
                 f"{'met' if est < GOAL_FULL_S else 'NOT met'}).**")
    else:
        L.append(f"**Sketch stage: {r['wall']:.1f} s ({r['wall'] / 60:.1f} min) for {c['sketches']} sketches, "
                 f"{c['sketches'] / max(r['wall'], 1e-9):.0f} sketches per second, "
                 f"{1e3 * r['wall'] / max(c['sketches'], 1):.2f} ms wall per sketch on {cores} cores "
                 f"(goal < {GOAL_FULL_S:.0f} s: {'met' if r['wall'] < GOAL_FULL_S else 'NOT met'}); "
                 f"peak memory {r['rss']:.0f} MiB; exit status {r['rc']}.**")
    if cpu / max(r["wall"], 1e-9) < 0.8 * cores:
        L.append(f"It kept {cpu / max(r['wall'], 1e-9):.2f} of {cores} cores busy (load average before: "
                 f"{b['load_before'].split()[0]}). ESTIMATE, not a measurement: with all cores busy, "
                 f"CPU time / cores = {cpu / cores:.0f} s.")
    px = np.array(c["pixels"] or [0])
    L += [
        "",
        f"Checks: {len(failed)} failed objects{': ' + ', '.join(str(f) for f in failed[:10]) if failed else ''}; "
        f"summary done {s.get('done')} of {s.get('objects')}; {c['tars']} tars holding {c['sketches']} sketch PNGs "
        f"(expected {expected}); {len(c['bad'])} PNGs not 128x128 binary (0/255); "
        f"**{len(c['empty'])} sketches without a line pixel** (the JSONs' `empty_views` sum: {c['json_empty']}).",
        "",
        "| level | sketches | empty |",
        "|---|---|---|",
    ]
    for lv, (n, e) in sorted(c["per_level"].items()):
        L.append(f"| {lv} | {n} | {e} |")
    L += [
        "",
        f"Line pixels per sketch: median {np.median(px):.0f}, 1st percentile {np.percentile(px, 1):.0f}, "
        f"99th {np.percentile(px, 99):.0f}, max {px.max()} (of 16384).",
    ]
    if c["empty"]:
        by_obj = {}
        for name in c["empty"]:
            by_obj[name.split("_l")[0]] = by_obj.get(name.split("_l")[0], 0) + 1
        worst = sorted(by_obj.items(), key=lambda kv: -kv[1])[:10]
        L.append("Empty sketches by object (most first): " + ", ".join(f"{k} {v}" for k, v in worst) + ".")
    solid = c["solid"]
    many = {o: sum(x >= SOLID_MANY for x in v) for o, v in solid.items()}
    allv = np.array([x for v in solid.values() for x in v] or [0])
    worst = sorted(many.items(), key=lambda kv: (-kv[1], kv[0]))[:12]
    L.append(f"Dense areas: {sum(many.values())} sketches ({100 * sum(many.values()) / max(len(allv), 1):.1f}%) "
             f"of {sum(1 for v in many.values() if v)} objects have >= {SOLID_MANY} solid pixels (line pixels whose "
             f"3x3 neighbourhood is all line; median over all sketches {np.median(allv):.0f}, max {allv.max()}); "
             "most affected objects (sketches of 108): " + ", ".join(f"{o} {k}" for o, k in worst if k) + ". "
             "Two kinds, to tell apart on the images: thin parts whose two contours merge into one thick line "
             "(chair legs, glasses frames, tentacles: expected at 128x128), and runs of closely spaced parallel "
             "lines that fill an area (suggestive contours on corrugated or finely tessellated parts).")
    L.append(f"Load average before / after: {b['load_before']} / {b['load_after']}.")
    return L


# --- b. per image against Freestyle ------------------------------------------------


def write_off(path, v, f):
    with open(path, "w") as fh:
        fh.write(f"OFF\n{len(v)} {len(f)} 0\n")
        fh.writelines(f"{x:.9g} {y:.9g} {z:.9g}\n" for x, y, z in v)
        fh.writelines(f"3 {a} {b} {c}\n" for a, b, c in f)


def images_for(out, work, only=None):
    """One OFF per psb-sample object (its level 0, written from the level PLY so
    both programs read the same text) and its cameras (CAMERA_VIEWS; object
    scale 1.0, so the mesh's own coordinates are the world's)."""
    d = work / "b-in"
    d.mkdir()
    jobs = []
    for o in json.loads((out / "objects.json").read_text())["objects"]:
        obj = o["object"]
        if only and obj not in only:
            continue
        v, f, _ = read_ply(out / "prep" / obj / "level0.ply")
        off = d / f"{obj}.off"
        write_off(off, v, f)
        views = {x["view"]: x for x in json.loads((out / "views" / f"{obj}.json").read_text())["views"]}
        for k in CAMERA_VIEWS:
            assert views[k]["object_scale"] == 1.0, (obj, k)
            cam = d / f"{obj}-v{k:02d}.json"
            cam.write_text(json.dumps({key: views[k]["front"][key] for key in
                                       ("position", "target", "up", "fov_y_deg", "width", "height")}))
            jobs.append({"object": obj, "view": k, "faces": len(f), "mesh": str(off), "camera": str(cam)})
    return jobs


# "... 55.5 ms in all = read 17.1 + prepare 30.5 + draw 7.9 (+ write), medians of 15 ..."
DRAW_MS = re.compile(r"([\d.]+) ms in all = read ([\d.]+) \+ prepare ([\d.]+) \+ draw ([\d.]+) \(\+ write\), medians of (\d+)")


def ours_times(bins, cfg, jobs, work, logdir, fast):
    """Ours per image, from the phase medians `draw --repeat` prints:
    `ours_s` = prepare + draw (mesh in memory, every per-mesh computation
    redone: what Freestyle's render does with the scene loaded), `ours_view_s`
    = draw alone (one more view of a prepared mesh, as the dataset stage
    draws its 36 views), `ours_all_s` = read + prepare + draw + writing the PNG
    into the work folder (on disk; each write ends with an fdatasync)."""
    d = work / "b-ours"
    d.mkdir()
    for k, j in enumerate(jobs):
        png = d / f"{j['object']}-v{j['view']:02d}.png"
        fast_png = fast / png.name
        cmd = [bins / "rdsr-npr", "draw", j["mesh"], "--camera", j["camera"], "--config", cfg]
        for key, target in (("ours_s", fast_png), ("ours_all_s", png)):
            r = timed(cmd + ["--out", target, "--repeat", REPEAT_OURS], logdir / "b-ours.log", cwd=ROOT)
            text = (logdir / "b-ours.log").read_text()
            m = DRAW_MS.search(text)
            if r["rc"] != 0 or not m:
                raise RuntimeError(f"rdsr-npr draw on {j['object']} exited {r['rc']}:\n{text[-2000:]}")
            if key == "ours_s":
                j["ours_s"] = (float(m.group(3)) + float(m.group(4))) / 1e3
                j["ours_view_s"] = float(m.group(4)) / 1e3
                j["ours_read_s"] = float(m.group(2)) / 1e3
                j["ours_cpu_per"] = (r["user"] + r["sys"]) / REPEAT_OURS  # one process start per REPEAT_OURS
            else:
                j["ours_all_s"] = r["wall"] / REPEAT_OURS
        whole = [timed(cmd + ["--out", fast_png], logdir / "b-ours-whole.log", cwd=ROOT) for _ in range(WHOLE_RUNS)]
        j["ours_whole_s"] = statistics.median(w["wall"] for w in whole)
        j["ours_png"] = str(png)
        if k % 10 == 0:
            log(f"b: ours {k + 1}/{len(jobs)} {j['object']} v{j['view']}: {ms(j['ours_s'])} ms "
                f"(view alone {ms(j['ours_view_s'])} ms, with reading and the PNG on disk {ms(j['ours_all_s'])} ms), "
                f"whole {ms(j['ours_whole_s'])} ms")


def blender_cmd(blender, jobs_file, times_file, *extra):
    return [blender, "-b", "--factory-startup", "-noaudio", "-P", FREESTYLE, "--", "--jobs", jobs_file,
            "--times", times_file, *extra]


def freestyle_times(blender, jobs, work, logdir):
    d = work / "b-fs"
    d.mkdir()
    fs_jobs = []
    for j in jobs:
        j["fs_png"] = str(d / f"{j['object']}-v{j['view']:02d}.png")
        fs_jobs.append({"mesh": j["mesh"], "camera": j["camera"], "out": j["fs_png"]})
    jf = d / "jobs.json"
    jf.write_text(json.dumps(fs_jobs))
    res = {}
    for name, extra in [("fs", []), ("cycles", ["--no-freestyle"])]:
        tf = d / f"times-{name}.json"
        if name == "cycles":  # the renderer alone: write its (empty) images elsewhere
            alt = [dict(x, out=str(d / f"nofs-{i}.png")) for i, x in enumerate(fs_jobs)]
            jf2 = d / "jobs-cycles.json"
            jf2.write_text(json.dumps(alt))
            cmd = blender_cmd(blender, jf2, tf, "--repeat", REPEAT_FS, "--warmup", 1, *extra)
        else:
            cmd = blender_cmd(blender, jf, tf, "--repeat", REPEAT_FS, "--warmup", 1, *extra)
        log(f"b: Blender ({name}) over {len(fs_jobs)} images")
        r = timed(cmd, logdir / f"b-blender-{name}.log", cwd=ROOT)
        if r["rc"] != 0 or not tf.is_file():
            raise RuntimeError(f"blender exited {r['rc']}:\n{tail(logdir / f'b-blender-{name}.log', 30)}")
        res[name] = json.loads(tf.read_text())
        for j, t in zip(jobs, res[name]["results"]):
            j[f"{name}_s"] = statistics.median(t["render_s"])
        res[f"{name}_process"] = r
    # Whole process: one `blender -b` per image (start-up, scene set-up, mesh load, render, save).
    seen = []
    for j in jobs:
        if j["object"] in seen or len(seen) >= FS_WHOLE_OBJECTS:
            continue
        seen.append(j["object"])
        one = d / f"one-{j['object']}.json"
        one.write_text(json.dumps([{"mesh": j["mesh"], "camera": j["camera"], "out": str(d / "one.png")}]))
        r = timed(blender_cmd(blender, one, d / "one-times.json", "--repeat", 1, "--warmup", 0),
                  logdir / "b-blender-whole.log", cwd=ROOT)
        if r["rc"] != 0:
            raise RuntimeError(f"blender (whole process) exited {r['rc']}:\n{tail(logdir / 'b-blender-whole.log')}")
        j["fs_whole_s"] = r["wall"]
        j["fs_whole_render_s"] = json.loads((d / "one-times.json").read_text())["results"][0]["render_s"][0]
    return res


def lines_of(path, freestyle):
    a = np.asarray(Image.open(path).convert("RGBA"))[:, :, 3] if freestyle else np.asarray(Image.open(path))
    return a >= 128


def agreement(ours, fs):
    """Share of each drawing's line pixels within TOLERANCE_PX of the other's."""
    if not ours.any() or not fs.any():
        return float("nan"), float("nan")
    d_fs = distance_transform_edt(~fs)
    d_ours = distance_transform_edt(~ours)
    return float((d_fs[ours] <= TOLERANCE_PX).mean()), float((d_ours[fs] <= TOLERANCE_PX).mean())


def fast_folder(work):
    """A folder on tmpfs (/dev/shm) when there is one, else in work; and its kind."""
    shm = Path("/dev/shm")
    if shm.is_dir() and os.access(shm, os.W_OK):
        return Path(tempfile.mkdtemp(prefix="rdsr-npr-bench-", dir=shm)), "tmpfs (/dev/shm)"
    d = work / "b-fast"
    d.mkdir()
    return d, "the work folder (no writable /dev/shm)"


def bench_per_image(bins, cfg, blender, work, logdir, only=None):
    if not blender:
        raise RuntimeError("blender not found (Debian package `blender`; run as root or drop --no-install)")
    out = work / "b"
    log(f"b: prep + views of {PSB_SAMPLE} -> {out} (untimed)")
    prepare(bins, PSB_SAMPLE, out, logdir, "b", cwd=ROOT)
    jobs = images_for(out, work, only)
    if not jobs:
        raise RuntimeError(f"no psb-sample object matches --objects {' '.join(only or [])}")
    load0 = load()
    fast, fast_kind = fast_folder(work)
    try:
        ours_times(bins, cfg, jobs, work, logdir, fast)
    finally:
        shutil.rmtree(fast, ignore_errors=True)
    res = freestyle_times(blender, jobs, work, logdir)
    for j in jobs:
        o, f = lines_of(j["ours_png"], False), lines_of(j["fs_png"], True)
        j["ours_px"], j["fs_px"] = int(o.sum()), int(f.sum())
        j["ours_solid"], j["fs_solid"] = (int(binary_erosion(x, SOLID).sum()) for x in (o, f))
        j["prec"], j["rec"] = agreement(o, f)
        j["ratio"] = j["fs_s"] / j["ours_s"]
        j["ratio_view"] = j["fs_s"] / j["ours_view_s"]
    return {"jobs": jobs, "blender": res["fs"]["blender"], "load_before": load0, "load_after": load(),
            "fs_process": res["fs_process"], "fast_kind": fast_kind}


def report_per_image(b):
    jobs = b["jobs"]
    objs = []
    for j in jobs:
        if j["object"] not in objs:
            objs.append(j["object"])

    def med(key, sel=None):
        xs = [j[key] for j in (sel or jobs) if key in j and j[key] == j[key]]
        return statistics.median(xs) if xs else float("nan")

    whole = [j for j in jobs if "fs_whole_s" in j]
    L = [
        f"psb-sample ({len(objs)} objects, one Princeton mesh per category), level 0 (normalised, the mesh "
        f"written once as OFF and read by both), the front cameras of views {', '.join(map(str, CAMERA_VIEWS))} "
        f"(viewpoints 0-2, first up vector, object scale 1.0), 128x128, 50 degree vertical field of view: "
        f"{len(jobs)} images.",
        "",
        f"* **Ours**: `rdsr-npr draw MESH --camera CAM --out PNG --config configs/npr.toml --repeat {REPEAT_OURS}`, "
        "the phase medians it prints. *Ours ms* = prepare + draw: with the mesh in memory, everything redone for "
        "the image (normals, curvature and derivative tensor, creases, BVH, then the view's fields, lines, "
        "visibility and strokes), which is what Freestyle's render does with the scene loaded. *View alone*: the "
        "draw phase, the cost of one more view of a prepared mesh (how the dataset stage draws its 36 views). "
        "*With reading*: wall time per repetition, reading and cleaning the OFF and writing the PNG to disk "
        "(fdatasync) included. *Whole process*: wall time of one command with "
        f"`--repeat 1` (median of {WHOLE_RUNS} runs).",
        f"* **Freestyle** ({b['blender']}, `tests/bench/freestyle_render.py`, headless `blender -b`): parameter "
        "editor, one line set, visible silhouette + suggestive contour edges (`use_suggestive_contours`, "
        "`use_smoothness` on a smooth-shaded mesh, sphere radius 1.0 and kr derivative epsilon 0.0: Blender's "
        "defaults), 1.25 px black lines, view map not cached; the mesh has a Holdout material on a transparent "
        "film, so only lines reach the image (alpha >= 0.5 = line), rendered by Cycles on the CPU with 1 sample, "
        "no bounces, no denoising: the cheapest render a Freestyle image can have (EEVEE, the other Freestyle "
        "engine, needs an OpenGL context: headless it fell back to software EGL at about 6 s per image). "
        f"Per image: median of {REPEAT_FS} `bpy.ops.render.render()` calls timed inside the script, after one "
        "warm-up render per Blender process (Cycles' kernel loading); it rebuilds Freestyle's view map every "
        "time, as ours recomputes curvature every time. *Cycles alone*: the same with Freestyle off. *Whole "
        f"process*: one `blender -b ...` per image for the first camera of {FS_WHOLE_OBJECTS} objects.",
        "* Both may use all cores (ours: rayon in parts of the drawing; Blender: Cycles' render threads, "
        "Freestyle's view map is single-threaded). ratio = Freestyle per image / ours per image (> 1: ours faster); "
        "view ratio = Freestyle per image / ours view alone. Agreement "
        f"(tolerance {TOLERANCE_PX} px): the share of our line pixels within {TOLERANCE_PX} px of a "
        "Freestyle line pixel (ours in FS), and the converse (FS in ours). Solid px: line pixels whose 3x3 "
        "neighbourhood is all line (dense areas; see section a).",
        "",
        "| object | faces | ours ms | ours view alone ms | ours with reading ms | ours whole-process ms | Freestyle ms "
        "| of which Cycles alone ms | ratio | view ratio | Freestyle whole-process ms | ours px | FS px | ours in FS "
        "| FS in ours | solid px ours / FS |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in objs:
        sel = [j for j in jobs if j["object"] == o]
        fw = [j["fs_whole_s"] for j in sel if "fs_whole_s" in j]
        L.append(f"| {o} | {sel[0]['faces']} | {ms(med('ours_s', sel))} | {ms(med('ours_view_s', sel))} "
                 f"| {ms(med('ours_all_s', sel))} | {ms(med('ours_whole_s', sel))} "
                 f"| {ms(med('fs_s', sel))} | {ms(med('cycles_s', sel))} | {med('ratio', sel):.1f} "
                 f"| {med('ratio_view', sel):.1f} "
                 f"| {ms(fw[0]) if fw else '-'} | {med('ours_px', sel):.0f} | {med('fs_px', sel):.0f} "
                 f"| {med('prec', sel):.2f} | {med('rec', sel):.2f} "
                 f"| {med('ours_solid', sel):.0f} / {med('fs_solid', sel):.0f} |")
    ratio = med("ratio")
    L += [
        "",
        "(per object: medians over its cameras)",
        "",
        f"**Median over the {len(jobs)} images: ours {ms(med('ours_s'))} ms per image "
        f"(view alone {ms(med('ours_view_s'))} ms, view ratio {med('ratio_view'):.1f}; with reading and writing "
        f"{ms(med('ours_all_s'))} ms; whole process {ms(med('ours_whole_s'))} ms), Freestyle {ms(med('fs_s'))} ms per image (Cycles alone "
        f"{ms(med('cycles_s'))} ms; whole process {ms(med('fs_whole_s', whole))} ms over {len(whole)} runs); "
        f"median ratio {ratio:.1f} (goal >= {GOAL_RATIO:.0f}: {'met' if ratio >= GOAL_RATIO else 'NOT met'}); "
        f"whole process against whole process: {med('fs_whole_s', whole) / med('ours_whole_s', whole):.0f}x.** "
        f"Agreement: median {med('prec'):.2f} of our line pixels lie on Freestyle's lines, {med('rec'):.2f} of "
        "Freestyle's on ours.",
        f"Our CPU time per drawing (user + sys of the --repeat run / {REPEAT_OURS}, one process start included): "
        f"median {ms(med('ours_cpu_per'))} ms. Load average before / after: {b['load_before']} / {b['load_after']}.",
    ]
    return L


# --- c. contact sheet ------------------------------------------------------------------


def font(size):
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1
        return ImageFont.load_default()


def contact_sheet(b, path):
    """Rows: objects; columns: ours, Freestyle, overlay (ours red, Freestyle blue, both black)."""
    sel = [j for j in b["jobs"] if j["view"] == CAMERA_VIEWS[0] and j["object"] in SHEET_OBJECTS]
    sel.sort(key=lambda j: SHEET_OBJECTS.index(j["object"]))
    s, pad, head, left = 2, 6, 22, 112
    cell = 128 * s
    cols = ["ours (rdsr-npr draw)", "Blender Freestyle", "overlay"]
    W = left + len(cols) * (cell + pad) + pad
    H = head + len(sel) * (cell + pad) + pad
    sheet = Image.new("RGB", (W, H), (200, 200, 200))
    dr = ImageDraw.Draw(sheet)
    f = font(13)
    for k, c in enumerate(cols):
        dr.text((left + k * (cell + pad) + pad, 4), c, fill=(0, 0, 0), font=f)
    for r, j in enumerate(sel):
        y = head + r * (cell + pad) + pad
        o, fs = lines_of(j["ours_png"], False), lines_of(j["fs_png"], True)
        dr.text((6, y + 4), j["object"], fill=(0, 0, 0), font=f)
        dr.text((6, y + 22), f"view {j['view']}", fill=(0, 0, 0), font=f)
        dr.text((6, y + 40), f"ours {j['ours_px']} px", fill=(0, 0, 0), font=f)
        dr.text((6, y + 58), f"FS {j['fs_px']} px", fill=(0, 0, 0), font=f)
        imgs = []
        for m in (o, fs):
            a = np.full((128, 128, 3), 255, np.uint8)
            a[m] = 0
            imgs.append(a)
        ov = np.full((128, 128, 3), 255, np.uint8)
        ov[o & ~fs] = (220, 0, 0)
        ov[fs & ~o] = (0, 0, 220)
        ov[o & fs] = (0, 0, 0)
        imgs.append(ov)
        for k, a in enumerate(imgs):
            im = Image.fromarray(a).resize((cell, cell), Image.NEAREST)
            sheet.paste(im, (left + k * (cell + pad) + pad, y))
    path.parent.mkdir(parents=True, exist_ok=True)
    sheet.save(path)
    return sel


def report_sheet(sel):
    return [f"![ours beside Freestyle]({SHEET.name})", "",
            f"`{SHEET.name}`: {', '.join(j['object'] for j in sel)} (view {CAMERA_VIEWS[0]}); columns: ours, "
            "Freestyle, overlay (red: ours only, blue: Freestyle only, black: both), at 2x."]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--skip-full", action="store_true", help="skip section a (full collection)")
    ap.add_argument("--full-cap", type=float, default=float(os.environ.get("RDSR_BENCH_FULL_CAP", 1800)),
                    help="stop the full run after this many seconds and extrapolate (0: no cap)")
    ap.add_argument("--no-install", action="store_true", help="never apt-get install blender")
    ap.add_argument("--objects", nargs="+", metavar="ID",
                    help="section b only on these psb-sample objects (e.g. human-9; default: all 19)")
    args = ap.parse_args()
    for p in (PSB_SAMPLE, PSB_ZIP):
        if not p.exists():
            sys.exit(f"npr_bench: {p} not found; set RDSR_SHARED to the shared folder")
    blender = ensure_blender(not args.no_install)
    work = Path(tempfile.mkdtemp(prefix="rdsr-npr-bench-"))
    logdir = work / "logs"
    logdir.mkdir()
    try:
        bins, cfg = copy_inputs(work)
        info = machine(bins, cfg, blender)
        sections = []
        per_image = None
        # b first: its figures are short, so a long or failing a does not cost them.
        try:
            per_image = bench_per_image(bins, cfg, blender, work, logdir, args.objects)
            body_b = report_per_image(per_image)
        except Exception:
            log("b FAILED")
            traceback.print_exc()
            body_b = failed_section()
        if per_image:
            try:
                body_c = report_sheet(contact_sheet(per_image, SHEET))
            except Exception:
                traceback.print_exc()
                body_c = failed_section()
        else:
            body_c = ["Not made: section b failed."]
        if args.skip_full:
            body_a = ["Skipped (`--skip-full`)."]
        else:
            try:
                body_a = report_full(bench_full(bins, cfg, work, logdir, args.full_cap))
            except Exception:
                log("a FAILED")
                traceback.print_exc()
                body_a = failed_section()
        sections = [("a. Full Princeton collection: the sketch stage", body_a),
                    ("b. Per-image time: ours against Blender Freestyle", body_b),
                    ("c. Contact sheet", body_c)]
        info["load average at end (1, 5, 15 min)"] = load()
        write_report(RESULTS, "NPR benchmark", "tests/bench/npr_bench.py", info, sections)
        log(f"wrote {RESULTS}")
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
