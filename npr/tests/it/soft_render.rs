//! The silhouettes (SoftRas' soft union and the antialiased hard outline)
//! and the visibility buffer of the differentiable renderer: analytic values, gradients against central finite differences
//! in f64 (random small meshes and cameras, with faces that cross the
//! support radius, the image border and the near plane), bits that do not
//! depend on the thread count, and bad geometry that is skipped and
//! counted without NaN.

use rdsr_formats::rng::SplitMix64;
use rdsr_npr::render::camera::PixelCamera;
use rdsr_npr::render::silhouette::{backward, forward, MeshBatch, SilhouetteConfig, SilhouetteKind};
use rdsr_npr::render::zbuffer::{bary_backward, barycentrics, rasterize};

/// A camera at `eye` looking at the origin (up +y unless along it), fov 50 degrees.
fn look_at(eye: [f64; 3], size: usize) -> PixelCamera {
    let f = normalize([-eye[0], -eye[1], -eye[2]]);
    let up = if f[1].abs() > 0.99 { [0.0, 0.0, 1.0] } else { [0.0, 1.0, 0.0] };
    let r = normalize(cross(f, up));
    let u = cross(r, f);
    let rotation = [r, u, [-f[0], -f[1], -f[2]]];
    let translation = [0, 1, 2].map(|i| -(rotation[i][0] * eye[0] + rotation[i][1] * eye[1] + rotation[i][2] * eye[2]));
    let t = (25f64).to_radians().tan();
    let half = size as f64 / 2.0;
    PixelCamera {
        rotation,
        translation,
        fx: half / t,
        fy: half / t,
        cx: half - 0.5,
        cy: half - 0.5,
        width: size,
        height: size,
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(a: [f64; 3]) -> [f64; 3] {
    let l = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    a.map(|x| x / l)
}

/// A random "blob": `n` random triangles, each around a random centre, sized
/// from a fraction of a pixel to several pixels at 32x32.
fn random_mesh(rng: &mut SplitMix64, batch: usize, n: usize, spread: f64, size: f64) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut verts = Vec::new();
    for _ in 0..batch {
        for _ in 0..n {
            let centre = [rng.range(-spread, spread), rng.range(-spread, spread), rng.range(-spread, spread)];
            for _ in 0..3 {
                for d in 0..3 {
                    verts.push(centre[d] + rng.range(-size, size));
                }
            }
        }
    }
    let faces = (0..n as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    (verts, faces)
}

fn loss(
    verts: &[f64],
    batch: usize,
    faces: &[[u32; 3]],
    cams: &[PixelCamera],
    cfg: &SilhouetteConfig,
    g: &[f64],
) -> f64 {
    let s = forward(MeshBatch { vertices: verts, batch, faces }, cams, cfg).unwrap();
    s.silhouettes.iter().zip(g).map(|(a, b)| a * b).sum()
}

/// Max |analytic - central difference| over max |central difference|, and the
/// worst per-coordinate relative error among coordinates with a gradient
/// above 1% of the largest.
fn compare(analytic: &[f64], f: impl Fn(&[f64]) -> f64, x: &[f64], h: f64) -> (f64, f64) {
    let mut fd = vec![0.0; x.len()];
    let mut xp = x.to_vec();
    for i in 0..x.len() {
        xp[i] = x[i] + h;
        let a = f(&xp);
        xp[i] = x[i] - h;
        let b = f(&xp);
        xp[i] = x[i];
        fd[i] = (a - b) / (2.0 * h);
    }
    let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "no gradient at all: the case is empty");
    let global = analytic.iter().zip(&fd).fold(0.0f64, |m, (a, b)| m.max((a - b).abs())) / scale;
    let local = analytic
        .iter()
        .zip(&fd)
        .filter(|(_, b)| b.abs() > 0.01 * scale)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs() / b.abs()));
    (global, local)
}

