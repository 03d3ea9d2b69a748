//! Fuzzing of the sketch input on damaged image files, without cargo-fuzz
//! (nightly only): one ignored, time-bounded loop (`make fuzz`, or
//! `FUZZ_SECONDS=30 cargo test --release -p rdsr-infer --test it fuzz_images:: -- --ignored --nocapture`).
//! Seeds are valid PNGs and JPEGs of the fixtures (grey, RGB, RGBA, 16-bit);
//! each iteration flips, inserts, deletes or overwrites bytes, or cuts the
//! file, and runs the whole preprocessing and inflation under
//! `catch_unwind`. Contract: no panic; an error names the file. A failure
//! prints `FUZZ_SEED` and the iteration; `FUZZ_SEED=<seed> FUZZ_ITER=<i>`
//! replays exactly that input.

use crate::common;

use common::*;
use image::DynamicImage;
use rdsr_formats::rng::SplitMix64;
use rdsr_infer::inflate::{inflate, InflateConfig};
use rdsr_infer::sketch_input::{prepare_bytes, SketchConfig};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

fn seeds() -> Vec<(Vec<u8>, &'static str)> {
    let sketch = load_l8("star-gear_l0_v14.sketch.png");
    let inverted = DynamicImage::ImageLuma8(image::GrayImage::from_fn(128, 128, |x, y| {
        image::Luma([255 - sketch.get_pixel(x, y)[0]])
    }));
    let enc = |img: &DynamicImage, f: image::ImageFormat| {
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, f).unwrap();
        out.into_inner()
    };
    let png = image::ImageFormat::Png;
    vec![
        (std::fs::read(data("vase-bottle_l0_v00.sketch.png")).unwrap(), "a.png"),
        (enc(&inverted, png), "b.png"),
        (enc(&DynamicImage::ImageRgb8(inverted.to_rgb8()), png), "c.png"),
        (enc(&DynamicImage::ImageRgba8(inverted.to_rgba8()), png), "d.png"),
        (enc(&DynamicImage::ImageLuma16(inverted.to_luma16()), png), "e.png"),
        (enc(&DynamicImage::ImageRgb8(inverted.to_rgb8()), image::ImageFormat::Jpeg), "f.jpg"),
    ]
}

fn mutate(rng: &mut SplitMix64, input: &[u8]) -> Vec<u8> {
    let mut b = input.to_vec();
    let n = 1 + rng.next_u64() % 8;
    for _ in 0..n {
        let len = b.len().max(1);
        let at = (rng.next_u64() as usize) % len;
        match rng.next_u64() % 6 {
            0 if !b.is_empty() => b[at] ^= 1 << (rng.next_u64() % 8),
            1 if !b.is_empty() => b[at] = rng.next_u64() as u8,
            2 => b.insert(at.min(b.len()), rng.next_u64() as u8),
            3 if !b.is_empty() => {
                b.remove(at);
            }
            4 => b.truncate(at),
            _ if !b.is_empty() => {
                // Overwrite a run with an interesting value (sizes, lengths).
                let v = [0u8, 0xFF, 0x7F, 0x80][(rng.next_u64() % 4) as usize];
                for k in at..(at + 4).min(b.len()) {
                    b[k] = v;
                }
            }
            _ => {}
        }
    }
    b
}

fn check(bytes: &[u8], name: &str, cfg: &SketchConfig) -> Result<(), String> {
    let r = catch_unwind(AssertUnwindSafe(|| match prepare_bytes(bytes, name, None, cfg) {
        Ok(p) => {
            let _ = inflate(&p.mask, &InflateConfig::default());
            Ok(())
        }
        Err(e) if e.to_string().starts_with(&format!("{name}: ")) => Ok(()),
        Err(e) => Err(format!("error without the file name: {e}")),
    }));
    match r {
        Ok(r) => r,
        Err(p) => Err(format!(
            "panic: {}",
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        )),
    }
}

#[test]
#[ignore]
fn damaged_images_never_panic() {
    let secs: u64 = std::env::var("FUZZ_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    let seed: u64 = std::env::var("FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or_else(|| {
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
    });
    let only: Option<u64> = std::env::var("FUZZ_ITER").ok().and_then(|s| s.parse().ok());
    // Small limits so huge declared sizes are refused quickly.
    let cfg = SketchConfig { max_side_px: 4096, max_pixels: 4 << 20, ..SketchConfig::default() };
    let seeds = seeds();
    let start = Instant::now();
    let mut iter = 0u64;
    let mut errors = 0usize;
    println!("FUZZ_SEED={seed}");
    while only.map_or(start.elapsed() < Duration::from_secs(secs), |k| iter <= k) {
        let mut rng = SplitMix64::new(seed ^ iter.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let (base, name) = &seeds[(rng.next_u64() % seeds.len() as u64) as usize];
        let input = mutate(&mut rng, base);
        if only.is_none_or(|k| k == iter) {
            if let Err(e) = check(&input, name, &cfg) {
                let dir = std::env::temp_dir().join("rdsr-fuzz");
                std::fs::create_dir_all(&dir).unwrap();
                let path = dir.join(format!("{seed}-{iter}-{name}"));
                std::fs::write(&path, &input).unwrap();
                panic!("FUZZ_SEED={seed} FUZZ_ITER={iter} ({name}, written to {}): {e}", path.display());
            }
            if prepare_bytes(&input, name, None, &cfg).is_err() {
                errors += 1;
            }
        }
        iter += 1;
    }
    println!(
        "{iter} damaged images in {:.1} s, {errors} refused with a message, no panic",
        start.elapsed().as_secs_f64()
    );
}
