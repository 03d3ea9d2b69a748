//! The epoch stream: a reader thread over the split's shards with its
//! shuffle buffer, decoder threads, and the consumer's reordering.

use super::sample::Sample;
use super::split::{open_shard, ShardInfo, Split};
use crate::engine::config::{DataConfig, MissingSketch};
use crossbeam_channel::{bounded, Receiver, Sender};
use rdsr_formats::rng::SplitMix64;
use rdsr_formats::shard::{RawSample, ShardError};
use std::collections::{BTreeMap, VecDeque};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kept_spreads_evenly() {
        let k: Vec<usize> = (0..10).filter(|&s| kept(s, Some(3), 10)).collect();
        assert_eq!(k.len(), 3);
        assert_eq!((0..10).filter(|&s| kept(s, Some(20), 10)).count(), 10);
        assert_eq!((0..7).filter(|&s| kept(s, Some(7), 7)).count(), 7);
    }
}