/// Checks the analytic gradient of `sum(G * S)` (G random in [-1, 1])
/// against central differences of step `h`: the error over the largest
/// gradient and the worst relative error must be under `tol`. Returns the
/// forward's pixel-face pairs (or crossings) and clipped faces.
#[allow(clippy::too_many_arguments)]
fn check_gradients(
    rng: &mut SplitMix64,
    (verts, faces, batch): (&[f64], &[[u32; 3]], usize),
    cams: &[PixelCamera],
    cfg: &SilhouetteConfig,
    h: f64,
    tol: (f64, f64),
    what: &str,
) -> (usize, usize) {
    let state = forward(MeshBatch { vertices: verts, batch, faces }, cams, cfg).unwrap();
    assert!(state.silhouettes.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)));
    let g: Vec<f64> = (0..state.silhouettes.len()).map(|_| rng.range(-1.0, 1.0)).collect();
    let analytic = backward(&state, cams, cfg, &g).unwrap();
    let (global, local) = compare(&analytic, |x| loss(x, batch, faces, cams, cfg, &g), verts, h);
    println!("{what}: max error {global:.2e} of the largest gradient, worst relative {local:.2e}");
    assert!(global < tol.0 && local < tol.1, "{what}: gradient error {global:.2e} / {local:.2e}");
    (state.pairs, state.skipped.clipped)
}

/// Large triangles through the camera position (at z = 3): each crosses a near plane of 0.5.
fn near_plane_triangles(rng: &mut SplitMix64) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut verts = Vec::new();
    let n = 12;
    for _ in 0..n {
        let z = [rng.range(2.2, 2.8), rng.range(2.6, 3.4), rng.range(3.3, 3.9)];
        for k in 0..3 {
            verts.extend([rng.range(-0.6, 0.6), rng.range(-0.6, 0.6), z[k]]);
        }
    }
    (verts, (0..n as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect())
}

/// Three cameras at 32x32 around the random meshes.
fn three_cameras() -> [PixelCamera; 3] {
    [look_at([0.0, 0.0, 3.0], 32), look_at([3.0, 0.5, 0.2], 32), look_at([0.1, 3.0, 0.0], 32)]
}

#[test]
fn silhouette_gradients_match_central_differences() {
    let mut rng = SplitMix64::new(7);
    // Faces from sub-pixel to several pixels, some crossing the border (spread
    // reaches outside the 32 px image at distance 3) and the support radius.
    let cfg = SilhouetteConfig { sigma: 3e-3, eps: 1e-6, near: 0.1, tile: 8, silhouette: SilhouetteKind::SoftUnion };
    let (verts, faces) = random_mesh(&mut rng, 2, 40, 1.6, 0.25);
    check_gradients(&mut rng, (&verts, &faces, 2), &three_cameras(), &cfg, 1e-6, (1e-3, 1e-3), "silhouette gradient");
}

#[test]
fn near_plane_clipping_gradients_match_central_differences() {
    let mut rng = SplitMix64::new(11);
    let cfg = SilhouetteConfig { sigma: 3e-3, eps: 1e-6, near: 0.5, tile: 8, silhouette: SilhouetteKind::SoftUnion };
    let (verts, faces) = near_plane_triangles(&mut rng);
    let cams = [look_at([0.0, 0.0, 3.0], 24)];
    let (_, clipped) =
        check_gradients(&mut rng, (&verts, &faces, 1), &cams, &cfg, 1e-6, (1e-3, 1e-3), "near-plane gradient");
    assert!(clipped > 0, "the case must clip faces at the near plane");
}

