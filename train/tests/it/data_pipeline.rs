//! The streaming pipeline: every sample once per epoch (by key), the
//! buffer bounds, reproducible orders, resuming inside an epoch, corrupt
//! input reported with shard and key (or skipped and counted), batching.

use crate::common;

use burn::tensor::Device;
use rdsr_train::batch::TensorBatch;
use rdsr_train::data::{Batches, EpochStream, Split, StreamOptions};
use rdsr_train::engine::config::{DataConfig, MissingSketch};
use std::collections::BTreeSet;
use std::path::Path;
use std::sync::atomic::Ordering;

const OBJECTS: [(&str, &str, usize); 6] = [
    ("cat-a", "train", 7),
    ("cat-b", "train", 5),
    ("dog-c", "train", 9),
    ("dog-d", "train", 1),
    ("eel-e", "train", 6),
    ("eel-f", "val", 4),
];

fn opts(shuffle: bool, buffer: usize, open: usize, workers: usize, prefetch: usize) -> StreamOptions {
    let d =
        DataConfig { shuffle, shuffle_buffer: buffer, open_shards: open, workers, prefetch, ..DataConfig::default() };
    StreamOptions::new(&d, 16, 42, false)
}

fn keys(split: &Split, o: &StreamOptions, epoch: u64, skip: usize) -> Vec<String> {
    EpochStream::start(split, o, epoch, skip).map(|i| i.unwrap().sample.key).collect()
}

#[test]
fn every_sample_once_per_epoch_within_bounds() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS, 16, true);
    let split = Split::open(&shards, "train").unwrap();
    assert_eq!(split.samples(), 28);
    let all: BTreeSet<String> = OBJECTS
        .iter()
        .filter(|o| o.1 == "train")
        .flat_map(|(o, _, n)| (0..*n).map(move |v| format!("{o}_l0_v{v:02}")))
        .collect();
    let o = opts(true, 5, 3, 2, 4);
    let mut orders = Vec::new();
    for epoch in 0..3 {
        let stream = EpochStream::start(&split, &o, epoch, 0);
        let stats = stream.stats.clone();
        let got: Vec<String> = stream.map(|i| i.unwrap().sample.key).collect();
        assert_eq!(got.len(), all.len(), "epoch {epoch}: each sample once");
        assert_eq!(got.iter().cloned().collect::<BTreeSet<_>>(), all, "epoch {epoch}");
        assert!(stats.max_buffered.load(Ordering::Relaxed) <= 5);
        assert!(stats.max_open_shards.load(Ordering::Relaxed) <= 3);
        assert!(stats.max_in_flight.load(Ordering::Relaxed) <= 4);
        assert!(stats.max_open_shards.load(Ordering::Relaxed) >= 2, "several shards interleaved");
        orders.push(got);
    }
    assert_ne!(orders[0], orders[1], "shuffled per epoch");
    // The order is a function of the seed and epoch, not of thread timing or counts.
    assert_eq!(keys(&split, &opts(true, 5, 3, 1, 2), 1, 0), orders[1]);
    assert_eq!(keys(&split, &opts(true, 5, 3, 4, 16), 1, 0), orders[1]);
    // Resuming at position 11 gives the rest of the same order.
    assert_eq!(keys(&split, &o, 2, 11), orders[2][11..].to_vec());
}

#[test]
fn deterministic_mode_is_manifest_order() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS, 16, true);
    let split = Split::open(&shards, "train").unwrap();
    let o = opts(false, 5, 3, 3, 4);
    let a = keys(&split, &o, 0, 0);
    let b = keys(&split, &o, 5, 0);
    assert_eq!(a, b);
    let expected: Vec<String> = OBJECTS
        .iter()
        .filter(|o| o.1 == "train")
        .flat_map(|(o, _, n)| (0..*n).map(move |v| format!("{o}_l0_v{v:02}")))
        .collect();
    assert_eq!(a, expected);
    // Keeping 10 evenly spread samples.
    let mut k = o.clone();
    k.keep = Some(10);
    assert_eq!(keys(&split, &k, 0, 0).len(), 10);
}

