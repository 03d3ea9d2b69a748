//! Star-shaped surfaces: every unit direction `d` from the centre meets the
//! surface once, at `r(d) d`, so the mesh is a graph over the sphere (closed,
//! genus 0, never self-intersecting while r > 0). `r` is a smooth union of
//! convex parts that contain the centre, times Gaussian bumps and dents.

use glam::DVec3;

/// A convex solid containing the centre, known by its distance along a ray.
#[derive(Debug, Clone)]
pub enum Part {
    /// Ellipsoid centred at the origin with semi-axes (x, y, z).
    Ellipsoid(DVec3),
    /// Round cone (convex hull of two balls): radius `r0` at the origin,
    /// `r1` at `tip`. A limb, neck, tail or arm.
    Limb { tip: DVec3, r0: f64, r1: f64 },
    /// Toothed disc in the xy-plane with rounded rims (a superellipsoid of
    /// revolution, exponent 6): rim radius `radius * (1 + depth * wave)` with
    /// `wave` a smoothed square wave of `teeth` periods, half-thickness `half`.
    Gear { radius: f64, half: f64, teeth: u32, depth: f64 },
}

impl Part {
    /// Distance from the origin to the part's boundary along the unit direction `d`.
    pub fn exit(&self, d: DVec3) -> f64 {
        match *self {
            Part::Ellipsoid(axes) => 1.0 / (d / axes).length(),
            Part::Limb { tip, r0, r1 } => {
                // Bisection on the sign of the exact distance: the solid is
                // convex and holds the origin, so inside is an interval [0, t).
                let (mut lo, mut hi) = (0.0, tip.length() + r0.max(r1) + 1e-9);
                for _ in 0..52 {
                    let mid = 0.5 * (lo + hi);
                    if round_cone(mid * d, tip, r0, r1) < 0.0 {
                        lo = mid
                    } else {
                        hi = mid
                    }
                }
                0.5 * (lo + hi)
            }
            Part::Gear { radius, half, teeth, depth } => {
                let alpha = d.y.atan2(d.x);
                let s = 3.0; // wave sharpness: tanh(s cos) is close to a square wave
                let wave = (s * (teeth as f64 * alpha).cos()).tanh() / s.tanh();
                let rim = radius * (1.0 + depth * wave);
                let rho2 = d.x * d.x + d.y * d.y;
                (rho2.powi(3) / rim.powi(6) + (d.z / half).powi(6)).powf(-1.0 / 6.0)
            }
        }
    }
}

/// Signed distance to the round cone from a ball of radius `r1` at the
/// origin to one of radius `r2` at `b` (Inigo Quilez's exact formula).
fn round_cone(p: DVec3, b: DVec3, r1: f64, r2: f64) -> f64 {
    let l2 = b.length_squared();
    let rr = r1 - r2;
    let a2 = l2 - rr * rr;
    let il2 = 1.0 / l2;
    let y = p.dot(b);
    let z = y - l2;
    let x2 = (p * l2 - b * y).length_squared();
    let (y2, z2) = (y * y * l2, z * z * l2);
    let k = rr.signum() * rr * rr * x2;
    if z.signum() * a2 * z2 > k {
        return (x2 + z2).sqrt() * il2 - r2;
    }
    if y.signum() * a2 * y2 < k {
        return (x2 + y2).sqrt() * il2 - r1;
    }
    ((x2 * a2 * il2).sqrt() + y * rr) * il2 - r1
}

/// A Gaussian bump (height > 0) or dent (height < 0) of the radius around
/// `dir`, of angular standard deviation `width` (radians); `height` is the
/// relative change of the radius at its centre, in log scale.
#[derive(Debug, Clone)]
pub struct Bump {
    pub dir: DVec3,
    pub width: f64,
    pub height: f64,
}

/// A reparametrisation of the sphere that pulls directions towards `axis`
/// (within the angle `reach`) so that a thin limb there gets more vertices:
/// near the axis angles shrink by `gain`, the map is C1 and monotone, and
/// directions farther than `reach` do not move.
#[derive(Debug, Clone)]
pub struct Warp {
    pub axis: DVec3,
    pub reach: f64,
    pub gain: f64,
}

