//! Streaming input over the WebDataset shards of one split (DESIGN.md
//! section 5), with memory bounded whatever the dataset size:
//!
//! * a reader thread takes the split's shards in an order shuffled per
//!   epoch with the seed, keeps at most `open_shards` of them in memory,
//!   interleaves their samples at random into a shuffle buffer of at most
//!   `shuffle_buffer` raw (still PNG-encoded) samples and emits from it at
//!   random; with `shuffle = false` it emits the manifest order;
//! * `workers` threads decode the PNGs ([`RawSample::decode`]) and reduce
//!   them to the model's resolution, so that the trainer never waits on
//!   decoding while they keep up;
//! * the consumer puts the decoded samples back into the reader's order (so
//!   the order depends on the seed alone, never on thread timing) and
//!   batches them. At most `prefetch` samples are between the reader and the
//!   consumer at any time (a credit channel enforces it).
//!
//! A corrupt shard or sample stops the stream with a [`ShardError`] naming
//! the shard and the sample; with `skip_corrupt` it is skipped and counted.

use crate::engine::config::{DataConfig, MissingSketch};
use crate::location::Location;
use crossbeam_channel::{bounded, Receiver, Sender};
use rdsr_formats::hash::{sha256_hex, Sha256Reader};
use rdsr_formats::meta::{Manifest, SampleMeta};
use rdsr_formats::rng::SplitMix64;
use rdsr_formats::shard::{read_shard_from, DecodedSample, RawSample, ShardError};
use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// One shard of a split, as the manifest lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShardInfo {
    /// Its name in errors and samples (a path or a URL).
    pub path: PathBuf,
    /// Where it is read from.
    pub at: Location,
    pub samples: usize,
    pub sha256: String,
    pub category: String,
}

impl ShardInfo {
    /// The manifest's entry `s` of the shards folder `root`.
    pub fn of(root: &Location, s: &rdsr_formats::meta::ManifestShard) -> Self {
        let at = root.join(&s.path);
        Self { path: at.name(), at, samples: s.samples, sha256: s.sha256.clone(), category: s.category.clone() }
    }
}

/// The shards of one split of `shards_dir/manifest.json`, in manifest order,
/// and the manifest's SHA-256 (recorded by runs). `shards_dir` may be a URL
/// or a `pipe:` command ([`Location`]).
#[derive(Debug, Clone)]
pub struct Split {
    pub name: String,
    pub shards: Vec<ShardInfo>,
    pub manifest_sha256: String,
    /// Whether the manifest says every shard of the split has sketches.
    pub has_sketches: bool,
}

impl Split {
    pub fn open(shards_dir: &Path, split: &str) -> Result<Self, ShardError> {
        let root =
            Location::of_path(shards_dir).map_err(|what| ShardError { shard: shards_dir.into(), key: None, what })?;
        let mloc = root.join("manifest.json");
        let merr = |what: String| ShardError { shard: mloc.name(), key: None, what };
        let bytes = mloc.read_all().map_err(|e| {
            if root.is_local() {
                merr(format!("{} (run `make render` first?)", e.what))
            } else {
                e
            }
        })?;
        let manifest: Manifest = serde_json::from_slice(&bytes).map_err(|e| merr(e.to_string()))?;
        let selected: Vec<_> = manifest.shards.iter().filter(|s| s.split == split).collect();
        Ok(Self {
            name: split.to_string(),
            has_sketches: !selected.is_empty() && selected.iter().all(|s| s.has_sketches),
            shards: selected.into_iter().map(|s| ShardInfo::of(&root, s)).collect(),
            manifest_sha256: sha256_hex(&bytes),
        })
    }

    /// Keeps the shards of these categories (all when empty).
    pub fn only_categories(mut self, categories: &[String]) -> Self {
        if !categories.is_empty() {
            self.shards.retain(|s| categories.contains(&s.category));
        }
        self
    }

    /// Samples in the split according to the manifest.
    pub fn samples(&self) -> usize {
        self.shards.iter().map(|s| s.samples).sum()
    }
}

