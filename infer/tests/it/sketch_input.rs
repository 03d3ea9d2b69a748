//! Sketch input: a dataset sketch handed over as a dark-on-white JPEG at
//! 3x size comes back as the dataset's sketch and mask; every bad input is
//! named with its file and what is wrong.

use crate::common;

use common::*;
use image::{DynamicImage, GrayImage, Luma, Rgba, RgbaImage};
use rdsr_infer::sketch_input::{prepare_bytes, Prepared, SketchConfig, SketchErrorKind};

fn png(img: &DynamicImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

fn jpeg(img: &GrayImage, quality: u8) -> Vec<u8> {
    let mut out = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, quality).encode_image(img).unwrap();
    out
}

/// `img` scaled up `k` times (nearest), optionally inverted (255 line -> black on white).
fn upscale(img: &GrayImage, k: u32, invert: bool) -> GrayImage {
    GrayImage::from_fn(img.width() * k, img.height() * k, |x, y| {
        let v = img.get_pixel(x / k, y / k)[0];
        Luma([if invert { 255 - v } else { v }])
    })
}

fn extent(img: &GrayImage) -> f64 {
    rdsr_formats::measure::mask_extent::mask_extent(img.as_raw(), img.width() as usize).unwrap() as f64
}

fn image_bbox(img: &GrayImage) -> (i32, i32, i32, i32) {
    let mut b = (i32::MAX, i32::MAX, i32::MIN, i32::MIN);
    for (x, y, p) in img.enumerate_pixels() {
        if p[0] > 0 {
            let (x, y) = (x as i32, y as i32);
            b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
        }
    }
    b
}

fn shifted(img: &GrayImage, dx: i32, dy: i32) -> GrayImage {
    GrayImage::from_fn(img.width(), img.height(), |x, y| {
        let (sx, sy) = (x as i32 - dx, y as i32 - dy);
        if sx < 0 || sy < 0 || sx >= img.width() as i32 || sy >= img.height() as i32 {
            Luma([0])
        } else {
            *img.get_pixel(sx as u32, sy as u32)
        }
    })
}

/// The integer shift (within 10 px) of the original that best matches the
/// prepared mask: the preprocessing centres the strokes' box, the dataset
/// centres the object's surface centroid, so placement is not recoverable.
fn best_shift(original: &GrayImage, got: &GrayImage) -> (i32, i32) {
    let mut best = (0, 0, -1.0);
    for dy in -10..=10 {
        for dx in -10..=10 {
            let v = iou(&shifted(original, dx, dy), got);
            if v > best.2 {
                best = (dx, dy, v);
            }
        }
    }
    (best.0, best.1)
}

/// Line IoU within one pixel: a line pixel of either image counts as
/// matched when the other has a line pixel within 1 px (8-neighbourhood);
/// matched / (all line pixels of both), so 1 for equal images.
fn line_iou_1px(a: &GrayImage, b: &GrayImage) -> f64 {
    let near = |img: &GrayImage, x: u32, y: u32| {
        (-1i32..=1).any(|dy| {
            (-1i32..=1).any(|dx| {
                let (sx, sy) = (x as i32 + dx, y as i32 + dy);
                sx >= 0 && sy >= 0 && sx < 128 && sy < 128 && img.get_pixel(sx as u32, sy as u32)[0] > 0
            })
        })
    };
    let (mut matched, mut total) = (0usize, 0usize);
    for (x, y, p) in a.enumerate_pixels() {
        if p[0] > 0 {
            total += 1;
            matched += near(b, x, y) as usize;
        }
    }
    for (x, y, p) in b.enumerate_pixels() {
        if p[0] > 0 {
            total += 1;
            matched += near(a, x, y) as usize;
        }
    }
    matched as f64 / total.max(1) as f64
}

struct Back {
    mask_iou: f64,
    sketch_iou: f64,
    sketch_iou_1px: f64,
    prepared: Prepared,
}

fn round_trip(sketch: &GrayImage, mask: &GrayImage, with_mask: bool) -> Back {
    let cfg = SketchConfig { target_extent_px: extent(mask), ..SketchConfig::default() };
    let input = jpeg(&upscale(sketch, 3, true), 90);
    let mask_png = png(&DynamicImage::ImageLuma8(upscale(mask, 3, false)));
    let m = with_mask.then_some((mask_png.as_slice(), "mask.png"));
    let p = prepare_bytes(&input, "sketch.jpg", m, &cfg).unwrap();
    // With the mask, its box is centred: the fixtures' boxes have odd
    // min + max, so that is an integer shift of the original.
    let (dx, dy) = if with_mask {
        let b = image_bbox(mask);
        ((127 - (b.0 + b.2)) / 2, (127 - (b.1 + b.3)) / 2)
    } else {
        best_shift(mask, &p.mask)
    };
    let (sm, ss) = (shifted(mask, dx, dy), shifted(sketch, dx, dy));
    Back {
        mask_iou: iou(&sm, &p.mask),
        sketch_iou: iou(&ss, &p.sketch),
        sketch_iou_1px: line_iou_1px(&ss, &p.sketch),
        prepared: p,
    }
}

