"""Python's `webdataset` package reads our shards as they are: every sample
comes back under one key with all its members, the images decode to the
expected shapes and dtypes, the JSON parses, and the sample counts match
the manifest."""

import io
import json

import numpy as np
import pytest
import webdataset as wds
from PIL import Image

from conftest import ROOT, load_json, run

EXAMPLE = ROOT / "data" / "example"
MEMBERS = ["depth.png", "json", "mask.png", "normal.png"] + [f"sil{k}.png" for k in range(6)] + ["sketch.png"]


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    out = tmp_path_factory.mktemp("wds")
    col = out / "col"
    for cat, name in [("blob", "pitted"), ("star", "gear"), ("vase", "urn")]:
        (col / cat).mkdir(parents=True)
        (col / cat / f"{name}.off").write_bytes((EXAMPLE / cat / f"{name}.off").read_bytes())
    run("rdsr-prep", "run", "--collection", col, "--out", out, "--quiet")
    run("rdsr-views", "run", "--out", out, "--quiet")
    run("rdsr-npr", "run", "--out", out, "--quiet")
    run("rdsr-render", "run", "--out", out, "--quiet")
    run("rdsr-render", "manifest", "--out", out)
    return out / "shards"


def decode(data: bytes):
    return np.asarray(Image.open(io.BytesIO(data)))


def test_webdataset_reads_every_sample(shards):
    manifest = load_json(shards / "manifest.json")
    assert len(manifest["shards"]) == 3
    for entry in manifest["shards"]:
        urls = str(shards / entry["path"])
        keys = []
        for sample in wds.WebDataset(urls, shardshuffle=False):
            keys.append(sample["__key__"])
            assert all(m in sample for m in MEMBERS), sample.keys()
            meta = json.loads(sample["json"])
            assert meta["key"] == sample["__key__"] and meta["object"] == entry["object"]
            depth = decode(sample["depth.png"])
            assert depth.shape == (128, 128) and depth.dtype in (np.uint16, np.int32), depth.dtype
            normal = decode(sample["normal.png"])
            assert normal.shape == (128, 128, 3) and normal.dtype == np.uint8
            for m in ["mask.png", "sketch.png"] + [f"sil{k}.png" for k in range(6)]:
                img = decode(sample[m])
                assert img.shape == (128, 128) and img.dtype == np.uint8
                assert set(np.unique(img)) <= {0, 255}
            mask = decode(sample["mask.png"]) > 0
            assert ((depth > 0) == mask).all()
            assert ((normal.sum(axis=2) > 0) == mask).all()
            assert meta["has_sketch"] and (decode(sample["sketch.png"]) > 0).any()
        assert len(keys) == len(set(keys)) == entry["samples"] == 108
        assert keys[0] == f"{entry['object']}_l0_v00" and keys[-1] == f"{entry['object']}_l2_v35"
    assert sum(manifest["samples"].values()) == 3 * 108


def test_sample_json_reproduces_the_camera(shards):
    """The JSON alone gives the camera: the recorded matrices agree with
    position/target/up/fov (the full image reproduction is the Mitsuba test)."""
    entry = load_json(shards / "manifest.json")["shards"][0]
    sample = next(iter(wds.WebDataset(str(shards / entry["path"]), shardshuffle=False)))
    meta = json.loads(sample["json"])
    cam = meta["front"]
    w2c = np.array(cam["world_to_camera"])
    eye = np.array(cam["position"])
    assert np.allclose(w2c @ np.append(eye, 1), [0, 0, 0, 1])
    assert np.allclose((w2c @ np.array([0, 0, 0, 1.0]))[:3], [0, 0, -np.linalg.norm(eye)])
    assert meta["level_mesh"].endswith("level0.ply") and len(meta["level_sha256"]) == 64
    assert meta["object_scale"] in (0.8, 1.0, 1.2)
    assert len(meta["silhouettes"]) == 6
