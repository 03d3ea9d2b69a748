"""Bounded load test of `rdsr-infer serve` on loopback (`make bench-serve`):
N requests from C clients (each waits for its answer before sending the
next), with the inflation and with the shipped CPU-preset model. Reports
p50/p95/p99 latency, throughput, the status counts (only 200 and the
intended 503s are allowed) and the server's RSS before and after; writes
tests/bench/results/serve.md.

    python3 tests/bench/serve_load.py [--requests 300] [--clients 8]
"""

import argparse
import http.client
import io
import re
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
from benchlib import cpu_model  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "rdsr-infer"
DATA = ROOT / "infer" / "tests" / "data"


def drawings():
    """The test sketches as a user draws them: dark on white, 256x256 PNG."""
    out = []
    for p in sorted(DATA.glob("*.sketch.png")):
        im = Image.open(p).convert("L").resize((256, 256), Image.NEAREST)
        im = Image.eval(im, lambda v: 255 - v)
        buf = io.BytesIO()
        im.save(buf, "PNG")
        out.append((p.name, buf.getvalue()))
    return out


def rss_kib(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def start(args):
    p = subprocess.Popen([str(BIN), "serve", "--addr", "127.0.0.1:0", "--quiet", *args],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    m = re.search(r"listening on http://([^/]+)/", p.stdout.readline())
    if not m:
        p.kill()
        raise SystemExit(f"the server did not start: {p.stderr.read()}")
    host, port = m.group(1).rsplit(":", 1)
    return p, host, int(port)


def post(host, port, body):
    c = http.client.HTTPConnection(host, port, timeout=300)
    t = time.perf_counter()
    c.request("POST", "/api/reconstruct?format=obj", body=body, headers={"Content-Type": "image/png"})
    r = c.getresponse()
    r.read()
    c.close()
    return r.status, time.perf_counter() - t


def load(host, port, sketches, n, clients):
    """n requests from `clients` threads; returns [(status, seconds)] and the wall time."""
    results, lock, next_i = [], threading.Lock(), [0]

    def client():
        while True:
            with lock:
                i = next_i[0]
                if i >= n:
                    return
                next_i[0] += 1
            status, dt = post(host, port, sketches[i % len(sketches)][1])
            with lock:
                results.append((status, dt))

    t = time.perf_counter()
    threads = [threading.Thread(target=client) for _ in range(clients)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    return results, time.perf_counter() - t


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q / 100 * (len(xs) - 1))))]


def run(name, args, sketches, n, clients, warmup):
    p, host, port = start(args)
    try:
        rss0 = rss_kib(p.pid)
        load(host, port, sketches, warmup, clients)
        rss1 = rss_kib(p.pid)
        res, wall = load(host, port, sketches, n, clients)
        rss2 = rss_kib(p.pid)
    finally:
        p.kill()
        p.wait()
    ok = [dt for s, dt in res if s == 200]
    codes = {}
    for s, _ in res:
        codes[s] = codes.get(s, 0) + 1
    errors = sum(v for k, v in codes.items() if k not in (200, 503))
    row = dict(name=name, n=len(res), codes=codes, errors=errors, wall=wall, thr=len(ok) / wall,
               p50=pct(ok, 50), p95=pct(ok, 95), p99=pct(ok, 99), mean=statistics.mean(ok),
               rss0=rss0, rss1=rss1, rss2=rss2)
    print(f"{name}: {row['n']} requests {codes} in {wall:.1f} s ({row['thr']:.2f}/s), "
          f"p50 {row['p50'] * 1e3:.0f} ms p95 {row['p95'] * 1e3:.0f} ms p99 {row['p99'] * 1e3:.0f} ms, "
          f"RSS {rss0 / 1024:.0f} -> {rss1 / 1024:.0f} -> {rss2 / 1024:.0f} MiB", flush=True)
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--requests", type=int, default=300)
    ap.add_argument("--clients", type=int, default=8)
    ap.add_argument("--warmup", type=int, default=24)
    ap.add_argument("--out", default=str(ROOT / "tests" / "bench" / "results" / "serve.md"))
    a = ap.parse_args()
    sketches = drawings()
    rows = [
        run("inflate", ["--method", "inflate"], sketches, a.requests, a.clients, a.warmup),
        run("models/fourleg-cpu (refine 80)", ["--model", str(ROOT / "models" / "fourleg-cpu")], sketches,
            a.requests, a.clients, a.warmup),
    ]
    lines = [
        "# `rdsr-infer serve` under load (`make bench-serve`)",
        "",
        f"{a.requests} requests (`POST /api/reconstruct?format=obj`, the {len(sketches)} drawings of "
        f"`infer/tests/data` as 256x256 dark-on-white PNGs, in turn) from {a.clients} clients on loopback, each "
        "sending its next request when its answer has come; the server with its defaults (workers = cores, "
        f"queue 8), after {a.warmup} warm-up requests. Machine: {cpu_model()}, "
        f"{len(__import__('os').sched_getaffinity(0))} cores; `tests/bench/serve_load.py`.",
        "",
        "| server | requests | statuses | errors | wall (s) | throughput (/s) | p50 (ms) | p95 (ms) | p99 (ms) "
        "| RSS start / after warm-up / after (MiB) |",
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        codes = ", ".join(f"{k}: {v}" for k, v in sorted(r["codes"].items()))
        lines.append(f"| {r['name']} | {r['n']} | {codes} | {r['errors']} | {r['wall']:.1f} | {r['thr']:.2f} | "
                     f"{r['p50'] * 1e3:.0f} | {r['p95'] * 1e3:.0f} | {r['p99'] * 1e3:.0f} | "
                     f"{r['rss0'] / 1024:.0f} / {r['rss1'] / 1024:.0f} / {r['rss2'] / 1024:.0f} |")
    lines += [
        "",
        "Latency is the client's, from sending the request to the last byte of the mesh; with more clients than "
        "workers it includes the wait in the queue (about clients / workers reconstructions). The RSS after the "
        "load against the RSS after the warm-up shows whether the server keeps memory per request (it keeps the "
        "last 16 results for `GET /api/result/{id}`, filled during the warm-up).",
    ]
    Path(a.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {a.out}")
    if any(r["errors"] for r in rows):
        raise SystemExit("errors other than 503")


if __name__ == "__main__":
    main()