impl Warp {
    /// Inner fraction of `reach` that is scaled uniformly by 1 / gain.
    const KNEE: f64 = 0.6;

    /// The warped direction of unit `u`.
    pub fn apply(&self, u: DVec3) -> DVec3 {
        let a = self.axis.normalize();
        let theta = u.dot(a).clamp(-1.0, 1.0).acos();
        if theta >= self.reach || theta < 1e-12 {
            return u;
        }
        let t = theta / self.reach;
        let c = 1.0 / self.gain;
        let x = ((t - Self::KNEE) / (1.0 - Self::KNEE)).clamp(0.0, 1.0);
        let smooth = x * x * (3.0 - 2.0 * x);
        let theta2 = self.reach * t * (c + (1.0 - c) * smooth);
        let side = (u - a * u.dot(a)).normalize();
        a * theta2.cos() + side * theta2.sin()
    }
}

/// A star-shaped surface about the origin.
#[derive(Debug, Clone)]
pub struct Radial {
    pub parts: Vec<Part>,
    /// Fillet size where parts meet (log-sum-exp temperature, length units).
    pub blend: f64,
    pub bumps: Vec<Bump>,
    /// Applied in order to each sphere direction before `radius`.
    pub warps: Vec<Warp>,
}

impl Radial {
    /// Radius along unit `d`: smooth maximum of the parts, scaled by the bumps.
    pub fn radius(&self, d: DVec3) -> f64 {
        let exits: Vec<f64> = self.parts.iter().map(|p| p.exit(d)).collect();
        let m = exits.iter().cloned().fold(f64::MIN, f64::max);
        let union = if exits.len() == 1 {
            m
        } else {
            m + self.blend * exits.iter().map(|e| ((e - m) / self.blend).exp()).sum::<f64>().ln()
        };
        let log_scale: f64 =
            self.bumps.iter().map(|b| b.height * (-(1.0 - d.dot(b.dir)) / (b.width * b.width)).exp()).sum();
        union * log_scale.exp()
    }

    /// The warped direction of a sphere point.
    pub fn direction(&self, u: DVec3) -> DVec3 {
        self.warps.iter().fold(u, |d, w| w.apply(d))
    }

    /// Surface point of the sphere point `u`.
    pub fn point(&self, u: DVec3) -> DVec3 {
        let d = self.direction(u);
        self.radius(d) * d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exits_of_simple_parts() {
        let e = Part::Ellipsoid(DVec3::new(2.0, 1.0, 0.5));
        assert!((e.exit(DVec3::X) - 2.0).abs() < 1e-12);
        assert!((e.exit(DVec3::Z) - 0.5).abs() < 1e-12);
        let l = Part::Limb { tip: DVec3::new(0.0, 0.0, 2.0), r0: 0.5, r1: 0.25 };
        assert!((l.exit(DVec3::Z) - 2.25).abs() < 1e-9);
        assert!((l.exit(-DVec3::Z) - 0.5).abs() < 1e-9);
        assert!((l.exit(DVec3::X) - 0.5).abs() < 0.01);
        let g = Part::Gear { radius: 1.0, half: 0.2, teeth: 8, depth: 0.1 };
        assert!((g.exit(DVec3::X) - 1.1).abs() < 1e-9);
        assert!((g.exit(DVec3::Z) - 0.2).abs() < 1e-9);
    }

    #[test]
    fn warp_is_monotone_and_local() {
        let w = Warp { axis: DVec3::Z, reach: 0.5, gain: 3.0 };
        let mut last = -1.0;
        for i in 0..=200 {
            let th = 0.6 * i as f64 / 200.0;
            let u = DVec3::new(th.sin(), 0.0, th.cos());
            let v = w.apply(u);
            let th2 = v.z.clamp(-1.0, 1.0).acos();
            assert!(th2 > last && v.y.abs() < 1e-12 && (v.length() - 1.0).abs() < 1e-12);
            if th >= 0.5 {
                assert!((th2 - th).abs() < 1e-12);
            }
            last = th2;
        }
    }
}
