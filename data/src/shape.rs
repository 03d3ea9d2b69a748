//! An object of the zoo: a smooth map of the unit sphere onto a closed
//! surface (star-shaped or of revolution), a pose that puts it off-centre in
//! a generic orientation, and the icosphere level it is sampled at.

use crate::icosphere::icosphere;
use crate::radial::Radial;
use crate::revolution::Revolution;
use glam::{DQuat, DVec3};
use rdsr_formats::Mesh;

/// How the sphere is mapped onto the surface.
#[derive(Debug, Clone)]
pub enum Shape {
    Radial(Radial),
    Revolution(Revolution),
}

impl Shape {
    /// Surface point (in the shape's own frame) of the unit-sphere point `u`.
    pub fn point(&self, u: DVec3) -> DVec3 {
        match self {
            Shape::Radial(r) => r.point(u),
            Shape::Revolution(r) => r.point(u),
        }
    }
}

/// Placement: stretch along the shape's own axes, then rotate, then move.
/// Positive stretches keep the surface embedded and outward-oriented.
#[derive(Debug, Clone)]
pub struct Pose {
    pub stretch: DVec3,
    pub axis: DVec3,
    pub angle: f64,
    pub offset: DVec3,
}

impl Pose {
    /// World position of a point of the shape's frame.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        DQuat::from_axis_angle(self.axis.normalize(), self.angle) * (self.stretch * p) + self.offset
    }
}

/// One object of the zoo, written to `<category>/<name>.off`.
#[derive(Debug, Clone)]
pub struct Object {
    pub category: &'static str,
    pub name: &'static str,
    /// Icosphere subdivision level: 10 * 4^level + 2 vertices.
    pub level: u32,
    pub shape: Shape,
    pub pose: Pose,
}

impl Object {
    /// World position of the unit-sphere point `u`.
    pub fn map(&self, u: DVec3) -> DVec3 {
        self.pose.apply(self.shape.point(u))
    }

    /// The sampling sphere; its faces are the mesh's faces.
    pub fn sphere(&self) -> Mesh {
        icosphere(self.level)
    }

    /// The mesh: every icosphere vertex mapped onto the surface.
    pub fn mesh(&self) -> Mesh {
        let s = self.sphere();
        Mesh::new(s.positions.iter().map(|&u| self.map(u)).collect(), s.faces)
    }

    /// Outward normal of the smooth surface at the image of unit `u`, by
    /// central differences along two tangents (t1, t2, u) right-handed.
    pub fn smooth_normal(&self, u: DVec3) -> DVec3 {
        let t1 = u.any_orthonormal_vector();
        let t2 = u.cross(t1);
        let h = 1e-5;
        let at = |t: DVec3, s: f64| self.map((u + s * h * t).normalize());
        (at(t1, 1.0) - at(t1, -1.0)).cross(at(t2, 1.0) - at(t2, -1.0)).normalize_or_zero()
    }

    /// Centre from which the surface is star-shaped, if it is.
    pub fn star_centre(&self) -> Option<DVec3> {
        matches!(self.shape, Shape::Radial(_)).then(|| self.pose.apply(DVec3::ZERO))
    }

    /// File path relative to the output folder.
    pub fn path(&self) -> String {
        format!("{}/{}.off", self.category, self.name)
    }
}