/// One decoded sample at the model's resolution `r`, channels first, all in [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct Sample {
    pub key: String,
    pub shard: PathBuf,
    /// 3 x r x r: the normal map's RGB / 255 (area average when reduced).
    pub normal: Vec<f32>,
    /// r x r: 1 = line (any line pixel in the reduced block); `None` when the shard has no sketch.
    pub sketch: Option<Vec<f32>>,
    /// r x r front silhouette (1 = object; majority of the reduced block).
    pub mask: Vec<f32>,
    /// 6 x r x r: the six silhouettes (DESIGN.md section 3 order).
    pub silhouettes: Vec<f32>,
    /// r x r front depth: the camera-space distance along the view axis
    /// (mean over the block's object pixels), 0 on background and where the
    /// sample records no depth mapping.
    pub depth: Vec<f32>,
    /// The sample's JSON (cameras, level mesh), when decoded from a shard.
    pub meta: Option<Arc<SampleMeta>>,
}

/// The front depth map at `r x r` (see [`Sample::depth`]).
fn reduce_depth(d: &DecodedSample, r: usize) -> Vec<f32> {
    let w = d.width as usize;
    let f = w / r;
    let (Some(z0), Some(z1)) = (d.meta.depth["z_min"].as_f64(), d.meta.depth["z_max"].as_f64()) else {
        return vec![0.0; r * r];
    };
    let mut out = vec![0f32; r * r];
    for (i, row) in out.chunks_mut(r).enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            let (mut sum, mut n) = (0f64, 0u32);
            for y in i * f..(i + 1) * f {
                for x in j * f..(j + 1) * f {
                    let v = d.depth[y * w + x];
                    if v != 0 {
                        sum += z0 + (v as f64 - 1.0) / 65534.0 * (z1 - z0);
                        n += 1;
                    }
                }
            }
            if n > 0 {
                *o = (sum / n as f64) as f32;
            }
        }
    }
    out
}

/// Reduces a `w x w` channel by the integer factor `w / r`.
fn reduce(src: &[u8], w: usize, r: usize, stride: usize, offset: usize, kind: Reduce) -> Vec<f32> {
    let f = w / r;
    let mut out = vec![0f32; r * r];
    for (i, row) in out.chunks_mut(r).enumerate() {
        for (j, o) in row.iter_mut().enumerate() {
            let (mut sum, mut any) = (0u32, false);
            let mut on = 0u32;
            for y in i * f..(i + 1) * f {
                for x in j * f..(j + 1) * f {
                    let v = src[(y * w + x) * stride + offset];
                    sum += v as u32;
                    on += (v >= 128) as u32;
                    any |= v >= 128;
                }
            }
            let n = (f * f) as u32;
            *o = match kind {
                Reduce::Mean => sum as f32 / (255.0 * n as f32),
                Reduce::Any => any as u8 as f32,
                Reduce::Majority => (2 * on >= n) as u8 as f32,
            };
        }
    }
    out
}

/// A line drawing (`lines`: any set pixel of a block) or a mask (its
/// majority) `w x w`, L8, at `r x r` as the trainer streams it.
pub fn reduce_l8(src: &[u8], w: usize, r: usize, lines: bool) -> Vec<f32> {
    reduce(src, w, r, 1, 0, if lines { Reduce::Any } else { Reduce::Majority })
}

#[derive(Clone, Copy)]
enum Reduce {
    Mean,
    Any,
    Majority,
}

impl Sample {
    /// A decoded shard sample at resolution `r` (which must divide its size).
    pub fn from_decoded(d: &DecodedSample, shard: &Path, r: usize) -> Result<Self, ShardError> {
        let err = |what: String| ShardError { shard: shard.into(), key: Some(d.key.clone()), what };
        let w = d.width as usize;
        if d.width != d.height || r == 0 || w % r != 0 {
            return Err(err(format!("images are {}x{}; the model needs a square multiple of {r}", d.width, d.height)));
        }
        let mut normal = Vec::with_capacity(3 * r * r);
        for c in 0..3 {
            normal.extend(reduce(&d.normal, w, r, 3, c, Reduce::Mean));
        }
        let mut silhouettes = Vec::with_capacity(6 * r * r);
        for s in &d.silhouettes {
            silhouettes.extend(reduce(s, w, r, 1, 0, Reduce::Majority));
        }
        Ok(Self {
            key: d.key.clone(),
            shard: shard.into(),
            normal,
            sketch: d.sketch.as_ref().map(|s| reduce(s, w, r, 1, 0, Reduce::Any)),
            mask: reduce(&d.mask, w, r, 1, 0, Reduce::Majority),
            silhouettes,
            depth: reduce_depth(d, r),
            meta: Some(Arc::new(d.meta.clone())),
        })
    }
}

