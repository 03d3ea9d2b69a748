//! Mask IoU of the sketch-derived silhouette against the dataset mask, over
//! shard samples, for several gap widths (3x dark-on-white JPEG input), and
//! the sketch IoU pixel for pixel at the default gap.
//!
//!     cargo run --release -p rdsr-infer --example gap_sweep -- build/shards [EVERY]
use image::{GrayImage, Luma};
fn main() {
    let dir = std::env::args().nth(1).unwrap();
    let step: usize = std::env::args().nth(2).map(|s| s.parse().unwrap()).unwrap_or(7);
    let gaps = [3.0, 4.0, 6.0, 8.0, 10.0, 12.0];
    let default = rdsr_infer::sketch_input::SketchConfig::default().close_gap_px;
    let mut per: std::collections::BTreeMap<String, (f64, usize, usize)> = Default::default();
    let mut sums = vec![(0.0, 0usize, 0usize); gaps.len()];
    let mut k = 0usize;
    let mut sketch = (0.0, 0usize, 0usize);
    rdsr_formats::shard::for_each_sample(std::path::Path::new(&dir), None, false, |s| {
        k += 1;
        if k % step != 0 {
            return;
        }
        let sk = GrayImage::from_raw(128, 128, s.sketch.clone().unwrap()).unwrap();
        let m = GrayImage::from_raw(128, 128, s.mask.clone()).unwrap();
        let big = GrayImage::from_fn(384, 384, |x, y| Luma([255 - sk.get_pixel(x / 3, y / 3)[0]]));
        let mut jpg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpg, 90).encode_image(&big).unwrap();
        let ext = rdsr_formats::measure::mask_extent::mask_extent(&s.mask, 128).unwrap() as f64;
        for (g, acc) in gaps.iter().zip(sums.iter_mut()) {
            let cfg = rdsr_infer::sketch_input::SketchConfig {
                target_extent_px: ext,
                close_gap_px: *g,
                ..Default::default()
            };
            match rdsr_infer::sketch_input::prepare_bytes(&jpg, &s.key, None, &cfg) {
                Ok(p) => {
                    let shifted = |img: &GrayImage, dx: i32, dy: i32| -> Vec<bool> {
                        (0..128 * 128)
                            .map(|i| {
                                let (x, y) = ((i % 128) as i32 - dx, (i / 128) as i32 - dy);
                                x >= 0 && y >= 0 && x < 128 && y < 128 && img.get_pixel(x as u32, y as u32)[0] > 0
                            })
                            .collect()
                    };
                    let got: Vec<bool> = p.mask.pixels().map(|p| p[0] > 0).collect();
                    let (mut best, mut at) = (0.0f64, (0, 0));
                    for dy in -10i32..=10 {
                        for dx in -10i32..=10 {
                            let v = rdsr_formats::measure::metrics::mask_iou(&shifted(&m, dx, dy), &got);
                            if v > best {
                                (best, at) = (v, (dx, dy));
                            }
                        }
                    }
                    if *g == default {
                        // The sketch, pixel for pixel, at the mask's best placement.
                        let lines: Vec<bool> = p.sketch.pixels().map(|p| p[0] > 0).collect();
                        let v = rdsr_formats::measure::metrics::mask_iou(&shifted(&sk, at.0, at.1), &lines);
                        sketch.0 += v;
                        sketch.1 += 1;
                        sketch.2 += (v >= 0.95) as usize;
                    }
                    acc.0 += best;
                    acc.1 += 1;
                    if *g == default {
                        let e = per.entry(s.meta.category.clone()).or_default();
                        e.0 += best;
                        e.1 += 1;
                        e.2 += (best >= 0.95) as usize;
                    }
                }
                Err(_) => acc.2 += 1,
            }
        }
    })
    .unwrap();
    println!(
        "gap {default}: sketch IoU pixel for pixel: mean {:.4}, {} of {} >= 0.95",
        sketch.0 / sketch.1 as f64,
        sketch.2,
        sketch.1
    );
    for (c, (s, n, good)) in &per {
        println!("gap {default} {c}: mean {:.4}, {good} of {n} >= 0.95", s / *n as f64);
    }
    for (g, (s, n, f)) in gaps.iter().zip(&sums) {
        println!("gap {g}: mean mask IoU {:.4} over {n} samples, {f} failed", s / *n as f64);
    }
}
