//! A bounding volume hierarchy over a triangle mesh (obvhs `Bvh2`, PLOC
//! build) with closest-hit and occlusion queries. Hit ids are original face
//! indices; barycentrics come from `RtTriangle` (obvhs 0.4's
//! `Triangle::compute_barycentric` is wrong).

use glam::{DVec3, Vec3A};
use obvhs::bvh2::Bvh2;
use obvhs::ray::{Ray, RayHit};
use obvhs::rt_triangle::RtTriangle;
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use rdsr_formats::Mesh;

/// A closest hit: face, distance along the (unit) ray, and the barycentric
/// weights of the face's corners 1 and 2 (corner 0 has `1 - b1 - b2`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub face: u32,
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
}

/// The BVH and the triangles in BVH order.
pub struct MeshBvh {
    bvh: Bvh2,
    /// Triangles reordered by `bvh.primitive_indices`.
    tris: Vec<RtTriangle>,
    /// Original face index of each reordered triangle.
    faces: Vec<u32>,
}

fn v3(p: DVec3) -> Vec3A {
    Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
}

impl MeshBvh {
    /// Builds the hierarchy (single precision, like the renderers we compare
    /// with), at a quality worth it for a ray per pixel.
    pub fn new(mesh: &Mesh) -> Self {
        Self::with_params(mesh, BvhBuildParams::medium_build())
    }

    /// A quicker build for a few thousand rays (line visibility), where
    /// build time dominates trace time.
    pub fn for_few_rays(mesh: &Mesh) -> Self {
        Self::with_params(mesh, BvhBuildParams::fastest_build())
    }

    fn with_params(mesh: &Mesh, params: BvhBuildParams) -> Self {
        let tris: Vec<Triangle> = (0..mesh.faces.len())
            .map(|f| {
                let [a, b, c] = mesh.corners(f);
                Triangle { v0: v3(a), v1: v3(b), v2: v3(c) }
            })
            .collect();
        let bvh = obvhs::bvh2::builder::build_bvh2_from_tris(&tris, params, &mut Default::default());
        let faces: Vec<u32> = bvh.primitive_indices.clone();
        let tris = faces.iter().map(|&i| RtTriangle::from(&tris[i as usize])).collect();
        Self { bvh, tris, faces }
    }

    /// Nearest hit along `origin + t dir`, `t` in `[tmin, tmax]` (`dir` unit length).
    pub fn closest_hit(&self, origin: DVec3, dir: DVec3, tmin: f32, tmax: f32) -> Option<Hit> {
        let ray = Ray::new(v3(origin), v3(dir), tmin, tmax);
        let mut hit = RayHit::none();
        if !self.bvh.ray_traverse(ray, &mut hit, |r, id| self.tris[id].intersect(r)) {
            return None;
        }
        let i = hit.primitive_id as usize;
        let b = self.tris[i].compute_barycentric(&ray);
        Some(Hit { face: self.faces[i], t: hit.t, b1: b.x, b2: b.y })
    }

    /// Whether anything lies on the segment `origin + t dir`, `t` in `[tmin, tmax]`.
    pub fn occluded(&self, origin: DVec3, dir: DVec3, tmin: f32, tmax: f32) -> bool {
        let ray = Ray::new(v3(origin), v3(dir), tmin, tmax);
        !self.bvh.ray_traverse_miss(ray, |r, id| self.tris[id].intersect(r))
    }

    /// [`Self::occluded`], with the faces for which `ignore` is true left out
    /// (a line point's own neighbourhood, which must not hide it).
    pub fn occluded_ignoring(
        &self,
        origin: DVec3,
        dir: DVec3,
        tmin: f32,
        tmax: f32,
        ignore: impl Fn(u32) -> bool,
    ) -> bool {
        let ray = Ray::new(v3(origin), v3(dir), tmin, tmax);
        !self.bvh.ray_traverse_miss(ray, |r, id| {
            if ignore(self.faces[id]) {
                f32::INFINITY
            } else {
                self.tris[id].intersect(r)
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hit_face_distance_and_barycentrics() {
        let m = Mesh::new(
            vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(0.0, 0.0, -1.0),
                DVec3::new(1.0, 0.0, -1.0),
                DVec3::new(0.0, 1.0, -1.0),
            ],
            vec![[0, 1, 2], [3, 4, 5]],
        );
        let bvh = MeshBvh::new(&m);
        let o = DVec3::new(0.2, 0.3, 2.0);
        let h = bvh.closest_hit(o, -DVec3::Z, 0.0, f32::INFINITY).unwrap();
        assert_eq!(h.face, 0);
        assert!((h.t - 2.0).abs() < 1e-6);
        // p = (1 - b1 - b2) v0 + b1 v1 + b2 v2 = (b1, b2, 0)
        assert!((h.b1 - 0.2).abs() < 1e-6 && (h.b2 - 0.3).abs() < 1e-6, "{h:?}");
        // From below, the far triangle is hit first.
        let h = bvh.closest_hit(DVec3::new(0.2, 0.3, -3.0), DVec3::Z, 0.0, f32::INFINITY).unwrap();
        assert_eq!(h.face, 1);
        assert!(bvh.closest_hit(DVec3::new(2.0, 2.0, 2.0), -DVec3::Z, 0.0, f32::INFINITY).is_none());
        assert!(bvh.occluded(o, -DVec3::Z, 0.0, 10.0));
        assert!(!bvh.occluded(o, -DVec3::Z, 0.0, 1.5));
        assert!(bvh.occluded_ignoring(o, -DVec3::Z, 0.0, 10.0, |f| f == 0));
        assert!(!bvh.occluded_ignoring(o, -DVec3::Z, 0.0, 10.0, |_| true));
    }
}
