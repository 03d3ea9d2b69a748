//! The catalogue: 15 objects in 5 categories, each a deterministic function
//! of a few numbers and a seed, and the writer of the `<category>/<name>.off` files.

use crate::profile::Profile;
use crate::radial::{Bump, Part, Radial, Warp};
use crate::revolution::{Revolution, Ribs};
use crate::shape::{Object, Pose, Shape};
use glam::DVec3;
use rdsr_formats::rng::SplitMix64;
use std::f64::consts::{PI, TAU};
use std::path::{Path, PathBuf};

/// Every object of the zoo, in file order.
pub fn zoo() -> Vec<Object> {
    vec![
        blob("lumpy", 11, 14, 0.5),
        blob("pitted", 12, 14, -0.6),
        blob("knobbly", 13, 24, 0.0),
        vase("amphora", 21, AMPHORA),
        vase("bottle", 22, BOTTLE),
        vase("urn", 23, URN),
        fourleg(
            "dog",
            31,
            Animal {
                body: DVec3::new(0.95, 0.36, 0.32),
                feet: [0.55, -1.05, 0.36],
                leg: 0.085,
                head: [1.2, 0.6],
                tail: [-1.35, 0.35],
            },
        ),
        fourleg(
            "horse",
            32,
            Animal {
                body: DVec3::new(0.9, 0.38, 0.3),
                feet: [0.6, -1.4, 0.36],
                leg: 0.08,
                head: [1.2, 1.05],
                tail: [-1.3, -0.15],
            },
        ),
        fourleg(
            "dachshund",
            33,
            Animal {
                body: DVec3::new(1.25, 0.3, 0.28),
                feet: [0.6, -0.78, 0.34],
                leg: 0.075,
                head: [1.3, 0.75],
                tail: [-1.6, 0.25],
            },
        ),
        starfish("starfish", 41, 5, 0.2, 0.0),
        starfish("brittlestar", 42, 6, 0.09, 0.25),
        gear("gear", 43, 12),
        fruit(
            "pumpkin",
            51,
            PUMPKIN,
            Ribs { count: 10, depth: 0.12, sharpness: 2.0, from: 0.16, to: 0.92, twist: 0.0 },
        ),
        fruit(
            "calabash",
            54,
            CALABASH,
            Ribs { count: 8, depth: 0.05, sharpness: 1.5, from: 0.08, to: 0.92, twist: 0.8 },
        ),
        fruit("acorn", 53, ACORN, Ribs { count: 18, depth: 0.05, sharpness: 1.0, from: 0.05, to: 0.36, twist: 0.0 }),
    ]
}

/// Checks every object and writes it to `out/<category>/<name>.off`
/// (atomically); fails before writing an object that fails a check.
pub fn write_zoo(out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for obj in zoo() {
        let mesh = obj.mesh();
        let problems = crate::check::check(&obj, &mesh).problems();
        anyhow::ensure!(problems.is_empty(), "{} fails its checks: {}", obj.path(), problems.join("; "));
        let path = out.join(obj.path());
        rdsr_formats::atomic::write_atomic_with(&path, |f| rdsr_formats::off::write_off(&mesh, f))?;
        paths.push(path);
    }
    Ok(paths)
}

/// An off-centre, non-unit, generically rotated pose from `seed`; `squash`
/// makes the shape's y axis shorter, so that round shapes get distinct principal axes.
fn pose(seed: u64, squash: f64) -> Pose {
    let mut s = SplitMix64::mixed(seed ^ 0x5053_4f50);
    let scale = s.range(0.6, 1.6);
    let axis = unit(&mut s);
    let angle = s.range(0.4, 1.0);
    let offset = DVec3::new(s.range(-0.4, 0.4), s.range(-0.4, 0.4), s.range(-0.4, 0.4));
    Pose { stretch: DVec3::new(1.0, squash, 1.0) * scale, axis, angle, offset }
}

