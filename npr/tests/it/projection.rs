//! One projection for everything that maps between camera space and pixels:
//! the rays of `formats::camera` (`Pinhole::ray`, `Camera::ray_world`,
//! `PixelRays`, which the render stage casts), the OpenGL matrices recorded
//! in every sample (`world_to_camera`, `projection`) and the rasteriser
//! (`Projector`, `silhouette`) all put pixel (row i, column j) at the same
//! place: its centre, `(j, i)` in `PixelGrid::Centres`.

use glam::{DMat4, DVec3};
use rdsr_formats::camera::{PixelGrid, PixelRays};
use rdsr_formats::{Camera, Mesh};
use rdsr_npr::render::bvh::MeshBvh;
use rdsr_npr::render::raster::{silhouette, Culling, Projector};
use rdsr_npr::render::raycast::hit_buffer;

const NEAR: f64 = 0.1;
const FAR: f64 = 10.0;

/// A dataset camera and two odd ones (non-square, tilted up vector, wide and narrow).
fn cameras() -> Vec<Camera> {
    let p = DVec3::new(1.0, 2.0, 2.0).normalize() * 3.0;
    vec![
        Camera {
            position: p.to_array(),
            target: [0.0; 3],
            up: [0.0, 0.0, 1.0],
            fov_y_deg: 50.0,
            width: 128,
            height: 128,
        },
        Camera {
            position: [0.4, -2.5, 1.1],
            target: [0.1, 0.0, -0.2],
            up: [0.3, 0.0, 1.0],
            fov_y_deg: 40.0,
            width: 64,
            height: 32,
        },
        Camera {
            position: [-2.0, 0.5, -2.0],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.2],
            fov_y_deg: 75.0,
            width: 7,
            height: 11,
        },
    ]
}

/// Corners, edges, the middle and a spread of pixels (row, column).
fn pixels(cam: &Camera) -> Vec<(usize, usize)> {
    let (w, h) = (cam.width as usize, cam.height as usize);
    let mut out = vec![(0, 0), (0, w - 1), (h - 1, 0), (h - 1, w - 1), (h / 2, w / 2)];
    out.extend((0..9).map(|k| ((k * 13 + 3) % h, (k * 29 + 5) % w)));
    out
}

/// NDC (OpenGL, y up) to pixel coordinates with centres at integers.
fn ndc_to_pixel(ndc: DVec3, cam: &Camera) -> (f64, f64) {
    let (w, h) = (cam.width as f64, cam.height as f64);
    ((ndc.x + 1.0) * 0.5 * w - 0.5, (1.0 - ndc.y) * 0.5 * h - 0.5)
}

fn clip_to_ndc(m: &DMat4, p: DVec3) -> DVec3 {
    let c = *m * p.extend(1.0);
    c.truncate() / c.w
}

#[test]
fn rays_matrices_and_projector_agree_on_pixel_centres() {
    for cam in cameras() {
        cam.validate().unwrap();
        let (pin, frame, rays) = (cam.pinhole(), cam.frame(), PixelRays::new(&cam));
        let view = cam.world_to_camera();
        let to_ndc = cam.projection(NEAR, FAR) * view;
        let projector = Projector::new(&cam, 1.0);
        for (i, j) in pixels(&cam) {
            let d_cam = pin.ray(j as f64, i as f64, PixelGrid::Centres);
            assert_eq!(d_cam, pin.ray(j as f64 + 0.5, i as f64 + 0.5, PixelGrid::Corners));
            // The world ray: the camera-space ray through the frame, as the
            // render stage casts it and as `ray_world` gives it; the view
            // matrix takes it back.
            let d_world = rays.world(i, j);
            assert!((d_world - cam.ray_world(i as f64, j as f64)).length() < 1e-14);
            assert!((view.transform_vector3(d_world) - d_cam.normalize()).length() < 1e-14);
            for dist in [0.2, 1.0, 3.0, 9.0] {
                let p = frame.eye + d_world * dist;
                let want = (j as f64, i as f64);
                // OpenGL matrices, NDC -> pixel centre.
                let ndc = clip_to_ndc(&to_ndc, p);
                assert!(ndc.z > -1.0 && ndc.z < 1.0, "{ndc}");
                let (u, v) = ndc_to_pixel(ndc, &cam);
                assert!((u - want.0).abs() < 1e-9 && (v - want.1).abs() < 1e-9, "matrices: ({u}, {v}) for {want:?}");
                // The rasteriser's projector, and the pinhole on the camera-space point.
                let (u, v, zf) = projector.project(p);
                assert!((u - want.0).abs() < 1e-9 && (v - want.1).abs() < 1e-9, "projector: ({u}, {v}) for {want:?}");
                let p_cam = view.transform_point3(p);
                assert!((zf + p_cam.z).abs() < 1e-12);
                let q = pin.project(p_cam);
                assert!((q.x - want.0).abs() < 1e-9 && (q.y - want.1).abs() < 1e-9, "pinhole: {q} for {want:?}");
            }
        }
        // The image's outer corners (the corner convention's (0, 0) and (w, h))
        // are NDC (-1, 1) and (1, -1).
        let inv = view.inverse();
        for ((u, v), want) in [((0.0, 0.0), (-1.0, 1.0)), ((cam.width as f64, cam.height as f64), (1.0, -1.0))] {
            let p = inv.transform_point3(pin.ray(u, v, PixelGrid::Corners) * 2.0);
            let ndc = clip_to_ndc(&to_ndc, p);
            assert!((ndc.x - want.0).abs() < 1e-12 && (ndc.y - want.1).abs() < 1e-12, "{ndc}");
        }
    }
}

#[test]
fn tiny_triangle_around_a_pixel_centre_covers_exactly_that_pixel() {
    for cam in cameras() {
        let (w, h) = (cam.width as usize, cam.height as usize);
        let pin = cam.pinhole();
        let camera_to_world = cam.world_to_camera().inverse();
        for (i, j) in pixels(&cam) {
            // Corners at these pixel offsets from the centre (column, row), at
            // 2.5 units in front of the camera; counter-clockwise as seen.
            let corners = [(-0.3, 0.25), (0.3, 0.25), (0.0, -0.35)].map(|(du, dv)| {
                let d = pin.ray(j as f64 + du, i as f64 + dv, PixelGrid::Centres);
                camera_to_world.transform_point3(d * 2.5)
            });
            let only = |img: &[bool]| img.iter().enumerate().all(|(k, &on)| on == (k == i * w + j));
            for (face, front) in [([0, 1, 2], true), ([0, 2, 1], false)] {
                let mesh = Mesh::new(corners.to_vec(), vec![face]);
                let sil = silhouette(&mesh, &cam, 1.0, Culling::None);
                assert_eq!(sil.len(), w * h);
                assert!(only(&sil.iter().map(|&v| v == 255).collect::<Vec<_>>()), "raster {cam:?} pixel ({i}, {j})");
                let culled = silhouette(&mesh, &cam, 1.0, Culling::BackFaces);
                assert_eq!(culled.iter().any(|&v| v != 0), front);
                // The ray cast of the render stage sees the same single pixel.
                let hits = hit_buffer(&MeshBvh::new(&mesh), &cam, 1.0);
                assert!(only(&hits.iter().map(Option::is_some).collect::<Vec<_>>()), "rays {cam:?} pixel ({i}, {j})");
            }
        }
    }
}