/// How one epoch is streamed.
#[derive(Debug, Clone)]
pub struct StreamOptions {
    pub shuffle: bool,
    pub shuffle_buffer: usize,
    pub open_shards: usize,
    pub workers: usize,
    pub prefetch: usize,
    pub verify: bool,
    pub missing_sketch: MissingSketch,
    pub skip_corrupt: bool,
    pub resolution: usize,
    pub seed: u64,
    /// Keep only this many samples of the epoch, evenly spread over its order
    /// (`None` = all).
    pub keep: Option<usize>,
}

impl StreamOptions {
    pub fn new(d: &DataConfig, resolution: usize, seed: u64, skip_corrupt: bool) -> Self {
        Self {
            shuffle: d.shuffle,
            shuffle_buffer: d.shuffle_buffer,
            open_shards: d.open_shards,
            workers: d.workers,
            prefetch: d.prefetch,
            verify: d.verify,
            missing_sketch: d.missing_sketch,
            skip_corrupt,
            resolution,
            seed,
            keep: None,
        }
    }
}

/// Counters of one epoch's stream, shared with its threads.
#[derive(Debug, Default)]
pub struct StreamStats {
    /// Most raw samples ever held in the shuffle buffer.
    pub max_buffered: AtomicUsize,
    /// Most shards ever open at once.
    pub max_open_shards: AtomicUsize,
    /// Most samples ever between the reader and the consumer.
    pub max_in_flight: AtomicUsize,
    in_flight: AtomicUsize,
    /// Samples skipped as corrupt (`skip_corrupt`), with why.
    pub skipped: AtomicUsize,
    pub skip_reasons: Mutex<Vec<String>>,
}

impl StreamStats {
    fn skip(&self, n: usize, why: String) {
        self.skipped.fetch_add(n, Ordering::Relaxed);
        self.skip_reasons.lock().unwrap().push(why);
    }
}

/// An item of the stream in reader order: `seq` is the position in the
/// epoch's full order (before `keep` and resume skipping), which is what a
/// checkpoint records to resume.
#[derive(Debug, Clone)]
pub struct Item {
    pub seq: usize,
    pub sample: Sample,
}

enum Work {
    Decode { index: usize, seq: usize, shard: Arc<PathBuf>, raw: RawSample },
    Fail { index: usize, error: ShardError },
}

type Done = (usize, Result<Option<Item>, ShardError>);

/// One epoch of one split. Iterating yields samples in the reader's order;
/// dropping it stops and joins its threads.
pub struct EpochStream {
    out: Option<Receiver<Done>>,
    credits: Option<Sender<()>>,
    pending: BTreeMap<usize, Result<Option<Item>, ShardError>>,
    next: usize,
    finished: bool,
    threads: Vec<JoinHandle<()>>,
    pub stats: Arc<StreamStats>,
}

/// The order in which shards are read in `epoch`.
pub fn shard_order(n: usize, opts: &StreamOptions, epoch: u64) -> Vec<usize> {
    let mut order: Vec<usize> = (0..n).collect();
    if opts.shuffle {
        SplitMix64::for_epoch(opts.seed, epoch, 1).shuffle(&mut order);
    }
    order
}

/// Whether position `seq` of `total` is among `keep` evenly spread positions.
fn kept(seq: usize, keep: Option<usize>, total: usize) -> bool {
    match keep {
        None => true,
        Some(k) if k >= total => true,
        Some(k) => (seq * k) / total != ((seq + 1) * k) / total,
    }
}

