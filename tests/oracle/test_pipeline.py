"""The stages as a user runs them: byte-identical outputs across runs and
thread counts, bad meshes reported while the rest completes (through
make, as the README says), resuming, and cluster sharding."""

import shutil
import subprocess
from pathlib import Path

from conftest import ROOT, load_json, run

EXAMPLE = ROOT / "data" / "example"


def tree(out: Path):
    """Every output file's bytes, without the summaries (they hold timings)."""
    files = {}
    for p in sorted(out.rglob("*")):
        if p.is_file() and "summary" not in p.parts:
            files[str(p.relative_to(out))] = p.read_bytes()
    return files


def summary_without_timings(out: Path, stage: str):
    s = load_json(out / "summary" / f"{stage}.json")
    s.pop("timings")
    return s


def stages(out: Path, threads: int, collection=EXAMPLE):
    run("rdsr-prep", "run", "--collection", collection, "--out", out, "--threads", threads, "--quiet", "--force")
    run("rdsr-views", "run", "--out", out, "--threads", threads, "--quiet")


def test_byte_identical_across_runs_and_threads(tmp_path):
    outs = [tmp_path / n for n in ("a1", "b1", "c2")]
    for out, threads in zip(outs, (1, 1, 2)):
        stages(out, threads)
    ref = tree(outs[0])
    assert len([k for k in ref if k.endswith("level2.ply")]) == 15
    assert len([k for k in ref if k.startswith("views/")]) == 15
    for out in outs[1:]:
        assert tree(out) == ref, out
        for stage in ("prep", "views"):
            assert summary_without_timings(out, stage) == summary_without_timings(outs[0], stage)


BAD = {
    "bad/truncated.off": b"OFF\n4 2 0\n0 0 0\n1 0 0\n",
    "bad/nan.off": b"OFF\n3 1 0\n0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n",
    "bad/index.off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n",
    "bad/smallface.off": b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n",
    "bad/empty.obj": b"# nothing here\n",
    "bad/text.ply": b"this is not a mesh\n",
    "bad/huge.off": b"OFF 2147483648 1 0\n",
}


def mixed_collection(root: Path):
    for cat in ("blob", "vase"):
        (root / cat).mkdir(parents=True)
        for f in sorted((EXAMPLE / cat).iterdir())[:2]:
            shutil.copy(f, root / cat / f.name)
    for rel, data in BAD.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_bytes(data)


def make(*args, **kw):
    return subprocess.run(["make", "--no-print-directory", *args], cwd=ROOT, capture_output=True, text=True, **kw)


def test_bad_meshes_reported_and_the_rest_completed_through_make(tmp_path):
    col, out = tmp_path / "col", tmp_path / "out"
    mixed_collection(col)
    p = make("-j2", "views", f"COLLECTION={col}", f"OUT={out}")
    assert p.returncode != 0, p.stdout + p.stderr
    text = p.stdout + p.stderr
    s = load_json(out / "summary" / "prep.json")
    assert s["done"] == 4 and s["objects"] == 4 + len(BAD)
    failed = {f["source"]: f["error"] for f in s["failed"]}
    assert set(failed) == set(BAD), failed
    for src, err in failed.items():
        assert src in text, src  # named on the terminal
        assert src in err or "bad" in err, (src, err)  # the error names the file
    assert "truncated file" in failed["bad/truncated.off"]
    assert "non-finite" in failed["bad/nan.off"]
    assert "out of range" in failed["bad/index.off"]
    assert "at least 3" in failed["bad/smallface.off"]
    assert "empty mesh" in failed["bad/empty.obj"]
    assert "truncated" in failed["bad/huge.off"]
    for o in load_json(out / "objects.json")["objects"]:
        ok = not o["path"].startswith("bad/")
        assert (out / "prep" / o["object"] / "meta.json").is_file() == ok
        assert (out / "views" / f"{o['object']}.json").is_file() == ok
    # No temporary files are left anywhere.
    assert not [p for p in out.rglob(".*tmp*")]
    # KEEP_GOING=1 reports the same and exits 0.
    p = make("views", f"COLLECTION={col}", f"OUT={out}", "KEEP_GOING=1")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "bad/nan.off" in p.stdout + p.stderr


def done(p, stage):
    """Objects a run reported as processed by `stage` (its `<stage> <id>: ok` lines)."""
    return [l.split()[1].rstrip(":") for l in p.stdout.splitlines() if l.startswith(stage + " ") and ": ok" in l]


def test_make_resumes_and_redoes_only_changed_meshes(tmp_path):
    col, out = tmp_path / "col", tmp_path / "out"
    for cat in ("blob", "star"):
        shutil.copytree(EXAMPLE / cat, col / cat)
    assert make("-j2", "views", f"COLLECTION={col}", f"OUT={out}").returncode == 0
    # An interrupted run: one object's outputs are missing.
    shutil.rmtree(out / "prep" / "star-gear")
    (out / "views" / "star-gear.json").unlink()
    p = make("views", f"COLLECTION={col}", f"OUT={out}")
    assert p.returncode == 0, p.stderr
    assert done(p, "prep") == ["star-gear"] and done(p, "views") == ["star-gear"], p.stdout
    # A changed mesh redoes that mesh only.
    f = col / "blob" / "lumpy.off"
    f.write_text(f.read_text().replace("OFF\n", "OFF\n# edited\n", 1))
    p = make("views", f"COLLECTION={col}", f"OUT={out}")
    assert done(p, "prep") == ["blob-lumpy"] and done(p, "views") == ["blob-lumpy"], p.stdout


def test_shards_partition_the_collection(tmp_path):
    out = tmp_path / "out"
    run("rdsr-prep", "list", "--collection", EXAMPLE, "--out", out)
    seen = []
    for k in range(3):
        p = run("rdsr-prep", "run", "--collection", EXAMPLE, "--out", out, "--shard-index", k, "--num-shards", 3,
                "--quiet", "--no-summary")
        seen += [line.split()[1].rstrip(":") for line in p.stdout.splitlines() if line.startswith("prep ")]
    assert sorted(seen) == sorted(o["object"] for o in load_json(out / "objects.json")["objects"])
    p = run("rdsr-prep", "summary", "--out", out)
    assert load_json(out / "summary" / "prep.json")["done"] == 15


def test_bad_arguments_exit_nonzero_with_a_message(tmp_path):
    p = run("rdsr-prep", "run", "--collection", tmp_path / "missing", "--out", tmp_path, check=False)
    assert p.returncode != 0 and "missing" in p.stderr and "not found" in p.stderr
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[split]\nseed = 1\n")
    p = run("rdsr-prep", "run", "--collection", EXAMPLE, "--out", tmp_path / "o", "--config", cfg, check=False)
    assert p.returncode != 0 and "bad.toml" in p.stderr
