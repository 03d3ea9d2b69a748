"""Our bilateral smoothing levels against pymeshlab's two-step smoothing on
noisy shapes with known clean versions. Used by test_smoothing.py and by
the benchmark (tests/bench/prep_bench.py) to write its table."""

import time

import numpy as np
import pymeshlab
import trimesh

from conftest import PSB_SAMPLE, face_areas_normals, load_json, read_off, read_ply, run

# pymeshlab's defaults (3 smoothing steps, 60 degree feature threshold, 20
# normal and 20 fitting iterations) are the "reasonable parameters".
PYMESHLAB_TWO_STEP = dict(stepsmoothnum=3, normalthr=60.0, stepnormalnum=20, stepfitnum=20)


def write_off(path, v, f):
    with open(path, "w") as fh:
        fh.write(f"OFF\n{len(v)} {len(f)} 0\n")
        for p in v:
            fh.write(f"{p[0]:.9f} {p[1]:.9f} {p[2]:.9f}\n")
        for t in f:
            fh.write(f"3 {t[0]} {t[1]} {t[2]}\n")


def clean_shapes():
    """(name, vertices, faces) of the clean shapes."""
    s = trimesh.creation.icosphere(subdivisions=4)
    box = trimesh.creation.box(extents=(2.0, 2.0, 2.0))
    for _ in range(4):
        box = box.subdivide()
    shapes = [
        ("sphere", np.asarray(s.vertices), np.asarray(s.faces)),
        ("cube", np.asarray(box.vertices), np.asarray(box.faces)),
    ]
    armadillo = PSB_SAMPLE / "293.off"  # 15k vertices; in the shared folder only
    if armadillo.exists():
        v, f = read_off(armadillo)
        shapes.append(("armadillo-293", v, f))
    else:
        print(f"note: {armadillo} not found (set RDSR_SHARED): the real mesh is left out, the analytic shapes still run")
    return shapes


def add_noise(v, f, rel=0.25, seed=0):
    """Gaussian noise along the vertex normals, sigma = rel x mean edge length."""
    m = trimesh.Trimesh(v, f, process=False)
    e = m.edges_unique_length.mean()
    rng = np.random.default_rng(seed)
    return v + m.vertex_normals * rng.normal(0.0, rel * e, size=(len(v), 1))


def normal_error_deg(v, f, v_ref):
    _, n = face_areas_normals(v, f)
    _, r = face_areas_normals(v_ref, f)
    return float(np.degrees(np.arccos(np.clip((n * r).sum(1), -1, 1))).mean())


def normal_variation_deg(v, f):
    """Mean dihedral angle between edge-adjacent faces (0 for a plane)."""
    m = trimesh.Trimesh(v, f, process=False)
    return float(np.degrees(m.face_adjacency_angles).mean())


def volume(v, f):
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def hausdorff(v_a, v_b, f):
    """Max and mean one-sided Hausdorff distance from mesh a to b (pymeshlab)."""
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v_a, f))
    ms.add_mesh(pymeshlab.Mesh(v_b, f))
    h = ms.get_hausdorff_distance(sampledmesh=0, targetmesh=1, samplevert=True, sampleface=True)
    return h["max"], h["mean"]


def pymeshlab_two_step(v, f):
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(v, f))
    t = time.perf_counter()
    ms.apply_coord_two_steps_smoothing(**PYMESHLAB_TWO_STEP)
    dt = time.perf_counter() - t
    return np.asarray(ms.current_mesh().vertex_matrix(), dtype=np.float64), dt


def compare(tmp):
    """Runs rdsr-prep on the noisy shapes; returns a list of result rows."""
    col = tmp / "noisy-collection" / "noisy"
    col.mkdir(parents=True)
    clean = {}
    for name, v, f in clean_shapes():
        write_off(col / f"{name}.off", add_noise(v, f), f)
        clean[name] = (v, f)
    out = tmp / "noisy-out"
    run("rdsr-prep", "run", "--collection", col.parent, "--out", out, "--quiet")
    rows = []
    for name, (v_clean, f) in clean.items():
        d = out / "prep" / f"noisy-{name}"
        meta = load_json(d / "meta.json")
        n = meta["normalisation"]
        ref = (v_clean - np.array(n["center"])) * n["scale"]  # clean, in the noisy mesh's frame
        v0, f0, _ = read_ply(d / "level0.ply")
        assert np.array_equal(f0, f)
        pm, _ = pymeshlab_two_step(v0, f)
        row = dict(shape=name, faces=len(f))
        for label, vv in [("noisy", v0), ("level1", read_ply(d / "level1.ply")[0]),
                          ("level2", read_ply(d / "level2.ply")[0]), ("pymeshlab", pm)]:
            row[label] = dict(
                normal_error_deg=normal_error_deg(vv, f, ref),
                variation_deg=normal_variation_deg(vv, f),
                volume_change=abs(volume(vv, f) / volume(v0, f) - 1.0),
                hausdorff_to_level0=hausdorff(vv, v0, f) if label != "noisy" else (0.0, 0.0),
            )
        rows.append(row)
    return rows


def table(rows):
    """Markdown table of compare() rows."""
    lines = [
        "| shape | faces | version | normal error to clean (deg) | mean dihedral (deg) | volume change | Hausdorff to level 0 (max / mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        for label in ["noisy", "level1", "level2", "pymeshlab"]:
            m = r[label]
            h = m["hausdorff_to_level0"]
            lines.append(
                f"| {r['shape']} | {r['faces']} | {label} | {m['normal_error_deg']:.2f} | {m['variation_deg']:.2f} | "
                f"{100 * m['volume_change']:.2f}% | {h[0]:.4f} / {h[1]:.4f} |"
            )
    return "\n".join(lines)