#[test]
fn dataset_sketches_come_back_from_a_3x_jpeg() {
    for f in FIXTURES {
        let sketch = load_l8(&format!("{f}.sketch.png"));
        let mask = load_l8(&format!("{f}.mask.png"));
        for with_mask in [false, true] {
            let b = round_trip(&sketch, &mask, with_mask);
            println!(
                "{f} (mask given: {with_mask}): mask IoU {:.4}, sketch IoU {:.4}, within 1 px {:.4}, scale {:.4}, stroke width {:.2} px",
                b.mask_iou, b.sketch_iou, b.sketch_iou_1px, b.prepared.scale, b.prepared.stroke_width_px
            );
            assert!(b.prepared.dark_on_light);
            assert!(!b.prepared.restroked, "{f}: the dataset's lines are already the dataset's width");
            assert!(b.mask_iou >= 0.95, "{f} (mask given: {with_mask}): mask IoU {}", b.mask_iou);
            // The mask's box, or the strokes' box and their pixel grid (the
            // scale within 0.05 % of 1/3, see `Grid::aligned`), fix the crop:
            // the lines come back pixel for pixel.
            assert!((b.prepared.scale - 1.0 / 3.0).abs() < 2e-4, "{f}: scale {}", b.prepared.scale);
            assert!(b.sketch_iou >= 0.95, "{f} (mask given: {with_mask}): sketch IoU {}", b.sketch_iou);
        }
    }
}

/// A 128x128 line drawing of an ellipse, 1.25 px wide at 4x4 coverage 1/2 (as the NPR stage draws).
fn ellipse_drawing() -> (GrayImage, GrayImage) {
    let inside = |u: f64, v: f64| ((u - 63.5) / 40.0).powi(2) + ((v - 63.5) / 25.0).powi(2);
    let sketch = GrayImage::from_fn(128, 128, |x, y| {
        let mut n = 0;
        for a in 0..4 {
            for b in 0..4 {
                let (u, v) = (x as f64 - 0.375 + b as f64 * 0.25, y as f64 - 0.375 + a as f64 * 0.25);
                // Distance to the ellipse, to first order: (F - 1) / |grad F|.
                let (gx, gy) = (2.0 * (u - 63.5) / 1600.0, 2.0 * (v - 63.5) / 625.0);
                let d = (inside(u, v) - 1.0).abs() / (gx * gx + gy * gy).sqrt().max(1e-9);
                n += (d <= 0.625) as usize;
            }
        }
        Luma([if n >= 8 { 255 } else { 0 }])
    });
    let mask = mask_from(|u, v| inside(u, v) <= 1.0);
    (sketch, mask)
}

#[test]
fn synthetic_ellipse_comes_back() {
    let (sketch, mask) = ellipse_drawing();
    let b = round_trip(&sketch, &mask, false);
    println!(
        "ellipse: mask IoU {:.4}, sketch IoU {:.4}, within 1 px {:.4}, stroke width {:.2}",
        b.mask_iou, b.sketch_iou, b.sketch_iou_1px, b.prepared.stroke_width_px
    );
    assert!(b.mask_iou >= 0.97);
    assert!(b.sketch_iou >= 0.6);
    assert!(b.sketch_iou_1px >= 0.98);
}