#[test]
fn batches_become_tensors_of_the_right_shape() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS[..2], 32, true);
    let split = Split::open(&shards, "train").unwrap();
    let mut o = opts(false, 4, 2, 2, 8);
    o.resolution = 16; // 32x32 shards reduced 2x
    let device = Device::flex();
    let batches: Vec<_> = Batches::new(EpochStream::start(&split, &o, 0, 0), 5, 16).map(|b| b.unwrap()).collect();
    assert_eq!(batches.iter().map(|b| b.len()).collect::<Vec<_>>(), vec![5, 5, 2]);
    let t = TensorBatch::new(&batches[0], &device);
    assert_eq!(t.normal.dims(), [5, 3, 16, 16]);
    assert_eq!(t.sketch.dims(), [5, 1, 16, 16]);
    assert_eq!(t.mask.dims(), [5, 1, 16, 16]);
    assert_eq!(t.silhouettes.dims(), [5, 6, 16, 16]);
    assert_eq!(t.sketches, 5);
    for (v, binary) in [(&batches[0].normal, false), (&batches[0].mask, true), (&batches[0].sketch, true)] {
        assert!(v.iter().all(|&x| (0.0..=1.0).contains(&x)));
        if binary {
            assert!(v.iter().all(|&x| x == 0.0 || x == 1.0));
        }
    }
    assert!(batches[0].mask.iter().any(|&x| x == 1.0) && batches[0].sketch.iter().any(|&x| x == 1.0));
}

fn corrupt_setup(root: &Path) -> (std::path::PathBuf, Split) {
    let shards = common::synthetic_shards(root, &OBJECTS[..3], 16, true);
    (shards.clone(), Split::open(&shards, "train").unwrap())
}

#[test]
fn corrupt_shards_and_samples_are_named_or_skipped() {
    let dir = tempfile::tempdir().unwrap();
    let (shards, _) = corrupt_setup(dir.path());
    let victim = shards.join("train/cat-b.tar");
    let bytes = std::fs::read(&victim).unwrap();

    // A damaged PNG inside a sample (same length, so the tar stays readable).
    let mut damaged = bytes.clone();
    let needle = b"cat-b_l0_v02.normal.png";
    let at = damaged.windows(needle.len()).position(|w| w == needle).unwrap();
    for b in &mut damaged[at + 512 + 20..at + 512 + 60] {
        *b ^= 0x5a;
    }
    std::fs::write(&victim, &damaged).unwrap();
    let mut o = opts(false, 4, 2, 2, 4);
    o.verify = false;
    let split = Split::open(&shards, "train").unwrap();
    let err = EpochStream::start(&split, &o, 0, 0).find_map(|r| r.err()).expect("an error");
    let msg = err.to_string();
    assert!(msg.contains("cat-b.tar") && msg.contains("sample cat-b_l0_v02") && msg.contains("normal.png"), "{msg}");
    o.skip_corrupt = true;
    let stream = EpochStream::start(&split, &o, 0, 0);
    let stats = stream.stats.clone();
    let n = stream.map(|r| r.unwrap()).count();
    assert_eq!((n, stats.skipped.load(Ordering::Relaxed)), (20, 1));

    // With verification on, the hash mismatch names the shard.
    o.skip_corrupt = false;
    o.verify = true;
    let msg = EpochStream::start(&split, &o, 0, 0).find_map(|r| r.err()).unwrap().to_string();
    assert!(msg.contains("cat-b.tar") && msg.contains("does not match the manifest"), "{msg}");

    // A truncated shard: the error names the shard and the sample; skipping drops the shard.
    std::fs::write(&victim, &bytes[..bytes.len() - 3000]).unwrap();
    o.verify = false;
    let msg = EpochStream::start(&split, &o, 0, 0).find_map(|r| r.err()).unwrap().to_string();
    assert!(msg.contains("cat-b.tar: sample cat-b_l0_v0"), "{msg}");
    o.skip_corrupt = true;
    let stream = EpochStream::start(&split, &o, 0, 0);
    let stats = stream.stats.clone();
    let got: Vec<String> = stream.map(|r| r.unwrap().sample.key).collect();
    assert_eq!(got.len(), 16);
    assert!(got.iter().all(|k| !k.starts_with("cat-b")));
    assert_eq!(stats.skipped.load(Ordering::Relaxed), 5);
    assert!(stats.skip_reasons.lock().unwrap()[0].contains("cat-b.tar"));

    // A missing shard file.
    std::fs::remove_file(&victim).unwrap();
    o.skip_corrupt = false;
    let msg = EpochStream::start(&split, &o, 0, 0).find_map(|r| r.err()).unwrap().to_string();
    assert!(msg.contains("cat-b.tar"), "{msg}");
}

#[test]
fn missing_sketches_are_masked_or_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS[..1], 16, false);
    let split = Split::open(&shards, "train").unwrap();
    assert!(!split.has_sketches);
    let mut o = opts(false, 4, 2, 2, 4);
    o.missing_sketch = MissingSketch::Mask;
    let items: Vec<_> = EpochStream::start(&split, &o, 0, 0).map(|r| r.unwrap()).collect();
    assert!(items.iter().all(|i| i.sample.sketch.is_none()));
    o.missing_sketch = MissingSketch::Error;
    let msg = EpochStream::start(&split, &o, 0, 0).find_map(|r| r.err()).unwrap().to_string();
    assert!(msg.contains("cat-a.tar: sample cat-a_l0_v00") && msg.contains("no sketch.png"), "{msg}");
}
