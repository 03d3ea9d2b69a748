"""The views of DESIGN.md section 3 recomputed independently with numpy
from each object's recorded PCA axes, and the recorded camera matrices
checked against the OpenGL definitions."""

import numpy as np

from conftest import load_json


def lattice(n=50):
    i = np.arange(n)
    z = 1 - (2 * i + 1) / n
    r = np.sqrt(1 - z * z)
    phi = i * np.pi * (3 - np.sqrt(5))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def look_at(eye, target, up):
    f = (target - eye) / np.linalg.norm(target - eye)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fovy_deg, aspect, near, far):
    t = 1 / np.tan(np.radians(fovy_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = t / aspect, t
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1
    return m


def test_views_recomputed(psb_sample_out):
    L = lattice()
    for o in load_json(psb_sample_out / "objects.json")["objects"]:
        v = load_json(psb_sample_out / "views" / f"{o['object']}.json")
        a_max, a_mid, a_min = (np.array(a) for a in v["pca"]["axes"])
        ang = np.arccos(np.clip(np.abs(L @ a_min), 0, 1))
        chosen = sorted(range(50), key=lambda i: (ang[i], i))[:3]
        assert [p["lattice_index"] for p in v["viewpoints"]] == chosen, o["object"]
        assert len(v["views"]) == 36
        for view in v["views"]:
            vp, ui, si = view["viewpoint"], view["up"], view["scale_index"]
            assert view["view"] == (vp * 4 + ui) * 3 + si
            assert view["object_scale"] == [0.8, 1.0, 1.2][si]
            p = L[chosen[vp]]
            u0 = a_max - (a_max @ p) * p
            if np.linalg.norm(u0) < 1e-6:
                u0 = a_mid - (a_mid @ p) * p
            u0 /= np.linalg.norm(u0)
            t = ui * np.pi / 2
            u = u0 * np.cos(t) + np.cross(p, u0) * np.sin(t)
            r = np.cross(-p, u)
            r /= np.linalg.norm(r)
            expect = [(p, u), (-p, u), (-r, u), (r, u), (u, -p), (-u, p)]
            cams = [view["front"]] + view["silhouettes"]
            for k, cam in enumerate(cams):
                d, up = (p, u) if k == 0 else expect[k - 1]
                assert np.allclose(cam["position"], 3.0 * d, atol=1e-9), (o["object"], view["view"], k)
                assert np.allclose(cam["up"], up, atol=1e-9)
                assert np.allclose(cam["target"], 0.0)
                assert cam["fov_y_deg"] == 50.0 and cam["width"] == 128 and cam["height"] == 128
                w2c = np.array(cam["world_to_camera"])
                assert np.allclose(w2c, look_at(np.array(cam["position"]), np.zeros(3), np.array(cam["up"])), atol=1e-9)
                proj = np.array(cam["projection"])
                assert np.allclose(proj, perspective(50.0, 1.0, cam["near"], cam["far"]), atol=1e-9)
            s = view["object_scale"]
            assert np.allclose(view["model_to_world"], np.diag([s, s, s, 1.0]))


def test_pixel_rays_follow_the_camera_convention(psb_sample_out):
    """The ray through pixel (i, j) is (x t, y t, -1) in camera space with
    x = 2(j+0.5)/w - 1, y = 1 - 2(i+0.5)/h: projecting a point on it with the
    recorded matrices lands on that pixel's centre."""
    o = load_json(psb_sample_out / "objects.json")["objects"][0]
    cam = load_json(psb_sample_out / "views" / f"{o['object']}.json")["views"][5]["front"]
    w2c, proj = np.array(cam["world_to_camera"]), np.array(cam["projection"])
    t = np.tan(np.radians(cam["fov_y_deg"]) / 2)
    for i, j in [(0, 0), (127, 0), (0, 127), (64, 31)]:
        x, y = 2 * (j + 0.5) / 128 - 1, 1 - 2 * (i + 0.5) / 128
        d_cam = np.array([x * t, y * t, -1.0])
        p_world = np.linalg.inv(w2c) @ np.append(2.5 * d_cam, 1.0)
        clip = proj @ w2c @ p_world
        ndc = clip[:3] / clip[3]
        col, row = (ndc[0] + 1) / 2 * 128 - 0.5, (1 - ndc[1]) / 2 * 128 - 0.5
        assert abs(col - j) < 1e-9 and abs(row - i) < 1e-9
