//! The triangle mesh shared by every stage, with the basic per-face and
//! per-vertex quantities (areas, normals, centroid) that all stages agree on.

use glam::DVec3;

/// An indexed triangle mesh in double precision.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    pub positions: Vec<DVec3>,
    pub faces: Vec<[u32; 3]>,
}

impl Mesh {
    pub fn new(positions: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Self {
        Self { positions, faces }
    }

    /// The three corner positions of face `f`.
    #[inline]
    pub fn corners(&self, f: usize) -> [DVec3; 3] {
        let [a, b, c] = self.faces[f];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    /// Cross product of the two edges from corner 0: twice the area times the normal.
    #[inline]
    pub fn face_cross(&self, f: usize) -> DVec3 {
        let [a, b, c] = self.corners(f);
        (b - a).cross(c - a)
    }

    /// Area of every face.
    pub fn face_areas(&self) -> Vec<f64> {
        (0..self.faces.len()).map(|f| 0.5 * self.face_cross(f).length()).collect()
    }

    /// Unit normal of every face (counter-clockwise winding is front);
    /// zero for a degenerate face.
    pub fn face_normals(&self) -> Vec<DVec3> {
        (0..self.faces.len()).map(|f| self.face_cross(f).normalize_or_zero()).collect()
    }

    /// Centroid (mean of corners) of every face.
    pub fn face_centroids(&self) -> Vec<DVec3> {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.corners(f);
                (a + b + c) / 3.0
            })
            .collect()
    }

    /// Total surface area.
    pub fn area(&self) -> f64 {
        self.face_areas().iter().sum()
    }

    /// Area-weighted surface centroid: sum(A_f c_f) / sum(A_f), exact for a
    /// uniform density on the triangles (DESIGN.md section 3).
    pub fn surface_centroid(&self) -> DVec3 {
        let mut sum = DVec3::ZERO;
        let mut area = 0.0;
        for f in 0..self.faces.len() {
            let [a, b, c] = self.corners(f);
            let w = 0.5 * (b - a).cross(c - a).length();
            sum += w * (a + b + c) / 3.0;
            area += w;
        }
        if area > 0.0 {
            sum / area
        } else {
            DVec3::ZERO
        }
    }

    /// Signed enclosed volume (divergence theorem); meaningful for closed,
    /// consistently oriented meshes.
    pub fn signed_volume(&self) -> f64 {
        (0..self.faces.len())
            .map(|f| {
                let [a, b, c] = self.corners(f);
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Angle-weighted vertex normals (Thürmer and Wüthrich 1998; libigl's
    /// `PER_VERTEX_NORMALS_WEIGHTING_TYPE_ANGLE`): each face adds its unit
    /// normal times its interior angle at the vertex. Independent of how a
    /// surface is tessellated, which matters for remeshed and scanned data.
    /// A vertex touched only by degenerate faces gets a zero normal.
    pub fn vertex_normals(&self) -> Vec<DVec3> {
        let mut normals = vec![DVec3::ZERO; self.positions.len()];
        for f in 0..self.faces.len() {
            let idx = self.faces[f];
            let p = self.corners(f);
            let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
            if n == DVec3::ZERO {
                continue;
            }
            for k in 0..3 {
                let e1 = (p[(k + 1) % 3] - p[k]).normalize_or_zero();
                let e2 = (p[(k + 2) % 3] - p[k]).normalize_or_zero();
                let angle = e1.dot(e2).clamp(-1.0, 1.0).acos();
                normals[idx[k] as usize] += angle * n;
            }
        }
        normals.iter().map(|n| n.normalize_or_zero()).collect()
    }

    /// Axis-aligned bounding box (min, max); zeros for an empty mesh.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        if self.positions.is_empty() {
            return (DVec3::ZERO, DVec3::ZERO);
        }
        self.positions.iter().fold((DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        })
    }

    /// Applies `p -> (p - center) * scale` to every vertex.
    pub fn transform(&mut self, center: DVec3, scale: f64) {
        for p in &mut self.positions {
            *p = (*p - center) * scale;
        }
    }

    /// The mesh with every coordinate rounded to `f32`, as it is after a
    /// round trip through a single-precision PLY file.
    pub fn rounded_to_f32(&self) -> Mesh {
        let positions = self.positions.iter().map(|p| p.as_vec3().as_dvec3()).collect();
        Mesh { positions, faces: self.faces.clone() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z], vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    }

    #[test]
    fn tetra_area_volume_centroid() {
        let m = tetra();
        let a = 1.5 + 0.5 * 3f64.sqrt();
        assert!((m.area() - a).abs() < 1e-12);
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-12);
        // Area-weighted centroid: three right triangles of area 1/2 plus the slanted one.
        let c = m.surface_centroid();
        let expect = (0.5 * DVec3::new(1.0, 1.0, 0.0) / 3.0
            + 0.5 * DVec3::new(1.0, 0.0, 1.0) / 3.0
            + 0.5 * DVec3::new(0.0, 1.0, 1.0) / 3.0
            + 0.5 * 3f64.sqrt() * DVec3::splat(1.0 / 3.0))
            / a;
        assert!((c - expect).length() < 1e-12);
    }

    #[test]
    fn vertex_normal_of_cube_corner_is_diagonal() {
        // Corner at origin of an octant: three faces, angle pi/2 each.
        let m = tetra();
        let n = m.vertex_normals();
        assert!((n[0] - DVec3::splat(-1.0).normalize()).length() < 1e-12);
    }
}