#[test]
fn barycentric_gradients_match_central_differences() {
    let mut rng = SplitMix64::new(3);
    let (verts, faces) = random_mesh(&mut rng, 2, 30, 0.8, 0.4);
    let cam = look_at([0.4, 0.3, 3.0], 32);
    let mesh = MeshBatch { vertices: &verts, batch: 2, faces: &faces };
    let frags = rasterize(mesh, &cam, 0.1).unwrap();
    let seen = frags.face.iter().filter(|&&f| f != u32::MAX).count();
    assert!(seen > 100, "the case must cover pixels ({seen})");
    let g: Vec<f64> = (0..frags.bary.len()).map(|_| rng.range(-1.0, 1.0)).collect();
    let analytic = bary_backward(mesh, &cam, &frags.face, &g).unwrap();
    // The faces stay those of the unperturbed buffer: only barycentrics are differentiated.
    let f = |x: &[f64]| -> f64 {
        let b = barycentrics(MeshBatch { vertices: x, batch: 2, faces: &faces }, &cam, &frags.face).unwrap();
        b.iter().zip(&g).map(|(a, b)| a * b).sum()
    };
    let (global, local) = compare(&analytic, f, &verts, 1e-6);
    println!("barycentric gradient: max error {global:.2e}, worst relative {local:.2e}");
    assert!(global < 1e-6 && local < 1e-4, "gradient error {global:.2e} / {local:.2e}");
    // Barycentrics sum to one and reproduce the pixel ray's hit depth.
    for p in 0..frags.face.len() {
        if frags.face[p] != u32::MAX {
            let s: f64 = frags.bary[3 * p..3 * p + 3].iter().sum();
            assert!((s - 1.0).abs() < 1e-12 && frags.bary[3 * p..3 * p + 3].iter().all(|&l| l >= 0.0));
        }
    }
}

#[test]
fn one_triangle_values() {
    // A triangle covering the image centre, seen head-on: deep inside S -> 1,
    // on an edge D = 1/2, far away 0.
    let cam = look_at([0.0, 0.0, 3.0], 64);
    let verts: [f64; 9] = [-1.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0, 1.0, 0.0];
    let faces = [[0u32, 1, 2]];
    let cfg = SilhouetteConfig { sigma: 1e-4, eps: 1e-4, near: 0.1, tile: 16, silhouette: SilhouetteKind::SoftUnion };
    let s = forward(MeshBatch { vertices: &verts[..], batch: 1, faces: &faces }, &[cam], &cfg).unwrap();
    let at = |x: usize, y: usize| s.silhouettes[y * 64 + x];
    assert!((at(32, 32) - 1.0).abs() < 1e-12);
    assert_eq!(at(0, 0), 0.0);
    // The bottom edge y = -1 projects to row cy + fy / 3; put a pixel centre on it.
    let row = cam.cy + cam.fy / 3.0;
    let cam2 = PixelCamera { cy: cam.cy + (row.round() - row), ..cam };
    let s2 = forward(MeshBatch { vertices: &verts[..], batch: 1, faces: &faces }, &[cam2], &cfg).unwrap();
    let v = s2.silhouettes[row.round() as usize * 64 + 32];
    assert!((v - 0.5).abs() < 1e-6, "on the edge S = {v}");
    // Two identical triangles: 1 - (1 - D)^2.
    let twice: Vec<f64> = verts.iter().chain(&verts).copied().collect();
    let s3 =
        forward(MeshBatch { vertices: &twice[..], batch: 1, faces: &[[0, 1, 2], [3, 4, 5]] }, &[cam2], &cfg).unwrap();
    let v3 = s3.silhouettes[row.round() as usize * 64 + 32];
    assert!((v3 - 0.75).abs() < 1e-6, "two faces on the edge S = {v3}");
}

