//! Step 1, decoding: PNG or JPEG bytes, size-checked, to grey levels with
//! alpha composited on the background.

use super::config::SketchConfig;
use super::error::{classify, SketchError, SketchErrorKind};
use image::{DynamicImage, GrayImage, ImageReader, Limits, Luma};
use std::io::Cursor;

/// Decodes PNG or JPEG into grey levels, alpha composited on the background.
pub(super) fn decode_grey(bytes: &[u8], name: &str, cfg: &SketchConfig) -> Result<GrayImage, SketchError> {
    let err = |kind| SketchError { file: name.to_string(), kind };
    let reader = || {
        ImageReader::new(Cursor::new(bytes)).with_guessed_format().map_err(|e| err(SketchErrorKind::Io(e.to_string())))
    };
    let r = reader()?;
    match r.format() {
        Some(image::ImageFormat::Png) | Some(image::ImageFormat::Jpeg) => {}
        Some(f) => return Err(err(SketchErrorKind::NotAnImage(format!("{f:?} files are not read")))),
        None => return Err(err(SketchErrorKind::NotAnImage("unrecognised file signature".into()))),
    }
    let (width, height) = r.into_dimensions().map_err(|e| classify(e, name))?;
    if width > cfg.max_side_px || height > cfg.max_side_px || width as u64 * height as u64 > cfg.max_pixels {
        return Err(err(SketchErrorKind::TooLarge {
            width,
            height,
            max_side: cfg.max_side_px,
            max_pixels: cfg.max_pixels,
        }));
    }
    if width == 0 || height == 0 {
        return Err(err(SketchErrorKind::NotAnImage("image of zero size".into())));
    }
    if r_is_jpeg(bytes) && !has_jpeg_end(bytes) {
        return Err(err(SketchErrorKind::Truncated("JPEG data without its end-of-image marker (FF D9)".into())));
    }
    let mut r = reader()?;
    let mut limits = Limits::default();
    limits.max_image_width = Some(cfg.max_side_px);
    limits.max_image_height = Some(cfg.max_side_px);
    limits.max_alloc = Some(cfg.max_pixels * 8 + (64 << 20));
    r.limits(limits);
    let img = r.decode().map_err(|e| classify(e, name))?;
    Ok(composite_grey(&img))
}

fn r_is_jpeg(bytes: &[u8]) -> bool {
    bytes.starts_with(&[0xFF, 0xD8])
}

/// Whether a JPEG file ends with its end-of-image marker (trailing padding allowed).
/// The JPEG decoder fills a cut-off image with grey instead of failing.
fn has_jpeg_end(bytes: &[u8]) -> bool {
    let tail = &bytes[bytes.len().saturating_sub(4096)..];
    tail.windows(2).any(|w| w == [0xFF, 0xD9])
}

/// Grey level (Rec. 601 luma) with alpha composited on the background:
/// the mean colour of the opaque border pixels, or, when most of the
/// border is transparent, white or black, whichever is farther from the
/// opaque pixels' mean.
fn composite_grey(img: &DynamicImage) -> GrayImage {
    let rgba = img.to_rgba32f();
    let (w, h) = rgba.dimensions();
    let luma = |p: &image::Rgba<f32>| 0.299 * p[0] + 0.587 * p[1] + 0.114 * p[2];
    let on_border = |x: u32, y: u32| x == 0 || y == 0 || x + 1 == w || y + 1 == h;
    let (mut ba, mut bl, mut bn) = (0.0f64, 0.0f64, 0usize);
    let (mut oa, mut ol) = (0.0f64, 0.0f64);
    for (x, y, p) in rgba.enumerate_pixels() {
        let a = p[3].clamp(0.0, 1.0) as f64;
        oa += a;
        ol += a * luma(p) as f64;
        if on_border(x, y) {
            ba += a;
            bl += a * luma(p) as f64;
            bn += 1;
        }
    }
    let background = if ba >= 0.5 * bn as f64 {
        bl / ba
    } else {
        let opaque_mean = if oa > 0.0 { ol / oa } else { 1.0 };
        if opaque_mean < 0.5 {
            1.0
        } else {
            0.0
        }
    };
    GrayImage::from_fn(w, h, |x, y| {
        let p = rgba.get_pixel(x, y);
        let a = p[3].clamp(0.0, 1.0) as f64;
        let v = a * luma(p) as f64 + (1.0 - a) * background;
        Luma([(v.clamp(0.0, 1.0) * 255.0).round() as u8])
    })
}
