//! The train/val/test split: per category, of objects (never of views).
//!
//! Objects of a category are ordered by `SHA-256(seed, object id)` and each
//! is dealt to the split that is furthest below its quota. Quotas are
//! `round(fraction x n)` for val and test (at least one each once a category
//! has three objects) and the rest for train: the Princeton categories of
//! 20 objects give exactly 16/2/2. Assignments already recorded (in
//! `OUT/split.json`) are kept, so adding objects never moves an existing one;
//! only new objects are dealt, against the quotas of the grown category.

use crate::config::SplitConfig;
use rdsr_formats::hash::seeded_u64;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// `OUT/split.json`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SplitFile {
    pub schema_version: u32,
    pub seed: u64,
    /// object id -> split.
    pub assignments: BTreeMap<String, String>,
}

/// Target counts (train, val, test) for a category of `n` objects.
pub fn quotas(n: usize, cfg: &SplitConfig) -> [usize; 3] {
    let at_least = |f: f64| {
        let q = (f * n as f64).round() as usize;
        if n >= 3 && f > 0.0 {
            q.max(1)
        } else {
            q
        }
    };
    let val = at_least(cfg.val);
    let test = at_least(cfg.test).min(n - val.min(n));
    let val = val.min(n);
    [n - val - test, val, test]
}

/// Assigns every `(object, category)`, keeping the assignments of `previous`.
pub fn assign(objects: &[(String, String)], cfg: &SplitConfig, previous: &SplitFile) -> SplitFile {
    let mut by_cat: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for (o, c) in objects {
        by_cat.entry(c.as_str()).or_default().push(o.as_str());
    }
    let mut assignments = BTreeMap::new();
    for (_cat, mut objs) in by_cat {
        let q = quotas(objs.len(), cfg);
        let mut counts = [0usize; 3];
        let mut fresh = Vec::new();
        for o in &objs {
            match previous.assignments.get(*o).and_then(|s| SPLITS.iter().position(|x| x == s)) {
                Some(k) => {
                    counts[k] += 1;
                    assignments.insert(o.to_string(), SPLITS[k].to_string());
                }
                None => fresh.push(*o),
            }
        }
        objs.retain(|o| fresh.contains(o));
        objs.sort_by_key(|o| (seeded_u64(cfg.seed, o), o.to_string()));
        for o in objs {
            // Largest deficit relative to the quota; ties go to train, val, test.
            let k = (0..3).max_by_key(|&k| (q[k] as i64 - counts[k] as i64, -(k as i64))).unwrap();
            counts[k] += 1;
            assignments.insert(o.to_string(), SPLITS[k].to_string());
        }
    }
    SplitFile { schema_version: rdsr_formats::meta::SCHEMA_VERSION, seed: cfg.seed, assignments }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> SplitConfig {
        SplitConfig { seed: 7, train: 0.8, val: 0.1, test: 0.1 }
    }

    fn count(s: &SplitFile, split: &str) -> usize {
        s.assignments.values().filter(|v| *v == split).count()
    }

    #[test]
    fn exact_quotas_per_category() {
        let objs: Vec<_> = (0..40).map(|i| (format!("o{i}"), if i < 20 { "a" } else { "b" }.to_string())).collect();
        let s = assign(&objs, &cfg(), &SplitFile::default());
        assert_eq!((count(&s, "train"), count(&s, "val"), count(&s, "test")), (32, 4, 4));
        assert_eq!(quotas(3, &cfg()), [1, 1, 1]);
        assert_eq!(quotas(2, &cfg()), [2, 0, 0]);
        assert_eq!(quotas(20, &cfg()), [16, 2, 2]);
    }

    #[test]
    fn seeded_and_stable_when_objects_are_added() {
        let objs: Vec<_> = (0..20).map(|i| (format!("o{i}"), "a".to_string())).collect();
        let s1 = assign(&objs, &cfg(), &SplitFile::default());
        let s1b = assign(&objs, &cfg(), &SplitFile::default());
        assert_eq!(s1, s1b);
        let other = assign(&objs, &SplitConfig { seed: 8, ..cfg() }, &SplitFile::default());
        assert_ne!(s1.assignments, other.assignments);
        let mut more = objs.clone();
        more.extend((20..30).map(|i| (format!("o{i}"), "a".to_string())));
        let s2 = assign(&more, &cfg(), &s1);
        for (o, sp) in &s1.assignments {
            assert_eq!(&s2.assignments[o], sp);
        }
        assert_eq!((count(&s2, "train"), count(&s2, "val"), count(&s2, "test")), (24, 3, 3));
    }
}