#[test]
fn same_bits_for_any_thread_count() {
    let mut rng = SplitMix64::new(5);
    let (verts, faces) = random_mesh(&mut rng, 3, 200, 1.0, 0.2);
    let cams = [look_at([0.0, 0.0, 3.0], 64), look_at([3.0, 0.0, 0.0], 64)];
    for cfg in [SilhouetteConfig::default(), SilhouetteConfig::soft_union(1e-4, 1e-4)] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let m = MeshBatch { vertices: &verts[..], batch: 3, faces: &faces };
                let s = forward(m, &cams, &cfg).unwrap();
                let g: Vec<f64> = s.silhouettes.iter().map(|v| v - 0.5).collect();
                let grad = backward(&s, &cams, &cfg, &g).unwrap();
                let fr = rasterize(m, &cams[0], 0.1).unwrap();
                let gb = bary_backward(m, &cams[0], &fr.face, &fr.bary).unwrap();
                (
                    s.silhouettes.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    grad.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                    fr,
                    gb.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                )
            })
        };
        let (a, b) = (run(1), run(3));
        assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3, "{:?}", cfg.silhouette);
    }
}

#[test]
fn bad_geometry_is_skipped_and_counted() {
    let cam = look_at([0.0, 0.0, 3.0], 32);
    for cfg in [SilhouetteConfig::default(), SilhouetteConfig::soft_union(1e-4, 1e-4)] {
        let nan = f64::NAN;
        let inf = f64::INFINITY;
        #[rustfmt::skip]
    let verts = [
        nan, 0.0, 0.0,   0.5, 0.0, 0.0,   0.0, 0.5, 0.0,      // NaN vertex
        inf, 0.0, 0.0,   0.5, 0.1, 0.0,   0.0, 0.5, 0.0,      // infinite vertex
        0.0, 0.0, 0.0,   0.5, 0.5, 0.0,   1.0, 1.0, 0.0,      // collinear: zero area
        0.1, 0.1, 0.0,   0.1, 0.1, 0.0,   0.3, 0.2, 0.0,      // two equal corners
        0.0, 0.0, 5.0,   0.5, 0.0, 5.0,   0.0, 0.5, 5.0,      // behind the camera
        0.0, 0.0, 0.0,   0.5, 0.0, 0.0,   0.0, 0.0, 0.5,      // seen edge-on
        40.0, 40.0, 0.0, 41.0, 40.0, 0.0, 40.0, 41.0, 0.0,    // leaves the image
        -0.2, -0.2, 0.0, 0.2, -0.2, 0.0,  0.0, 0.2, 0.0,      // fine
    ];
        let faces: Vec<[u32; 3]> = (0..8).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let m = MeshBatch { vertices: &verts[..], batch: 1, faces: &faces };
        let s = forward(m, &[cam], &cfg).unwrap();
        assert_eq!(s.skipped.non_finite, 2);
        assert_eq!(s.skipped.degenerate, 3);
        assert_eq!(s.skipped.behind_near, 1);
        assert_eq!(s.skipped.off_image, 1);
        assert!(s.silhouettes.iter().all(|v| v.is_finite()));
        assert!(s.silhouettes.iter().any(|&v| v > 0.9), "the good face is drawn");
        let g = vec![1.0; s.silhouettes.len()];
        let grad = backward(&s, &[cam], &cfg, &g).unwrap();
        assert!(grad.iter().all(|v| v.is_finite()));
        assert!(grad[21 * 3..].iter().any(|&v| v != 0.0) && grad[..21 * 3].iter().all(|&v| v == 0.0));
        let fr = rasterize(m, &cam, 0.1).unwrap();
        assert_eq!(fr.non_finite, 2);
        assert!(fr.bary.iter().chain(&fr.depth).all(|v| v.is_finite()));
        assert!(fr.face.iter().all(|&f| f == u32::MAX || f == 7));
        let gb = bary_backward(m, &cam, &fr.face, &vec![1.0; fr.bary.len()]).unwrap();
        assert!(gb.iter().all(|v| v.is_finite()));
        // Bad indices and shapes are errors, not panics.
        assert!(forward(MeshBatch { vertices: &verts[..], batch: 1, faces: &[[0, 1, 99]] }, &[cam], &cfg).is_err());
        assert!(forward(MeshBatch { vertices: &verts[..5], batch: 1, faces: &faces }, &[cam], &cfg).is_err());
        assert!(forward(m, &[], &cfg).is_err());
        assert!(forward(m, &[cam], &SilhouetteConfig { sigma: 0.0, ..cfg }).is_err());
        assert!(backward(&s, &[cam], &cfg, &g[1..]).is_err());
    }
}

