//! Surfaces of revolution about the z axis, optionally with ribs: the sphere
//! point at polar angle phi and azimuth alpha goes to the meridian point at
//! arc-length fraction phi / pi, turned by alpha, its distance from the axis
//! scaled by a positive rib factor. Each half-plane of constant alpha holds
//! a horizontally scaled copy of the (simple) meridian, so the surface is
//! embedded; ribs fade out before the poles so the poles stay smooth.

use crate::profile::Profile;
use glam::{DVec2, DVec3};
use std::f64::consts::PI;

/// Ribs: narrow grooves between broad lobes, `count` around the axis.
#[derive(Debug, Clone)]
pub struct Ribs {
    pub count: u32,
    /// Relative depth of a groove (0..1).
    pub depth: f64,
    /// Groove narrowness (larger = narrower grooves, broader lobes).
    pub sharpness: f64,
    /// Arc-length fractions of the meridian where ribs fade in and out.
    pub from: f64,
    pub to: f64,
    /// Rotation of the ribs from top to bottom (radians); only for meridians
    /// whose height decreases monotonically, where any positive scaling of
    /// the half-plane curves stays embedded.
    pub twist: f64,
}

impl Ribs {
    /// Scale of the distance from the axis at arc-length fraction `s`, azimuth `alpha`.
    pub fn factor(&self, s: f64, alpha: f64) -> f64 {
        let ramp = 0.08;
        let step = |x: f64| {
            let x = x.clamp(0.0, 1.0);
            x * x * (3.0 - 2.0 * x)
        };
        let fade = step((s - self.from) / ramp) * step((self.to - s) / ramp);
        let x = self.count as f64 * (alpha + self.twist * s);
        1.0 - self.depth * fade * (-self.sharpness * (1.0 + x.cos())).exp()
    }
}

/// A (ribbed) surface of revolution.
#[derive(Debug, Clone)]
pub struct Revolution {
    pub profile: Profile,
    pub ribs: Option<Ribs>,
}

impl Revolution {
    /// Surface point of the unit-sphere point `u` (+z = top of the meridian).
    pub fn point(&self, u: DVec3) -> DVec3 {
        let s = u.z.clamp(-1.0, 1.0).acos() / PI;
        let m = self.profile.at(s);
        let alpha = u.y.atan2(u.x);
        let rho = m.x * self.ribs.as_ref().map_or(1.0, |r| r.factor(s, alpha));
        DVec3::new(rho * alpha.cos(), rho * alpha.sin(), m.y)
    }

    /// The surface's curve in the half-plane of azimuth `alpha`, as (distance from the axis, height) at `n + 1` points.
    pub fn meridian(&self, alpha: f64, n: usize) -> Vec<DVec2> {
        (0..=n)
            .map(|i| {
                let s = i as f64 / n as f64;
                let m = self.profile.at(s);
                DVec2::new(m.x * self.ribs.as_ref().map_or(1.0, |r| r.factor(s, alpha)), m.y)
            })
            .collect()
    }
}
