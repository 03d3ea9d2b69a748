"""Vertex normals of the level PLYs against libigl's angle-weighted
per-vertex normals of the same (f32) positions."""

import igl
import numpy as np

from conftest import load_json, read_ply


def test_vertex_normals_match_igl(psb_sample_out):
    worst = 0.0
    for o in load_json(psb_sample_out / "objects.json")["objects"]:
        for level in range(3):
            v, f, n = read_ply(psb_sample_out / "prep" / o["object"] / f"level{level}.ply")
            ref = igl.per_vertex_normals(v, f, igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE)
            cos = np.clip((n * ref).sum(1) / np.linalg.norm(n, axis=1) / np.linalg.norm(ref, axis=1), -1, 1)
            ang = np.degrees(np.arccos(cos)).max()
            worst = max(worst, ang)
            assert ang < 0.01, (o["object"], level, ang)
    print(f"max angle to igl.per_vertex_normals: {worst:.2e} degrees")