#[test]
fn small_sigma_thresholded_equals_the_hard_raster() {
    // A random closed-ish cloud of triangles: at sigma -> 0, S >= 0.5 exactly
    // where a pixel centre lies in some face, which is what the z-buffer covers.
    let mut rng = SplitMix64::new(9);
    let (verts, faces) = random_mesh(&mut rng, 1, 300, 0.9, 0.15);
    let cam = look_at([0.3, 0.2, 3.0], 64);
    let cfg = SilhouetteConfig { sigma: 1e-9, eps: 1e-4, near: 0.1, tile: 16, silhouette: SilhouetteKind::SoftUnion };
    let m = MeshBatch { vertices: &verts[..], batch: 1, faces: &faces };
    let s = forward(m, &[cam], &cfg).unwrap();
    let fr = rasterize(m, &cam, 0.1).unwrap();
    let differ = s.silhouettes.iter().zip(&fr.face).filter(|(v, f)| (**v >= 0.5) != (**f != u32::MAX)).count();
    let covered = fr.face.iter().filter(|&&f| f != u32::MAX).count();
    assert!(covered > 500);
    assert!(differ <= 2, "{differ} of {covered} pixels differ");
}

#[test]
fn kernels_use_the_pinhole_projection() {
    // A camera off every axis; points projected by formats' Pinhole.
    let cam = rdsr_formats::Camera {
        position: [1.2, 0.7, 2.6],
        target: [0.1, -0.1, 0.0],
        up: [0.0, 1.0, 0.2],
        fov_y_deg: 50.0,
        width: 48,
        height: 48,
    };
    let soft_cam = PixelCamera::from_camera(&cam);
    let pin = cam.pinhole();
    let w2c = cam.world_to_camera();
    let cfg = SilhouetteConfig::soft_union(1e-9, 1e-4);
    let c2w = w2c.inverse();
    for (i, j, depth) in [(20usize, 31usize, 2.7), (7, 3, 3.4), (40, 44, 2.2)] {
        // A small triangle (about 0.3 px) around the point Pinhole puts on pixel (i, j)'s ray
        // covers exactly that pixel.
        let ray = pin.ray(j as f64, i as f64, rdsr_formats::camera::PixelGrid::Centres);
        let pc = ray * depth;
        let uv = pin.project(pc);
        assert!((uv.x - j as f64).abs() < 1e-12 && (uv.y - i as f64).abs() < 1e-12);
        let e = 0.3 / pin.fy() * depth;
        let tri =
            [pc + glam::DVec3::new(-e, -e, 0.0), pc + glam::DVec3::new(e, -e, 0.0), pc + glam::DVec3::new(0.0, e, 0.0)];
        let verts: Vec<f64> = tri.iter().flat_map(|q| c2w.transform_point3(*q).to_array()).collect();
        let faces = [[0u32, 1, 2]];
        let m = MeshBatch { vertices: &verts[..], batch: 1, faces: &faces };
        let s = forward(m, &[soft_cam], &cfg).unwrap();
        let lit: Vec<usize> = (0..48 * 48).filter(|&k| s.silhouettes[k] >= 0.5).collect();
        assert_eq!(lit, vec![i * 48 + j], "pixel ({i}, {j})");
        let p = c2w.transform_point3(pc);
        // A large triangle through p: the z-buffer's hit at p's pixel lies on Pinhole's ray.
        let big = [p.x - 0.3, p.y - 0.3, p.z, p.x + 0.3, p.y - 0.2, p.z, p.x, p.y + 0.3, p.z + 0.1];
        let m = MeshBatch { vertices: &big[..], batch: 1, faces: &faces };
        let fr = rasterize(m, &soft_cam, 0.1).unwrap();
        let k = i * 48 + j;
        assert_eq!(fr.face[k], 0);
        let l = &fr.bary[3 * k..3 * k + 3];
        let corner = |c: usize| w2c.transform_point3(glam::DVec3::new(big[3 * c], big[3 * c + 1], big[3 * c + 2]));
        let hit = corner(0) * l[0] + corner(1) * l[1] + corner(2) * l[2];
        let ray = pin.ray(j as f64, i as f64, rdsr_formats::camera::PixelGrid::Centres);
        let along = ray * (hit.z / ray.z);
        assert!((hit - along).length() < 1e-12, "hit {hit} is off the pixel ray {ray}");
        assert!((fr.depth[k] + hit.z).abs() < 1e-12);
    }
}

