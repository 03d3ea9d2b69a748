//! Batches on the host: samples of the stream grouped, channels first,
//! ready to become tensors.

use super::stream::Item;
use rdsr_formats::meta::SampleMeta;
use rdsr_formats::shard::ShardError;
use std::sync::Arc;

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