/// A direction uniform on the unit sphere.
fn unit(s: &mut SplitMix64) -> DVec3 {
    let z = s.range(-1.0, 1.0);
    let phi = s.range(0.0, TAU);
    let r = (1.0 - z * z).sqrt();
    DVec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Ellipsoid with `count` Gaussian bumps and dents of varied size; `bias`
/// in [-1, 1] leans the heights towards bumps (+) or dents (-).
fn blob(name: &'static str, seed: u64, count: usize, bias: f64) -> Object {
    let mut s = SplitMix64::mixed(seed);
    let bumps = (0..count)
        .map(|_| {
            let dir = unit(&mut s);
            let width = s.range(0.15, 0.4);
            let sign = if s.next_f64() < 0.5 * (1.0 + bias) { 1.0 } else { -1.0 };
            // Height proportional to width keeps the slopes (height / width) moderate.
            let height = sign * s.range(0.8, 1.2) * width;
            Bump { dir, width, height }
        })
        .collect();
    let body = Part::Ellipsoid(DVec3::new(1.35, 1.0, 0.75));
    let shape = Shape::Radial(Radial { parts: vec![body], blend: 0.0, bumps, warps: vec![] });
    Object { category: "blob", name, level: 4, shape, pose: pose(seed, 0.95) }
}

/// Meridian of an amphora: mouth dimple, lip, neck, shoulder, ridged belly, foot.
const AMPHORA: &[[f64; 2]] = &[
    [0.0, 0.86],
    [0.18, 0.88],
    [0.3, 1.0],
    [0.35, 0.95],
    [0.26, 0.88],
    [0.2, 0.72],
    [0.21, 0.56],
    [0.42, 0.42],
    [0.58, 0.22],
    [0.64, 0.08],
    [0.6, 0.02],
    [0.64, -0.04],
    [0.6, -0.22],
    [0.44, -0.52],
    [0.24, -0.76],
    [0.2, -0.84],
    [0.36, -0.94],
    [0.36, -1.0],
    [0.0, -1.0],
];
/// Meridian of a bottle: rim, long neck with a collar, round shoulder, grooved body, punted base.
const BOTTLE: &[[f64; 2]] = &[
    [0.0, 1.22],
    [0.12, 1.24],
    [0.16, 1.3],
    [0.17, 1.22],
    [0.13, 1.12],
    [0.13, 0.9],
    [0.17, 0.84],
    [0.13, 0.78],
    [0.16, 0.58],
    [0.38, 0.42],
    [0.44, 0.2],
    [0.44, 0.0],
    [0.4, -0.06],
    [0.44, -0.12],
    [0.44, -0.4],
    [0.4, -0.46],
    [0.44, -0.52],
    [0.44, -0.9],
    [0.42, -1.0],
    [0.2, -0.96],
    [0.0, -0.84],
];
/// Meridian of an urn: flared lip, short neck, banded wide body, stepped foot.
const URN: &[[f64; 2]] = &[
    [0.0, 0.74],
    [0.3, 0.76],
    [0.52, 0.9],
    [0.56, 0.84],
    [0.38, 0.72],
    [0.34, 0.58],
    [0.56, 0.5],
    [0.74, 0.36],
    [0.7, 0.3],
    [0.8, 0.18],
    [0.84, 0.0],
    [0.78, -0.08],
    [0.8, -0.16],
    [0.66, -0.4],
    [0.34, -0.6],
    [0.24, -0.7],
    [0.4, -0.8],
    [0.38, -0.9],
    [0.46, -0.94],
    [0.46, -1.0],
    [0.0, -1.0],
];

/// Surface of revolution of a meridian, no ribs.
fn vase(name: &'static str, seed: u64, meridian: &[[f64; 2]]) -> Object {
    let shape = Shape::Revolution(Revolution { profile: Profile::new(meridian), ribs: None });
    Object { category: "vase", name, level: 5, shape, pose: pose(seed, 0.85) }
}

/// A four-legged animal, in its own frame: x forward, y up, z to its left.
struct Animal {
    /// Body ellipsoid semi-axes.
    body: DVec3,
    /// Front-right foot (x, y, z); the others are mirrored in x and z.
    feet: [f64; 3],
    /// Leg radius at the foot (2.5 times that at the hip).
    leg: f64,
    /// Head tip (x, y).
    head: [f64; 2],
    /// Tail tip (x, y).
    tail: [f64; 2],
}

/// Body ellipsoid with four tapered legs, a neck ending in a head with a
/// muzzle, and a tail, all round cones from the centre, smoothly united;
/// the sphere is warped so that the limbs get more vertices.
fn fourleg(name: &'static str, seed: u64, a: Animal) -> Object {
    let [fx, fy, fz] = a.feet;
    let head = DVec3::new(a.head[0], a.head[1], 0.0);
    let tail = DVec3::new(a.tail[0], a.tail[1], 0.0);
    let mut parts = vec![Part::Ellipsoid(a.body)];
    let mut tips = vec![head, tail];
    for (sx, sz) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let foot = DVec3::new(sx * fx, fy, sz * fz);
        parts.push(Part::Limb { tip: foot, r0: 2.5 * a.leg, r1: a.leg });
        tips.push(foot);
    }
    parts.push(Part::Limb { tip: head, r0: 0.22, r1: 0.15 });
    parts.push(Part::Limb { tip: head + DVec3::new(0.2, -0.1, 0.0), r0: 0.12, r1: 0.08 });
    parts.push(Part::Limb { tip: tail, r0: 0.1, r1: 0.035 });
    let warps = limb_warps(&tips, 2.0);
    let shape = Shape::Radial(Radial { parts, blend: 0.05, bumps: vec![], warps });
    Object { category: "fourleg", name, level: 5, shape, pose: pose(seed, 1.0) }
}