// --- the antialiased hard outline (SilhouetteKind::Antialias) --------------------

#[test]
fn antialiased_gradients_match_central_differences() {
    // Overlapping random triangles from sub-pixel to several pixels, some
    // crossing the image border; the value is piecewise smooth (it jumps only
    // where two adjustments meet at a corner pixel), so central differences
    // with a tiny step see the analytic derivative.
    let mut rng = SplitMix64::new(17);
    let cfg = SilhouetteConfig { tile: 8, ..SilhouetteConfig::default() };
    let (verts, faces) = random_mesh(&mut rng, 2, 40, 1.6, 0.25);
    let (pairs, _) = check_gradients(
        &mut rng,
        (&verts, &faces, 2),
        &three_cameras(),
        &cfg,
        1e-7,
        (1e-4, 1e-3),
        "antialiased gradient",
    );
    assert!(pairs > 200, "the case must have outline crossings ({pairs})");
}

#[test]
fn antialiased_near_plane_gradients_match_central_differences() {
    let mut rng = SplitMix64::new(11);
    let cfg = SilhouetteConfig { near: 0.5, tile: 8, ..SilhouetteConfig::default() };
    let (verts, faces) = near_plane_triangles(&mut rng);
    let cams = [look_at([0.0, 0.0, 3.0], 24)];
    let (pairs, clipped) = check_gradients(
        &mut rng,
        (&verts, &faces, 1),
        &cams,
        &cfg,
        1e-7,
        (1e-4, 1e-3),
        "antialiased near-plane gradient",
    );
    assert!(clipped > 0 && pairs > 0);
}

/// A closed polygon of `n` triangles around `centre` (a disc of radius `r`),
/// twice: front and back, as a closed mesh is seen.
fn double_disc(centre: [f64; 2], r: f64, n: usize) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for (layer, z) in [0.05, -0.05].into_iter().enumerate() {
        let base = (verts.len() / 3) as u32;
        verts.extend([centre[0], centre[1], z]);
        for k in 0..n {
            let a = std::f64::consts::TAU * k as f64 / n as f64;
            verts.extend([centre[0] + r * a.cos(), centre[1] + r * a.sin(), z]);
        }
        for k in 0..n as u32 {
            let (i, j) = (base + 1 + k, base + 1 + (k + 1) % n as u32);
            faces.push(if layer == 0 { [base, i, j] } else { [base, j, i] });
        }
    }
    (verts, faces)
}

