//! One object of `data/example` through the real stages, for the test
//! crates that need rendered shards (train, infer). Included by their
//! `tests/common/mod.rs` with `#[path]`: a test-support crate of its own
//! would be one more crate to build for four lines of calls.

use std::path::{Path, PathBuf};

/// Renders `data/example/<category>/<name>.off` through the prep, views,
/// sketch and render stages into `out` (emptied first) and writes the
/// manifest, so `out` is an OUT folder (the object dealt to whatever split
/// the list gives); returns the object's shard.
pub fn render_example(out: &Path, category: &str, name: &str) -> PathBuf {
    let _ = std::fs::remove_dir_all(out);
    let col = out.join("collection");
    std::fs::create_dir_all(col.join(category)).unwrap();
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/example");
    std::fs::copy(example.join(category).join(format!("{name}.off")), col.join(category).join(format!("{name}.off")))
        .unwrap();
    let cfg = rdsr_prep::config::PrepConfig::default();
    let list = rdsr_prep::cli::list(&col, out, &cfg).unwrap();
    let c = rdsr_prep::collection::Collection::open(&col).unwrap();
    let entry = &list.objects[0];
    rdsr_prep::object::prep_object(&c, entry, &cfg, out, true).unwrap();
    rdsr_prep::object::views_object(entry, &cfg, out).unwrap();
    rdsr_npr::stage::sketch::sketch_object(entry, out, &rdsr_npr::lines::config::NprConfig::default()).unwrap();
    let shard = rdsr_npr::stage::render::render_object(entry, out).unwrap();
    rdsr_npr::stage::manifest::write_manifest(out, serde_json::json!({"test": true})).unwrap();
    shard
}