/// One warp per limb direction, reaching at most halfway to the nearest other one.
fn limb_warps(tips: &[DVec3], gain: f64) -> Vec<Warp> {
    tips.iter()
        .map(|&a| {
            let nearest = tips.iter().filter(|&&b| b != a).map(|b| a.angle_between(*b)).fold(PI, f64::min);
            Warp { axis: a.normalize(), reach: (0.45 * nearest).min(0.6), gain }
        })
        .collect()
}

/// Flattened disc with `arms` tapered arms of slightly unequal length,
/// alternately tilted up and down by `tilt`, with fillets between them;
/// thin arms (small `root` radius) get warps.
fn starfish(name: &'static str, seed: u64, arms: usize, root: f64, tilt: f64) -> Object {
    let mut s = SplitMix64::mixed(seed);
    let tips: Vec<DVec3> = (0..arms)
        .map(|k| {
            let a = TAU * k as f64 / arms as f64 + s.range(-0.08, 0.08);
            let len = if k == 0 { 1.15 } else { s.range(0.85, 1.0) };
            let z = if k % 2 == 0 { tilt } else { -tilt };
            DVec3::new(len * a.cos(), len * a.sin(), z)
        })
        .collect();
    let mut parts = vec![Part::Ellipsoid(DVec3::new(0.4, 0.4, 0.15))];
    parts.extend(tips.iter().map(|&tip| Part::Limb { tip, r0: root, r1: 0.04 }));
    let warps = if root < 0.15 { limb_warps(&tips, 2.0) } else { vec![] };
    let shape = Shape::Radial(Radial { parts, blend: 0.04, bumps: vec![], warps });
    Object { category: "star", name, level: 5, shape, pose: pose(seed, 1.0) }
}

/// Toothed disc with a hub and a dimpled axle on both faces.
fn gear(name: &'static str, seed: u64, teeth: u32) -> Object {
    let parts = vec![
        Part::Gear { radius: 1.0, half: 0.16, teeth, depth: 0.1 },
        Part::Gear { radius: 0.38, half: 0.34, teeth: 0, depth: 0.0 },
    ];
    let bumps =
        vec![Bump { dir: DVec3::Z, width: 0.12, height: -0.25 }, Bump { dir: -DVec3::Z, width: 0.12, height: -0.25 }];
    let shape = Shape::Radial(Radial { parts, blend: 0.03, bumps, warps: vec![] });
    Object { category: "star", name, level: 5, shape, pose: pose(seed, 0.9) }
}

/// Meridian of a pumpkin: stem, dimpled top, oblate lobed body, dimpled base.
const PUMPKIN: &[[f64; 2]] = &[
    [0.0, 0.66],
    [0.08, 0.66],
    [0.1, 0.58],
    [0.08, 0.46],
    [0.09, 0.36],
    [0.16, 0.32],
    [0.4, 0.38],
    [0.72, 0.32],
    [0.94, 0.12],
    [1.0, -0.1],
    [0.86, -0.32],
    [0.5, -0.4],
    [0.16, -0.34],
    [0.0, -0.33],
];
/// Meridian of a bottle gourd: short stem, small upper bulb, waist, large lower bulb.
const CALABASH: &[[f64; 2]] = &[
    [0.0, 1.25],
    [0.05, 1.25],
    [0.06, 1.15],
    [0.1, 1.05],
    [0.3, 0.9],
    [0.36, 0.7],
    [0.28, 0.5],
    [0.2, 0.35],
    [0.32, 0.15],
    [0.6, -0.1],
    [0.66, -0.4],
    [0.56, -0.72],
    [0.3, -0.86],
    [0.0, -0.86],
];
/// Meridian of an acorn: stalk, scaly cup whose rim overhangs the nut, pointed nut.
const ACORN: &[[f64; 2]] = &[
    [0.0, 0.92],
    [0.04, 0.92],
    [0.05, 0.8],
    [0.14, 0.7],
    [0.42, 0.62],
    [0.58, 0.42],
    [0.6, 0.28],
    [0.5, 0.2],
    [0.46, 0.1],
    [0.5, -0.1],
    [0.44, -0.4],
    [0.28, -0.66],
    [0.08, -0.84],
    [0.0, -0.88],
];

/// Ribbed surface of revolution.
fn fruit(name: &'static str, seed: u64, meridian: &[[f64; 2]], ribs: Ribs) -> Object {
    let shape = Shape::Revolution(Revolution { profile: Profile::new(meridian), ribs: Some(ribs) });
    Object { category: "fruit", name, level: 5, shape, pose: pose(seed, 0.88) }
}