#[test]
fn antialiased_silhouettes_keep_the_size_that_the_union_loses() {
    // A disc of 200 thin triangles, front and back (a closed mesh's two
    // layers), at many sub-pixel positions: the antialiased silhouette's mass
    // is the disc's area in pixels (within 0.3% on average), its hard
    // threshold the pixel centres it covers; SoftRas' union at the paper's
    // blur is larger, and it grows with the number of faces.
    let cam = look_at([0.0, 0.0, 3.0], 64);
    // The outline is the front layer's (z = 0.05, 2.95 from the eye); the
    // polygon's area is (n / 2) sin(2 pi / n) r^2.
    let (r, n) = (0.4 * cam.fx / 2.95, 200);
    let area_px = 0.5 * n as f64 * (std::f64::consts::TAU / n as f64).sin() * r * r;
    let mut rng = SplitMix64::new(23);
    let (mut aa, mut union) = (0.0, 0.0);
    let cases = 64;
    let mut spread = (f64::INFINITY, f64::NEG_INFINITY);
    for _ in 0..cases {
        let centre = [rng.range(-0.05, 0.05), rng.range(-0.05, 0.05)];
        let (verts, faces) = double_disc(centre, 0.4, n);
        let m = MeshBatch { vertices: &verts[..], batch: 1, faces: &faces };
        let s = forward(m, &[cam], &SilhouetteConfig::default()).unwrap();
        let fr = rasterize(m, &cam, 0.1).unwrap();
        // Away from the outline (all four neighbours alike) the value is the hard raster's.
        let hard = |x: usize, y: usize| fr.face[y * 64 + x] != u32::MAX;
        for y in 1..63 {
            for x in 1..63 {
                let h = hard(x, y);
                if [(x - 1, y), (x + 1, y), (x, y - 1), (x, y + 1)].iter().all(|&(i, j)| hard(i, j) == h) {
                    assert_eq!(s.silhouettes[y * 64 + x], if h { 1.0 } else { 0.0 });
                }
            }
        }
        let mass = s.silhouettes.iter().sum::<f64>() / area_px;
        spread = (spread.0.min(mass), spread.1.max(mass));
        aa += mass;
        let u = forward(m, &[cam], &SilhouetteConfig::soft_union(1e-4, 1e-4)).unwrap();
        union += u.silhouettes.iter().filter(|&&v| v >= 0.5).count() as f64 / area_px;
    }
    let (aa, union) = (aa / cases as f64, union / cases as f64);
    println!(
        "mass / area: antialiased {aa:.4} (cases {:.4}..{:.4}), soft union thresholded {union:.4}",
        spread.0, spread.1
    );
    assert!((aa - 1.0).abs() < 3e-3, "antialiased mass {aa:.4} of the area");
    assert!(union > 1.03, "the union's bias is gone? {union:.4}");
}

#[test]
fn antialiased_edge_is_the_box_coverage_along_the_axis() {
    // A large square, its right edge at x = 20 + f pixels: the pixel pair
    // (20, 21) in every row it spans carries the coverage, S(20) = 0.5 + f
    // for f < 0.5, S(21) = f - 0.5 above; rows above and below are exact.
    let cam = look_at([0.0, 0.0, 3.0], 48);
    for f in [0.1, 0.3, 0.49, 0.51, 0.8] {
        let x_edge = (20.0 + f - cam.cx) / cam.fx * 3.0;
        let (x0, y0, y1) = ((5.0 - cam.cx) / cam.fx * 3.0, -0.6, 0.6);
        let verts = [x0, y0, 0.0, x_edge, y0, 0.0, x_edge, y1, 0.0, x0, y1, 0.0];
        let faces = [[0u32, 1, 2], [0, 2, 3]];
        let s =
            forward(MeshBatch { vertices: &verts[..], batch: 1, faces: &faces }, &[cam], &SilhouetteConfig::default())
                .unwrap();
        let row = 24 * 48;
        let (a, b) = (s.silhouettes[row + 20], s.silhouettes[row + 21]);
        let want = if f < 0.5 { (0.5 + f, 0.0) } else { (1.0, f - 0.5) };
        assert!((a - want.0).abs() < 1e-9 && (b - want.1).abs() < 1e-9, "f {f}: S = ({a}, {b}), want {want:?}");
        assert_eq!(s.silhouettes[row + 19], 1.0);
        assert_eq!(s.silhouettes[row + 22], 0.0);
    }
}
