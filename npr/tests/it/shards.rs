//! The sketch and render stages end to end on one example object: the
//! shard's layout (keys, member order with the sketch, sample count),
//! byte-identical sketches and shards across runs and thread counts, and
//! corrupt shards reported with file and sample.

use rdsr_formats::shard::{for_each_sample, read_shard, MEMBERS};
use rdsr_formats::stage::ObjectList;
use rdsr_npr::lines::config::NprConfig;
use rdsr_npr::stage::render::{render_object, sketches_path};
use rdsr_npr::stage::sketch::sketch_object;
use rdsr_prep::collection::Collection;
use rdsr_prep::config::PrepConfig;
use std::path::{Path, PathBuf};

/// Prepares, sketches and renders the collection `tmp_col` (one object) into `out` with `threads` workers.
fn render_example(tmp_col: &Path, out: &Path, threads: usize) -> PathBuf {
    let cfg = PrepConfig::default();
    let list = rdsr_prep::cli::list(tmp_col, out, &cfg).unwrap();
    let col = Collection::open(tmp_col).unwrap();
    let entry = &list.objects[0];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        rdsr_prep::object::prep_object(&col, entry, &cfg, out, true).unwrap();
        rdsr_prep::object::views_object(entry, &cfg, out).unwrap();
        sketch_object(entry, out, &NprConfig::default()).unwrap();
        render_object(entry, out).unwrap()
    })
}

#[test]
fn shard_layout_determinism_and_corruption() {
    let dir = tempfile::tempdir().unwrap();
    // One object of the example data, in a collection both runs share (the
    // collection path is recorded in the samples).
    let col = dir.path().join("collection");
    std::fs::create_dir_all(col.join("blob")).unwrap();
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/example");
    std::fs::copy(example.join("blob/lumpy.off"), col.join("blob/lumpy.off")).unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let sa = render_example(&col, &a, 1);
    let sb = render_example(&col, &b, 2);
    let bytes = std::fs::read(&sa).unwrap();
    assert!(bytes == std::fs::read(&sb).unwrap(), "shards differ across runs / thread counts");
    let sketches = |o: &Path| std::fs::read(sketches_path(o, "blob-lumpy")).unwrap();
    assert!(sketches(&a) == sketches(&b), "sketches differ across runs / thread counts");

    // Layout: 3 levels x 36 views, keys in order, members in DESIGN order.
    let samples = read_shard(&sa).unwrap();
    assert_eq!(samples.len(), 108);
    assert_eq!(samples[0].key, "blob-lumpy_l0_v00");
    assert_eq!(samples[107].key, "blob-lumpy_l2_v35");
    for s in &samples {
        let exts: Vec<&str> = s.members.iter().map(|(e, _)| e.as_str()).collect();
        assert_eq!(exts, MEMBERS.to_vec(), "{}", s.key);
        let d = s.decode(&sa).unwrap();
        assert_eq!((d.width, d.height), (128, 128));
        assert_eq!(d.silhouettes[0], d.mask);
        assert!(d.mask.iter().all(|&v| v == 0 || v == 255));
        // Background is black in the normal map and 0 in depth.
        for k in 0..d.mask.len() {
            let bg = d.mask[k] == 0;
            assert_eq!(bg, d.depth[k] == 0);
            assert_eq!(bg, d.normal[3 * k..3 * k + 3] == [0, 0, 0]);
        }
        assert_eq!(d.meta.key, s.key);
        // A binary sketch with lines, and its lines on or next to the object.
        assert!(d.meta.has_sketch);
        let sketch = d.sketch.as_ref().expect("sketch member");
        assert!(sketch.iter().all(|&v| v == 0 || v == 255));
        let lines: Vec<usize> = (0..sketch.len()).filter(|&k| sketch[k] != 0).collect();
        assert!(lines.len() > 100, "{}: {} line pixels", s.key, lines.len());
        let near_mask = |k: usize| {
            let (x, y) = ((k % 128) as i64, (k / 128) as i64);
            (-2..=2).any(|dy| {
                (-2..=2).any(|dx| {
                    let (u, v) = (x + dx, y + dy);
                    (0..128).contains(&u) && (0..128).contains(&v) && d.mask[(v * 128 + u) as usize] != 0
                })
            })
        };
        assert!(lines.iter().all(|&k| near_mask(k)), "{}: a line pixel far from the object", s.key);
    }

    // The manifest round trip, with hash verification.
    let list = ObjectList::read(&a).unwrap();
    rdsr_npr::stage::manifest::write_manifest(&a, serde_json::json!({})).unwrap();
    let n = for_each_sample(&a.join("shards"), None, true, |_| {}).unwrap();
    assert_eq!(n, 108);
    let rel = format!("shards/{}/blob-lumpy.tar", list.objects[0].split);

    // A wrong hash in the manifest names the shard.
    std::fs::write(a.join(&rel), {
        let mut b = bytes.clone();
        b[600] ^= 1; // inside the first member's data
        b
    })
    .unwrap();
    let e = for_each_sample(&a.join("shards"), None, true, |_| {}).unwrap_err().to_string();
    assert!(e.contains(&rel) && e.contains("does not match the manifest"), "{e}");

    // A damaged PNG names the shard, the sample and the member.
    let mut damaged = bytes.clone();
    let pos = find(&damaged, b"blob-lumpy_l1_v07.normal.png");
    damaged[pos + 512 + 40] ^= 0xff; // inside the PNG's data
    std::fs::write(a.join(&rel), &damaged).unwrap();
    let e = for_each_sample(&a.join("shards"), None, false, |_| {}).unwrap_err().to_string();
    assert!(e.contains(&rel) && e.contains("sample blob-lumpy_l1_v07") && e.contains("normal.png"), "{e}");

    // A truncated shard names the last sample read.
    std::fs::write(a.join(&rel), &bytes[..bytes.len() / 2]).unwrap();
    let e = for_each_sample(&a.join("shards"), None, false, |_| {}).unwrap_err().to_string();
    assert!(e.contains(&rel) && e.contains("sample blob-lumpy_l"), "{e}");
}

fn find(hay: &[u8], needle: &[u8]) -> usize {
    hay.windows(needle.len()).position(|w| w == needle).expect("member present")
}
