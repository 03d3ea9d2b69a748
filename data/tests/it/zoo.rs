//! The committed example zoo (data/example) against the generator: every
//! file passes the checks the pipeline relies on, and regenerating it gives
//! the same bytes.

use rdsr_data::check::{check, MIN_ANGLE_DEG, MIN_CONCAVE_FRACTION};
use rdsr_data::zoo;
use rdsr_formats::off::parse_off;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn example() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/example"))
}

/// Every `.off` file under `dir`, relative to it.
fn off_files(dir: &Path) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for cat in std::fs::read_dir(dir).unwrap() {
        let cat = cat.unwrap().path();
        if cat.is_dir() {
            for f in std::fs::read_dir(&cat).unwrap() {
                let f = f.unwrap().path();
                if f.extension().is_some_and(|e| e == "off") {
                    out.insert(f.strip_prefix(dir).unwrap().to_string_lossy().replace('\\', "/"));
                }
            }
        }
    }
    out
}

#[test]
fn committed_meshes_pass_every_check() {
    // Thresholds the issue asks for: a few percent concave, nothing degenerate.
    const { assert!(MIN_CONCAVE_FRACTION >= 0.03 && MIN_ANGLE_DEG > 0.0) };
    for obj in zoo() {
        let bytes = std::fs::read(example().join(obj.path())).unwrap();
        let mesh = parse_off(&bytes, &obj.path()).unwrap();
        let r = check(&obj, &mesh);
        let t = &r.topology;
        assert!(t.closed && t.edge_manifold && t.components == 1 && t.genus == Some(0), "{}: {t:?}", obj.path());
        assert_eq!(t.inconsistently_oriented_edges, 0, "{}", obj.path());
        assert!(r.volume > 0.0 && r.min_smooth_dot > 0.0 && r.min_angle_deg >= MIN_ANGLE_DEG, "{}: {r:?}", obj.path());
        if let Some(d) = r.min_radial_dot {
            assert!(d > 0.0, "{}: {r:?}", obj.path());
        }
        assert!(r.concave_fraction >= MIN_CONCAVE_FRACTION, "{}: {r:?}", obj.path());
        assert_eq!(r.problems(), Vec::<String>::new(), "{}", obj.path());
    }
}

#[test]
fn zoo_is_large_and_varied_enough() {
    let objs = zoo();
    let categories: BTreeSet<&str> = objs.iter().map(|o| o.category).collect();
    assert!(objs.len() >= 12 && categories.len() >= 4, "{} objects in {categories:?}", objs.len());
    for c in &categories {
        assert!(objs.iter().filter(|o| o.category == *c).count() >= 3, "{c}");
    }
    // Names become object ids `<category>-<name>`: lower case, no dots or dashes.
    let paths: BTreeSet<String> = objs.iter().map(|o| o.path()).collect();
    assert_eq!(paths.len(), objs.len());
    for o in &objs {
        for s in [o.category, o.name] {
            assert!(s.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit()), "{s}");
        }
    }
}

#[test]
fn meshes_are_off_centre_and_not_unit_sized() {
    for obj in zoo() {
        let m = obj.mesh();
        let c = m.surface_centroid();
        let radius = m.positions.iter().map(|p| (*p - c).length()).fold(0.0, f64::max);
        assert!(c.length() > 0.05 && (radius - 1.0).abs() > 0.05, "{}: centroid {c}, radius {radius}", obj.path());
    }
}

#[test]
fn regenerating_gives_the_committed_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let written = rdsr_data::write_zoo(dir.path()).unwrap();
    assert_eq!(written.len(), zoo().len());
    let expected: BTreeSet<String> = zoo().iter().map(|o| o.path()).collect();
    assert_eq!(off_files(dir.path()), expected);
    // No stale or missing files in the committed folder either.
    assert_eq!(off_files(&example()), expected);
    let mut total = 0;
    for p in &expected {
        let new = std::fs::read(dir.path().join(p)).unwrap();
        let old = std::fs::read(example().join(p)).unwrap();
        assert!(new == old, "{p} differs from the committed file: rerun rdsr-zoo --out data/example");
        total += old.len();
    }
    assert!(total < 10 * 1024 * 1024, "example zoo is {total} bytes");
}
