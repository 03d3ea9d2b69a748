//! Normalisation (DESIGN.md section 3): the area-weighted surface centroid
//! moves to the origin and the farthest vertex to distance 1.

use rdsr_formats::meta::Normalisation;
use rdsr_formats::Mesh;

/// The normalising transform of a mesh: `p -> (p - center) * scale`.
pub fn normalisation(mesh: &Mesh) -> Normalisation {
    let c = mesh.surface_centroid();
    let r = mesh.positions.iter().map(|p| (*p - c).length()).fold(0.0, f64::max);
    Normalisation { center: c.to_array(), scale: if r > 0.0 { 1.0 / r } else { 1.0 } }
}

/// A normalised copy of `mesh` and the transform applied.
pub fn normalise(mesh: &Mesh) -> (Mesh, Normalisation) {
    let n = normalisation(mesh);
    let mut m = mesh.clone();
    m.transform(glam::DVec3::from(n.center), n.scale);
    (m, n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn unit_sphere_and_centred() {
        let m = Mesh::new(
            vec![
                DVec3::new(1.0, 1.0, 1.0),
                DVec3::new(3.0, 1.0, 1.0),
                DVec3::new(1.0, 5.0, 1.0),
                DVec3::new(1.0, 1.0, 3.0),
            ],
            vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        );
        let (n, _) = normalise(&m);
        assert!(n.surface_centroid().length() < 1e-12);
        let r = n.positions.iter().map(|p| p.length()).fold(0.0, f64::max);
        assert!((r - 1.0).abs() < 1e-12);
    }
}