impl EpochStream {
    /// Starts streaming `epoch` of `split`, leaving out the first `skip`
    /// positions of its order (to resume a stopped epoch).
    pub fn start(split: &Split, opts: &StreamOptions, epoch: u64, skip: usize) -> Self {
        let stats = Arc::new(StreamStats::default());
        let (work_tx, work_rx) = bounded::<Work>(opts.workers.max(1));
        let (out_tx, out_rx) = bounded::<Done>(opts.prefetch);
        let (credit_tx, credit_rx) = bounded::<()>(opts.prefetch);
        for _ in 0..opts.prefetch {
            credit_tx.send(()).expect("fresh channel has room");
        }
        let mut threads = Vec::new();
        {
            let shards: Vec<ShardInfo> =
                shard_order(split.shards.len(), opts, epoch).into_iter().map(|i| split.shards[i].clone()).collect();
            let total = split.samples();
            let (opts, stats) = (opts.clone(), stats.clone());
            threads.push(
                std::thread::Builder::new()
                    .name("rdsr-shard-reader".into())
                    .spawn(move || reader(shards, total, opts, epoch, skip, work_tx, credit_rx, stats))
                    .expect("spawn reader thread"),
            );
        }
        for k in 0..opts.workers {
            let (rx, tx, opts, stats) = (work_rx.clone(), out_tx.clone(), opts.clone(), stats.clone());
            threads.push(
                std::thread::Builder::new()
                    .name(format!("rdsr-decode-{k}"))
                    .spawn(move || decoder(rx, tx, opts, stats))
                    .expect("spawn decoder thread"),
            );
        }
        Self {
            out: Some(out_rx),
            credits: Some(credit_tx),
            pending: BTreeMap::new(),
            next: 0,
            finished: false,
            threads,
            stats,
        }
    }
}

impl Iterator for EpochStream {
    type Item = Result<Item, ShardError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if self.finished {
                return None;
            }
            if let Some(done) = self.pending.remove(&self.next) {
                self.next += 1;
                self.stats.in_flight.fetch_sub(1, Ordering::Relaxed);
                if let Some(c) = &self.credits {
                    let _ = c.send(());
                }
                match done {
                    Ok(None) => continue,
                    Ok(Some(item)) => return Some(Ok(item)),
                    Err(e) => {
                        self.finished = true;
                        return Some(Err(e));
                    }
                }
            }
            match self.out.as_ref().expect("open stream").recv() {
                Ok((index, done)) => {
                    self.pending.insert(index, done);
                }
                Err(_) => {
                    // Every sender is gone: the reader has finished and the decoders drained.
                    self.finished = true;
                    return None;
                }
            }
        }
    }
}

