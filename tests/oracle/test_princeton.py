"""The whole Princeton benchmark from its zip: every mesh loads, 20 per
category, 16/2/2 per split, and the topology statistics of the summary
agree with an independent count (numpy + scipy) over the raw files."""

import zipfile
from collections import Counter

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from conftest import PSB_ZIP, load_json, need, read_off, run

CATEGORIES = ["human", "cup", "glasses", "airplane", "ant", "chair", "octopus", "table", "teddy", "hand",
              "plier", "fish", "bird", "spring", "armadillo", "bust", "mech", "bearing", "vase", "fourleg"]


def fast_off(data: bytes):
    """OFF of triangles only, parsed with numpy (falls back to read_off)."""
    toks = data.split()
    if toks[0] != b"OFF":
        return read_off(data)
    nv, nf = int(toks[1]), int(toks[2])
    v = np.array(toks[4 : 4 + 3 * nv], dtype=np.float64).reshape(nv, 3)
    f = np.array(toks[4 + 3 * nv : 4 + 3 * nv + 4 * nf], dtype=np.int64).reshape(nf, 4)
    if not (f[:, 0] == 3).all():
        return read_off(data)
    return v, f[:, 1:]


def topology(v, f):
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    nv = len(v)
    # Each undirected edge as one integer (a 1-D unique is ~20x faster than axis=0).
    keys, counts = np.unique(e[:, 0] * nv + e[:, 1], return_counts=True)
    uniq = np.stack([keys // nv, keys % nv], axis=1)
    g = coo_matrix((np.ones(len(uniq)), (uniq[:, 0], uniq[:, 1])), shape=(nv, nv))
    used = np.zeros(nv, bool)
    used[f.ravel()] = True
    ncomp, labels = connected_components(g, directed=False)
    comps = len(np.unique(labels[used]))
    chi = nv - len(uniq) + len(f)
    closed = bool((counts == 2).all())
    manifold = bool((counts <= 2).all())
    genus = (2 * comps - chi) // 2 if closed and manifold else None
    return dict(closed=closed, manifold=manifold, components=comps, genus=genus)


@pytest.fixture(scope="module")
def psb_out(tmp_path_factory):
    need(PSB_ZIP)
    out = tmp_path_factory.mktemp("psb")
    run("rdsr-prep", "run", "--collection", PSB_ZIP, "--out", out, "--quiet")
    run("rdsr-views", "run", "--out", out, "--quiet")
    return out


def test_all_380_load_and_split(psb_out):
    s = load_json(psb_out / "summary" / "prep.json")
    assert s["done"] == 380 and s["objects"] == 380 and s["failed"] == []
    assert set(s["per_category"]) == set(CATEGORIES) - {"spring"}
    for cat, splits in s["per_category"].items():
        assert splits == {"train": 16, "val": 2, "test": 2}, (cat, splits)
    v = load_json(psb_out / "summary" / "views.json")
    assert v["done"] == 380 and v["failed"] == []
    ids = {o["object"] for o in load_json(psb_out / "objects.json")["objects"]}
    assert "fourleg-0381" in ids and "human-0001" in ids and len(ids) == 380


def test_topology_statistics_match_independent_count(psb_out):
    z = zipfile.ZipFile(PSB_ZIP)
    names = [n for n in z.namelist() if n.endswith(".off")]
    assert len(names) == 380
    ref = {}
    for n in names:
        i = int(n.rsplit("/", 1)[1][:-4])
        ref[f"{CATEGORIES[(i - 1) // 20]}-{i:04d}"] = topology(*fast_off(z.read(n)))
    genus = Counter("undefined" if t["genus"] is None else str(t["genus"]) for t in ref.values())
    stats = load_json(psb_out / "summary" / "prep.json")["stats"]["source"]
    assert stats["closed"] == sum(t["closed"] for t in ref.values()) == 380
    assert stats["open"] == 0
    assert stats["non_manifold"] == sum(not t["manifold"] for t in ref.values())
    assert stats["multiple_components"] == sum(t["components"] > 1 for t in ref.values())
    assert stats["genus"] == dict(genus)
    assert genus["0"] == 380 - 59  # DESIGN.md: 59 of the 380 are not genus 0
    # Per object, too.
    for obj, t in ref.items():
        m = load_json(psb_out / "prep" / obj / "meta.json")["source_topology"]
        assert (m["closed"], m["components"], m["genus"]) == (t["closed"], t["components"], t["genus"]), obj


def test_every_object_has_36_views(psb_out):
    for o in load_json(psb_out / "objects.json")["objects"]:
        v = load_json(psb_out / "views" / f"{o['object']}.json")
        assert len(v["views"]) == 36 and len(v["viewpoints"]) == 3
        assert all(len(x["silhouettes"]) == 6 for x in v["views"])


def test_fetch_verification(tmp_path):
    """data/verify_psb.py (used by `make fetch-psb`) accepts the benchmark and
    rejects an archive with a changed mesh."""
    import subprocess
    import sys

    from conftest import ROOT

    need(PSB_ZIP)
    manifest = ROOT / "data" / "psb-meshes.sha256"
    ok = subprocess.run([sys.executable, ROOT / "data" / "verify_psb.py", PSB_ZIP, manifest], capture_output=True, text=True)
    assert ok.returncode == 0 and "all 380 meshes verified" in ok.stdout, ok.stderr
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(PSB_ZIP) as src, zipfile.ZipFile(bad, "w") as dst:
        for n in src.namelist()[:12]:
            data = src.read(n)
            dst.writestr(n, data + b"\n" if n.endswith("/7.off") else data)
    p = subprocess.run([sys.executable, ROOT / "data" / "verify_psb.py", bad, manifest], capture_output=True, text=True)
    assert p.returncode == 1
    assert "/off/7.off: sha256 differs" in p.stderr and "/off/1.off:" not in p.stderr
    assert "missing" in p.stderr
