"""What the benchmark scripts share: running a timed command and reading
the machine's load."""

import os
import shutil
import subprocess
import sys
import time
import traceback
from pathlib import Path

TIME = Path("/usr/bin/time")


def load():
    """The 1, 5 and 15 minute load averages, as text."""
    return "%.2f %.2f %.2f" % os.getloadavg()


def timed(cmd, logfile, cwd, env=None):
    """Runs cmd (stdout and stderr to logfile); returns a dict: wall, user,
    sys and cpu (= user + sys) in seconds, rss (max resident set, MiB) and rc.
    CPU time and max RSS are the child's, including the descendants it waited
    for (make's jobs), from GNU time; without /usr/bin/time they come from
    os.wait4, whose max RSS also counts this Python process, which the child
    was forked from (an upper bound)."""
    cmd = [str(c) for c in cmd]
    tfile = Path(str(logfile) + ".time")
    if TIME.is_file():
        cmd = [str(TIME), "-o", str(tfile), "-f", "%M %U %S"] + cmd
    with open(logfile, "w") as fh:
        t = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=cwd, env=env)
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t
    p.returncode = rc = os.waitstatus_to_exitcode(status)  # already reaped: keep Popen from waiting again
    r = {"wall": wall, "user": ru.ru_utime, "sys": ru.ru_stime, "rss": ru.ru_maxrss / 1024.0, "rc": rc}
    if TIME.is_file():
        # GNU time writes "Command exited with non-zero status N" before the format when rc != 0.
        m, u, s = tfile.read_text().split()[-3:]
        r.update(user=float(u), sys=float(s), rss=int(m) / 1024.0)
    r["cpu"] = r["user"] + r["sys"]
    return r


def tail(path, n=15):
    """The last n lines of a log file."""
    return "\n".join(Path(path).read_text(errors="replace").splitlines()[-n:])


def git_revision(root):
    """Short HEAD revision, with `-dirty (N paths changed)` when the tree has changes."""
    try:
        rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.strip()
        return rev + (f"-dirty ({len(dirty.splitlines())} paths changed)" if dirty else "")
    except (OSError, subprocess.CalledProcessError) as e:
        return f"unknown ({e})"


def cpu_and_memory():
    """The CPU model and total memory of this machine, as text."""
    cpu = "unknown"
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            cpu = line.split(":", 1)[1].strip()
            break
    mem = "unknown"
    for line in Path("/proc/meminfo").read_text().splitlines():
        if line.startswith("MemTotal"):
            mem = f"{int(line.split()[1]) / 1024 / 1024:.1f} GiB"
    return cpu, mem


def prepare(bins, collection, out, logdir, name, cwd):
    """`rdsr-prep run` + `rdsr-views run` of a collection into out (the stages before the one a
    benchmark times); returns their timings, raises with the log's tail when one fails."""
    t = {}
    for stage, args in [("prep", ["run", "--collection", collection, "--out", out, "--quiet"]),
                        ("views", ["run", "--out", out, "--quiet"])]:
        r = timed([bins / f"rdsr-{stage}", *args], logdir / f"{name}-{stage}.log", cwd=cwd)
        if r["rc"] != 0:
            raise RuntimeError(f"rdsr-{stage} exited {r['rc']}:\n{tail(logdir / f'{name}-{stage}.log')}")
        t[stage] = r
    return t


def failed_section():
    """The body of a report section whose benchmark raised: the traceback, in a code block."""
    return ["**FAILED:**", "", "```", traceback.format_exc().strip(), "```"]


def write_report(path, title, script, info, sections):
    """Writes a benchmark report: the title, where it comes from, the `info` list and the sections
    `(heading, lines)`; load averages are the caller's to put into `info`."""
    L = [f"# {title}", "",
         f"Written by `{script}` (`make bench`); timings are wall-clock on a shared "
         "machine: compare reports from the same machine only, and mind the load averages.", ""]
    L += [f"* {k}: {v}" for k, v in info.items()]
    for heading, body in sections:
        L += ["", f"## {heading}", "", *body]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(L) + "\n")


def copy_bins(bin_dir, names, work, who):
    """Copies the release binaries `names` from bin_dir into work/bin, so that a rebuild during
    the run cannot change them; exits with a message naming the missing ones."""
    missing = [b for b in names if not (bin_dir / b).is_file()]
    if missing:
        sys.exit(f"{who}: {', '.join(str(bin_dir / b) for b in missing)} not found; build them with `make bins`")
    d = work / "bin"
    d.mkdir()
    for b in names:
        shutil.copy2(bin_dir / b, d / b)
    return d


def cpu_model():
    """The CPU's model name from /proc/cpuinfo ("?" where it has none)."""
    try:
        return next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    except OSError:
        return "?"


def eval_rows(work, folder):
    """The rows of `rdsr-eval`'s samples.csv in WORK/eval/FOLDER (None when absent)."""
    import csv
    p = f"{work}/eval/{folder}/samples.csv"
    return list(csv.DictReader(open(p))) if os.path.exists(p) else None


def mean(rows, key):
    """The mean of a samples.csv column over the rows where it is a number."""
    import statistics
    v = [float(r[key]) for r in rows if r[key] not in ("", "NaN", "nan")]
    return statistics.fmean(v) if v else float("nan")


#: The head of the tables of the four-legs scripts (the cells of `metrics_cells`).
METRICS_HEAD = "depth error | mask IoU | normal distance, deg | Chamfer-L2 | F@1% | F@2% | six-view IoU"


def metrics_cells(rows):
    """The means of `METRICS_HEAD`'s columns as Markdown table cells."""
    return (f"{mean(rows, 'depth_error'):.4f} | {mean(rows, 'mask_iou'):.3f} | {mean(rows, 'normal_distance_deg'):.1f} "
            f"| {mean(rows, 'chamfer_l2'):.4f} | {mean(rows, 'fscore_0.01'):.3f} | {mean(rows, 'fscore_0.02'):.3f} "
            f"| {mean(rows, 'iou_mean'):.3f}")
