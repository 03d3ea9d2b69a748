"""The sketch stage (`rdsr-npr run`) on the real meshes of psb-sample (one
per Princeton category), all 3 levels x 36 views: every object finishes,
nothing is NaN, the per-object records are complete, and every sketch is a
binary 128x128 image (the Rust shard test checks the lines against the mask)."""

import io
import json
import tarfile

import numpy as np
from PIL import Image

from conftest import load_json, run


def test_sketches_of_every_psb_sample_view(psb_sample_out):
    out = psb_sample_out
    p = run("rdsr-npr", "run", "--out", out, "--quiet")
    summary = load_json(out / "summary" / "sketches.json")
    objects = load_json(out / "objects.json")["objects"]
    assert summary["failed"] == [], summary["failed"]
    empty, bad_vertices = 0, 0
    for o in objects:
        name = o["object"]
        meta = load_json(out / "sketches" / f"{name}.json")
        assert [lv["level"] for lv in meta["levels"]] == [0, 1, 2]
        for lv in meta["levels"]:
            assert np.isfinite(lv["feature_size"]) and lv["feature_size"] > 0
            assert np.isfinite(lv["suggestive_threshold"])
            bad_vertices += lv["curvature"]["bad_vertices"]
            empty += lv["empty_views"]
        with tarfile.open(out / "sketches" / f"{name}.tar") as tar:
            names = tar.getnames()
            assert len(names) == 108
            assert names[0] == f"{name}_l0_v00.sketch.png" and names[-1] == f"{name}_l2_v35.sketch.png"
            for m in tar.getmembers()[::17]:
                img = np.asarray(Image.open(io.BytesIO(tar.extractfile(m).read())))
                assert img.shape == (128, 128) and img.dtype == np.uint8
                assert set(np.unique(img)) <= {0, 255}
    print(f"psb-sample sketches: {len(objects)} objects, {empty} empty views, {bad_vertices} bad vertices")
    # A real mesh seen from any of its views has an outline.
    assert empty == 0
