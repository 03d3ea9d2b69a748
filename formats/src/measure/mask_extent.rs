//! The extent of an object in a mask: the larger side of the bounding box
//! of its set pixels, in pixels, and the median of it over a set of shards.
//! The preprocessing scales every drawing to such a median.

use std::path::Path;

/// Larger bounding-box side (in pixels, counting both ends) of the non-zero
/// pixels of a row-major `width`-wide mask; `None` when nothing is set.
pub fn mask_extent(mask: &[u8], width: usize) -> Option<usize> {
    let mut b: Option<(usize, usize, usize, usize)> = None;
    for (k, &v) in mask.iter().enumerate() {
        if v == 0 {
            continue;
        }
        let (x, y) = (k % width, k / width);
        b = Some(match b {
            None => (x, y, x, y),
            Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
        });
    }
    b.map(|(x0, y0, x1, y1)| (x1 - x0 + 1).max(y1 - y0 + 1))
}

/// The median of a list (mean of the two middle values for an even count).
pub fn median(values: &mut [f64]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let n = values.len();
    Some(if n % 2 == 1 { values[n / 2] } else { 0.5 * (values[n / 2 - 1] + values[n / 2]) })
}

/// Median front-mask extent over every sample of the shards in
/// `shards_dir` (its `manifest.json`), optionally of one split; with the
/// sample count.
pub fn shards_median_extent(shards_dir: &Path, split: Option<&str>) -> anyhow::Result<(f64, usize)> {
    let mut extents = Vec::new();
    crate::shard::for_each_sample(shards_dir, split, true, |s| {
        if let Some(e) = mask_extent(&s.mask, s.width as usize) {
            extents.push(e as f64);
        }
    })?;
    let n = extents.len();
    let m = median(&mut extents).ok_or_else(|| anyhow::anyhow!("{}: no sample with a mask", shards_dir.display()))?;
    Ok((m, n))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extent_and_median() {
        let mut m = vec![0u8; 5 * 4];
        m[1 * 5 + 1] = 255;
        m[2 * 5 + 3] = 255;
        assert_eq!(mask_extent(&m, 5), Some(3));
        assert_eq!(mask_extent(&[0; 4], 2), None);
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), Some(2.5));
    }
}
