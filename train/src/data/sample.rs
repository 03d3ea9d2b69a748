//! One decoded training sample at the model's resolution, and the reductions
//! that bring a shard's maps down to it.

use rdsr_formats::meta::SampleMeta;
use rdsr_formats::shard::{DecodedSample, ShardError};
use std::path::{Path, PathBuf};
use std::sync::Arc;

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

/// An RGB8 map `w x w` (a normal map) at `r x r`, channels first, each
/// pixel the mean of its block in [0, 1], as the trainer streams it.
pub fn reduce_rgb8(src: &[u8], w: usize, r: usize) -> Vec<f32> {
    (0..3).flat_map(|c| reduce(src, w, r, 3, c, Reduce::Mean)).collect()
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
        let normal = reduce_rgb8(&d.normal, w, r);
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
}