#[test]
fn polarity_alpha_and_stroke_width_do_not_matter() {
    let (sketch, mask) = ellipse_drawing();
    let cfg = SketchConfig { target_extent_px: extent(&mask), ..SketchConfig::default() };
    let reference = prepare_bytes(&png(&DynamicImage::ImageLuma8(sketch.clone())), "a.png", None, &cfg).unwrap();
    assert!(iou(&reference.mask, &mask) >= 0.97);
    // Light on dark at 5x, strokes thickened to ~9 px.
    let big = upscale(&sketch, 5, false);
    let thick = imageproc::morphology::dilate(&big, imageproc::distance_transform::Norm::L2, 3);
    let p = prepare_bytes(&png(&DynamicImage::ImageLuma8(thick)), "b.png", None, &cfg).unwrap();
    assert!(!p.dark_on_light);
    assert!(p.stroke_width_px > 7.0, "{}", p.stroke_width_px);
    println!(
        "thick light-on-dark: mask IoU {:.4}, line IoU within 1 px {:.4}",
        iou(&p.mask, &reference.mask),
        line_iou_1px(&p.sketch, &reference.sketch)
    );
    assert!(iou(&p.mask, &reference.mask) >= 0.95);
    assert!(line_iou_1px(&p.sketch, &reference.sketch) >= 0.95);
    // Black strokes on a transparent page.
    let rgba = RgbaImage::from_fn(256, 256, |x, y| {
        let on = sketch.get_pixel(x / 2, y / 2)[0] > 0;
        if on {
            Rgba([0, 0, 0, 255])
        } else {
            Rgba([0, 0, 0, 0])
        }
    });
    let p = prepare_bytes(&png(&DynamicImage::ImageRgba8(rgba)), "c.png", None, &cfg).unwrap();
    assert!(p.dark_on_light);
    assert!(iou(&p.mask, &reference.mask) >= 0.95);
    // A 1 px line on a 1000 px page survives the downscaling.
    let fine = GrayImage::from_fn(1000, 1000, |x, y| {
        let (u, v) = ((x as f64 - 499.5) / 300.0, (y as f64 - 499.5) / 187.5);
        let r = (u * u + v * v).sqrt();
        Luma([if (r - 1.0).abs() * 240.0 < 0.5 { 0 } else { 255 }])
    });
    let p = prepare_bytes(&png(&DynamicImage::ImageLuma8(fine)), "d.png", None, &cfg).unwrap();
    println!("1 px line at 1000 px: mask IoU {:.4}", iou(&p.mask, &reference.mask));
    assert!(iou(&p.mask, &reference.mask) >= 0.95);
}

fn kind(bytes: &[u8], name: &str, cfg: &SketchConfig) -> (SketchErrorKind, String) {
    let e = prepare_bytes(bytes, name, None, cfg).unwrap_err();
    let msg = e.to_string();
    assert!(msg.starts_with(&format!("{name}: ")), "{msg}");
    (e.kind, msg)
}

#[test]
fn bad_inputs_get_their_message() {
    let cfg = SketchConfig::default();
    let good = std::fs::read(data("vase-bottle_l0_v00.sketch.png")).unwrap();
    let (k, m) = kind(b"P3 this is not an image", "notes.txt", &cfg);
    assert!(matches!(k, SketchErrorKind::NotAnImage(_)), "{m}");
    assert!(m.contains("not a PNG or JPEG image"), "{m}");
    let (k, m) = kind(&good[..good.len() / 2], "cut.png", &cfg);
    assert!(matches!(k, SketchErrorKind::Truncated(_)), "{m}");
    println!("{m}");
    let jpg = jpeg(&upscale(&load_l8("vase-bottle_l0_v00.sketch.png"), 2, true), 90);
    let (k, m) = kind(&jpg[..jpg.len() * 2 / 3], "cut.jpg", &cfg);
    println!("{m}");
    assert!(matches!(k, SketchErrorKind::Truncated(_) | SketchErrorKind::NotAnImage(_)), "{m}");
    let white = png(&DynamicImage::ImageLuma8(GrayImage::from_pixel(300, 200, Luma([250]))));
    let (k, m) = kind(&white, "blank.png", &cfg);
    assert!(matches!(k, SketchErrorKind::Uniform { .. }), "{m}");
    assert!(m.contains("empty or uniform image"), "{m}");
    // An open arc encloses nothing.
    let arc = GrayImage::from_fn(200, 200, |x, y| {
        let (u, v) = (x as f64 - 100.0, y as f64 - 100.0);
        let on = ((u * u + v * v).sqrt() - 60.0).abs() < 2.0 && v < 20.0;
        Luma([if on { 0 } else { 255 }])
    });
    let (k, m) = kind(&png(&DynamicImage::ImageLuma8(arc)), "arc.png", &cfg);
    assert!(matches!(k, SketchErrorKind::EnclosesNothing { .. }), "{m}");
    assert!(m.contains("enclose nothing"), "{m}");
    let wide = png(&DynamicImage::ImageLuma8(GrayImage::from_pixel(9000, 4, Luma([255]))));
    let (k, m) = kind(&wide, "wide.png", &cfg);
    assert!(matches!(k, SketchErrorKind::TooLarge { width: 9000, height: 4, .. }), "{m}");
    assert!(m.contains("above the size limit"), "{m}");
    let small = SketchConfig { max_pixels: 10_000, ..SketchConfig::default() };
    let (k, _) = kind(&good, "limit.png", &small);
    assert!(matches!(k, SketchErrorKind::TooLarge { .. }));
    // A mask of another size names the mask.
    let sketch = png(&DynamicImage::ImageLuma8(upscale(&load_l8("vase-bottle_l0_v00.sketch.png"), 1, true)));
    let mask = png(&DynamicImage::ImageLuma8(GrayImage::from_pixel(64, 64, Luma([0]))));
    let e = prepare_bytes(&sketch, "s.png", Some((&mask, "m.png")), &cfg).unwrap_err();
    assert!(e.to_string().starts_with("m.png: mask is 64x64 pixels, the sketch 128x128"), "{e}");
}