impl Drop for EpochStream {
    fn drop(&mut self) {
        // Closing our ends makes every thread's next send or receive fail.
        self.credits.take();
        let out = self.out.take();
        if let Some(out) = &out {
            while out.try_recv().is_ok() {}
        }
        drop(out);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Streams a shard from where it is, splits it into samples and checks
/// its SHA-256 against the manifest on the way.
pub fn open_shard(info: &ShardInfo, verify: bool) -> Result<Vec<RawSample>, ShardError> {
    info.at.read_with(|r| {
        let mut hashed = Sha256Reader::new(r);
        let samples = read_shard_from(&mut hashed, &info.path);
        if !verify {
            return samples;
        }
        // A corrupt shard is reported by its hash, as the manifest is the reference.
        if samples.is_err() {
            std::io::copy(&mut hashed, &mut std::io::sink()).map_err(|e| ShardError {
                shard: info.path.clone(),
                key: None,
                what: e.to_string(),
            })?;
        }
        let got = hashed.hex();
        if got != info.sha256 {
            return Err(ShardError {
                shard: info.path.clone(),
                key: None,
                what: format!("sha256 {got} does not match the manifest's {}", info.sha256),
            });
        }
        samples
    })
}

#[allow(clippy::too_many_arguments)]
fn reader(
    shards: Vec<ShardInfo>,
    total: usize,
    opts: StreamOptions,
    epoch: u64,
    skip: usize,
    work: Sender<Work>,
    credits: Receiver<()>,
    stats: Arc<StreamStats>,
) {
    let mut rng = SplitMix64::for_epoch(opts.seed, epoch, 2);
    let (max_open, max_buffer) = if opts.shuffle { (opts.open_shards, opts.shuffle_buffer) } else { (1, 1) };
    let mut pending_shards: VecDeque<ShardInfo> = shards.into();
    let mut open: Vec<(Arc<PathBuf>, VecDeque<RawSample>)> = Vec::new();
    let mut buffer: Vec<(Arc<PathBuf>, RawSample)> = Vec::new();
    let (mut seq, mut index) = (0usize, 0usize);
    // Sends one raw sample on (or drops it when resuming / not kept); false when the consumer is gone.
    let mut emit = |shard: Arc<PathBuf>, raw: RawSample, seq: &mut usize| -> bool {
        let s = *seq;
        *seq += 1;
        if s < skip || !kept(s, opts.keep, total) {
            return true;
        }
        if credits.recv().is_err() {
            return false;
        }
        let n = stats.in_flight.fetch_add(1, Ordering::Relaxed) + 1;
        stats.max_in_flight.fetch_max(n, Ordering::Relaxed);
        let i = index;
        index += 1;
        work.send(Work::Decode { index: i, seq: s, shard, raw }).is_ok()
    };
    loop {
        // Keep `max_open` shards open.
        while open.len() < max_open {
            let Some(info) = pending_shards.pop_front() else { break };
            match open_shard(&info, opts.verify) {
                Ok(samples) => {
                    open.push((Arc::new(info.path.clone()), samples.into()));
                    stats.max_open_shards.fetch_max(open.len(), Ordering::Relaxed);
                }
                Err(e) if opts.skip_corrupt => stats.skip(info.samples, format!("{e} (shard skipped)")),
                Err(error) => {
                    if credits.recv().is_ok() {
                        stats.in_flight.fetch_add(1, Ordering::Relaxed);
                        let _ = work.send(Work::Fail { index, error });
                    }
                    return;
                }
            }
        }
        if open.is_empty() {
            break;
        }
        // Move one sample from a random open shard (the first when not shuffling) into the buffer.
        let k = if opts.shuffle { rng.below(open.len()) } else { 0 };
        let raw = open[k].1.pop_front().expect("open shards are never empty");
        buffer.push((open[k].0.clone(), raw));
        stats.max_buffered.fetch_max(buffer.len(), Ordering::Relaxed);
        if open[k].1.is_empty() {
            open.remove(k);
        }
        if buffer.len() >= max_buffer {
            let j = if opts.shuffle { rng.below(buffer.len()) } else { 0 };
            let (shard, raw) = buffer.swap_remove(j);
            if !emit(shard, raw, &mut seq) {
                return;
            }
        }
    }
    while !buffer.is_empty() {
        let j = if opts.shuffle { rng.below(buffer.len()) } else { 0 };
        let (shard, raw) = buffer.swap_remove(j);
        if !emit(shard, raw, &mut seq) {
            return;
        }
    }
}

fn decoder(work: Receiver<Work>, out: Sender<Done>, opts: StreamOptions, stats: Arc<StreamStats>) {
    for w in work {
        let done = match w {
            Work::Fail { index, error } => (index, Err(error)),
            Work::Decode { index, seq, shard, raw } => match raw.decode(&shard) {
                Ok(d) if d.sketch.is_none() && opts.missing_sketch == MissingSketch::Error => (
                    index,
                    Err(ShardError {
                        shard: (*shard).clone(),
                        key: Some(d.key.clone()),
                        what:
                            "no sketch.png (has the NPR stage run?); data.missing_sketch = \"mask\" trains without it"
                                .into(),
                    }),
                ),
                decoded => match decoded.and_then(|d| Sample::from_decoded(&d, &shard, opts.resolution)) {
                    Ok(sample) => (index, Ok(Some(Item { seq, sample }))),
                    Err(e) if opts.skip_corrupt => {
                        stats.skip(1, e.to_string());
                        (index, Ok(None))
                    }
                    Err(e) => (index, Err(e)),
                },
            },
        };
        if out.send(done).is_err() {
            return;
        }
    }
}

/// A batch on the host, channels first, ready to become tensors.
#[derive(Debug, Clone)]
pub struct HostBatch {
    pub keys: Vec<String>,
    /// Position in the epoch order of the last sample (for resuming).
    pub last_seq: usize,
    pub resolution: usize,
    pub normal: Vec<f32>,
    /// Zeros for the samples without a sketch (see `has_sketch`).
    pub sketch: Vec<f32>,
    pub has_sketch: Vec<bool>,
    pub mask: Vec<f32>,
    pub silhouettes: Vec<f32>,
    pub depth: Vec<f32>,
    pub meta: Vec<Option<Arc<SampleMeta>>>,
}

impl HostBatch {
    pub fn new(items: Vec<Item>, resolution: usize) -> Self {
        let rr = resolution * resolution;
        let n = items.len();
        let mut b = HostBatch {
            keys: Vec::with_capacity(n),
            last_seq: items.last().map(|i| i.seq).unwrap_or(0),
            resolution,
            normal: Vec::with_capacity(3 * rr * n),
            sketch: Vec::with_capacity(rr * n),
            has_sketch: Vec::with_capacity(n),
            mask: Vec::with_capacity(rr * n),
            silhouettes: Vec::with_capacity(6 * rr * n),
            depth: Vec::with_capacity(rr * n),
            meta: Vec::with_capacity(n),
        };
        for Item { sample: s, .. } in items {
            b.keys.push(s.key);
            b.normal.extend(s.normal);
            b.has_sketch.push(s.sketch.is_some());
            match s.sketch {
                Some(v) => b.sketch.extend(v),
                None => b.sketch.extend(std::iter::repeat_n(0.0, rr)),
            }
            b.mask.extend(s.mask);
            b.silhouettes.extend(s.silhouettes);
            b.depth.extend(s.depth);
            b.meta.push(s.meta);
        }
        b
    }

    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The batch in `n` consecutive shares, as equal as can be (the first
    /// ones a sample larger), some empty when it has fewer than `n` samples:
    /// the replicas' shares of data-parallel training.
    pub fn split(&self, n: usize) -> Vec<HostBatch> {
        let rr = self.resolution * self.resolution;
        let (len, n) = (self.len(), n.max(1));
        let mut start = 0;
        (0..n)
            .map(|k| {
                let size = len / n + usize::from(k < len % n);
                let r = start..start + size;
                start += size;
                let per = |v: &[f32], m: usize| v[r.start * m..r.end * m].to_vec();
                HostBatch {
                    keys: self.keys[r.clone()].to_vec(),
                    last_seq: self.last_seq,
                    resolution: self.resolution,
                    normal: per(&self.normal, 3 * rr),
                    sketch: per(&self.sketch, rr),
                    has_sketch: self.has_sketch[r.clone()].to_vec(),
                    mask: per(&self.mask, rr),
                    silhouettes: per(&self.silhouettes, 6 * rr),
                    depth: per(&self.depth, rr),
                    meta: self.meta[r.clone()].to_vec(),
                }
            })
            .collect()
    }
}

/// Groups a stream into batches of `size` (the last one may be smaller).
pub struct Batches<I> {
    inner: I,
    size: usize,
    resolution: usize,
}

impl<I: Iterator<Item = Result<Item, ShardError>>> Batches<I> {
    pub fn new(inner: I, size: usize, resolution: usize) -> Self {
        Self { inner, size, resolution }
    }
}

impl<I: Iterator<Item = Result<Item, ShardError>>> Iterator for Batches<I> {
    type Item = Result<HostBatch, ShardError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut items = Vec::with_capacity(self.size);
        while items.len() < self.size {
            match self.inner.next() {
                Some(Ok(i)) => items.push(i),
                Some(Err(e)) => return Some(Err(e)),
                None => break,
            }
        }
        (!items.is_empty()).then(|| Ok(HostBatch::new(items, self.resolution)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reductions() {
        // 4x4 -> 2x2.
        let src: Vec<u8> = vec![255, 0, 0, 0, 0, 0, 0, 0, 255, 255, 255, 0, 255, 0, 255, 255];
        assert_eq!(reduce(&src, 4, 2, 1, 0, Reduce::Any), vec![1.0, 0.0, 1.0, 1.0]);
        assert_eq!(reduce(&src, 4, 2, 1, 0, Reduce::Majority), vec![0.0, 0.0, 1.0, 1.0]);
        assert_eq!(reduce(&src, 4, 2, 1, 0, Reduce::Mean), vec![0.25, 0.0, 0.75, 0.75]);
        assert_eq!(reduce(&src, 4, 4, 1, 0, Reduce::Mean)[0], 1.0);
    }

    #[test]
    fn kept_spreads_evenly() {
        let k: Vec<usize> = (0..10).filter(|&s| kept(s, Some(3), 10)).collect();
        assert_eq!(k.len(), 3);
        assert_eq!((0..10).filter(|&s| kept(s, Some(20), 10)).count(), 10);
        assert_eq!((0..7).filter(|&s| kept(s, Some(7), 7)).count(), 7);
    }
}
