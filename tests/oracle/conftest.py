"""Shared helpers of the Python oracle tests: paths, mesh readers and a
runner for the rdsr binaries (built by `make test` in target/release)."""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
# The binaries: target/release (make test builds them); RDSR_BIN_DIR points
# elsewhere, e.g. at a separate cargo target folder.
BIN = Path(os.environ.get("RDSR_BIN_DIR", ROOT / "target" / "release"))
SHARED = Path(os.environ.get("RDSR_SHARED", ROOT.parent / "shared"))
PSB_ZIP = SHARED / "data" / "MeshsegBenchmark-1.0.zip"
PSB_SAMPLE = SHARED / "data" / "psb-sample"


# RDSR_REQUIRE_ALL=1 (.ci/run sets it where ../shared exists): every skip,
# whatever its reason (data, a library, the browser), is reported as a
# failure, so that CI never passes a check it did not run.
REQUIRE_ALL = os.environ.get("RDSR_REQUIRE_ALL") == "1"


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_ALL and report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"RDSR_REQUIRE_ALL=1, but this test would be skipped: {reason}"


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """The same for a module skipped whole at import (pytest.skip(allow_module_level=True))."""
    outcome = yield
    report = outcome.get_result()
    if REQUIRE_ALL and report.skipped:
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.outcome = "failed"
        report.longrepr = f"RDSR_REQUIRE_ALL=1, but {collector.nodeid} would be skipped: {reason}"


def need(path: Path):
    if not path.exists():
        pytest.skip(f"{path} not found (set RDSR_SHARED)")


def run(*args, check=True, **kw):
    """Runs a binary of target/release; returns the CompletedProcess."""
    cmd = [str(BIN / args[0]), *map(str, args[1:])]
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    if check and p.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} exited {p.returncode}\n{p.stdout}\n{p.stderr}")
    return p


def read_off(path_or_bytes):
    """Independent OFF reader (triangles and polygons, fan-triangulated)."""
    if isinstance(path_or_bytes, (str, Path)):
        text = Path(path_or_bytes).read_text()
    else:
        text = path_or_bytes.decode()
    toks = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            toks.append(line.split())
    head = toks[0]
    assert head[0].startswith("OFF")
    rest = head[0][3:]
    counts = ([rest] if rest else []) + head[1:]
    i = 1
    while len(counts) < 3:
        counts += toks[i]
        i += 1
    nv, nf = int(counts[0]), int(counts[1])
    v = np.array([[float(x) for x in t[:3]] for t in toks[i : i + nv]], dtype=np.float64)
    faces = []
    for t in toks[i + nv : i + nv + nf]:
        n = int(t[0])
        idx = [int(x) for x in t[1 : 1 + n]]
        for k in range(1, n - 1):
            faces.append([idx[0], idx[k], idx[k + 1]])
    return v, np.array(faces, dtype=np.int64)


def read_ply(path):
    """Independent reader for our binary little-endian PLY levels:
    float x y z [nx ny nz], list uchar int vertex_indices."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert header[1] == "format binary_little_endian 1.0", header[1]
    nv = nf = 0
    props = []
    for line in header:
        t = line.split()
        if t[:2] == ["element", "vertex"]:
            nv = int(t[2])
        elif t[:2] == ["element", "face"]:
            nf = int(t[2])
        elif t[0] == "property" and t[1] == "float":
            props.append(t[2])
    vert = np.frombuffer(data, dtype="<f4", count=nv * len(props), offset=end).reshape(nv, len(props))
    off = end + nv * len(props) * 4
    rec = np.frombuffer(data, dtype=np.dtype([("n", "u1"), ("i", "<i4", 3)]), count=nf, offset=off)
    assert (rec["n"] == 3).all()
    v = vert[:, :3].astype(np.float64)
    n = vert[:, 3:6].astype(np.float64) if len(props) >= 6 else None
    return v, rec["i"].astype(np.int64), n


def face_areas_normals(v, f):
    c = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    a = 0.5 * np.linalg.norm(c, axis=1)
    n = c / np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-300)
    return a, n


def load_json(p):
    return json.loads(Path(p).read_text())


@pytest.fixture(scope="session")
def psb_sample_out(tmp_path_factory):
    """prep + views of the psb-sample collection (one mesh per category)."""
    need(PSB_SAMPLE)
    out = tmp_path_factory.mktemp("psb-sample")
    run("rdsr-prep", "run", "--collection", PSB_SAMPLE, "--out", out, "--quiet")
    run("rdsr-views", "run", "--out", out, "--quiet")
    return out


@pytest.fixture(scope="module")
def variant():
    """The Mitsuba variant of the Mitsuba oracles (the first that works here), or a skip."""
    import mitsuba_render

    try:
        return mitsuba_render.set_variant()
    except RuntimeError as e:
        pytest.skip(str(e))


def write_obj(path, v, f):
    """OBJ with coordinates rounded to f32 and printed exactly (repr), so the
    binary and numpy see the same numbers whether the reader is f32 or f64."""
    with open(path, "w") as out:
        for p in np.asarray(v, dtype=np.float32).astype(np.float64):
            out.write(f"v {float(p[0])!r} {float(p[1])!r} {float(p[2])!r}\n")
        for t in f:
            out.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")
    return np.asarray(v, dtype=np.float32).astype(np.float64)


def read_obj(path):
    """Plain reader (v and f lines), independent of trimesh's."""
    v, f = [], []
    for line in Path(path).read_text().splitlines():
        t = line.split()
        if t and t[0] == "v":
            v.append([float(x) for x in t[1:4]])
        elif t and t[0] == "f":
            assert len(t) == 4, f"non-triangle face in {path}: {line}"
            f.append([int(x.split("/")[0]) - 1 for x in t[1:4]])
    return np.array(v, dtype=np.float64), np.array(f, dtype=np.int64)