/// 1.25 px lines (4x4 coverage 1/2, as the NPR stage draws) where `dist`,
/// the distance in pixels to the drawn curves, is at most 0.625.
fn line_drawing(dist: impl Fn(f64, f64) -> f64) -> GrayImage {
    GrayImage::from_fn(128, 128, |x, y| {
        let mut n = 0;
        for a in 0..4 {
            for b in 0..4 {
                let (u, v) = (x as f64 - 0.375 + b as f64 * 0.25, y as f64 - 0.375 + a as f64 * 0.25);
                n += (dist(u, v) <= 0.625) as usize;
            }
        }
        Luma([if n >= 8 { 255 } else { 0 }])
    })
}

#[test]
fn stroke_ends_are_joined_and_narrow_spaces_stay_outside() {
    // A circle of radius 40 with a 5 px gap at the top.
    let circle = line_drawing(|u, v| {
        let (dx, dy) = (u - 63.5, v - 63.5);
        let r = (dx * dx + dy * dy).sqrt();
        if dy < 0.0 && dx.abs() < 2.5 {
            f64::INFINITY
        } else {
            (r - 40.0).abs()
        }
    });
    let disc = mask_from(|u, v| (u - 63.5).powi(2) + (v - 63.5).powi(2) <= 1600.0);
    let input = png(&DynamicImage::ImageLuma8(circle));
    let cfg = SketchConfig { target_extent_px: extent(&disc), ..SketchConfig::default() };
    let p = prepare_bytes(&input, "open-circle.png", None, &cfg).unwrap();
    let got = iou(&p.mask, &disc);
    println!("circle with a 5 px gap: mask IoU {got:.4}");
    assert!(got >= 0.97, "{got}");
    let short = SketchConfig { close_gap_px: 3.0, ..cfg.clone() };
    let e = prepare_bytes(&input, "open-circle.png", None, &short).unwrap_err();
    assert!(matches!(e.kind, SketchErrorKind::EnclosesNothing { .. }), "{e}");
    // Two closed boxes 3.6 px apart (off the pixel centres): the space between them is outside (a
    // closing of every stroke by the gap width would fill it).
    let boxes = [(30.3, 20.3, 61.7, 99.7), (65.3, 20.3, 96.7, 99.7)];
    let edge = |u: f64, v: f64, (x0, y0, x1, y1): (f64, f64, f64, f64)| {
        let (dx, dy) = ((u - x0).min(x1 - u), (v - y0).min(y1 - v));
        if dx >= 0.0 && dy >= 0.0 {
            dx.min(dy)
        } else {
            (dx.min(0.0).powi(2) + dy.min(0.0).powi(2)).sqrt()
        }
    };
    let drawing = line_drawing(|u, v| edge(u, v, boxes[0]).min(edge(u, v, boxes[1])));
    let truth = mask_from(|u, v| boxes.iter().any(|&(x0, y0, x1, y1)| u > x0 && u < x1 && v > y0 && v < y1));
    let cfg = SketchConfig { target_extent_px: extent(&truth), ..SketchConfig::default() };
    let p = prepare_bytes(&png(&DynamicImage::ImageLuma8(drawing)), "two-boxes.png", None, &cfg).unwrap();
    // The drawing's box is centred in the frame: compare at the best shift.
    let (dx, dy) = best_shift(&truth, &p.mask);
    let got = iou(&shifted(&truth, dx, dy), &p.mask);
    let (gx0, gx1) = ((63 + dx) as u32, (64 + dx) as u32);
    let between = (25..96).filter(|&y| p.mask.get_pixel(gx0, y)[0] > 0 || p.mask.get_pixel(gx1, y)[0] > 0).count();
    println!("two boxes 3.6 px apart: mask IoU {got:.4}, {between} rows filled between them");
    assert_eq!(between, 0);
    assert!(got >= 0.97, "{got}");
}
