//! The one font of the project's pictures: DejaVu Sans (Bitstream
//! Vera licence with public-domain DejaVu changes, `formats/assets/DejaVu-LICENSE`),
//! embedded in the binaries so that every machine draws the same pixels.
//! Text is drawn with imageproc's rasteriser (ab_glyph outlines,
//! anti-aliased) on RGB8 images: the labels of `rdsr-preview`'s contact
//! sheets, `rdsr-eval`'s report pictures and `rdsr-infer`'s previews; the
//! plots register the same bytes with plotters ([`crate::plot`]).

use ab_glyph::{Font, FontRef, PxScale, ScaleFont};
use image::{Rgb, RgbImage};
use std::sync::OnceLock;

/// The embedded font file.
pub const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Text size (pixels per em) at scale 1: capitals about 8 pixels high.
pub const SIZE_PX: f32 = 11.0;

/// The parsed font.
pub fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("the embedded font parses"))
}

fn px(scale: usize) -> PxScale {
    PxScale::from(SIZE_PX * scale.max(1) as f32)
}

/// Width in pixels of `s` at `scale` (imageproc's layout: advances and kerning).
pub fn text_width(s: &str, scale: usize) -> usize {
    if s.is_empty() {
        return 0;
    }
    imageproc::drawing::text_size(px(scale), font(), s).0 as usize
}

/// Height in pixels of a line at `scale` (ascent to descent).
pub fn text_height(scale: usize) -> usize {
    font().as_scaled(px(scale)).height().ceil() as usize
}

/// Draws `s` with the top left of its line at `(x, y)` in `color`, as many
/// whole characters as fit in `max_width` pixels (never part of one), and
/// returns the width drawn. Pixels outside the image are skipped.
pub fn draw_text(
    img: &mut RgbImage,
    x: usize,
    y: usize,
    s: &str,
    color: [u8; 3],
    scale: usize,
    max_width: usize,
) -> usize {
    // The longest prefix of whole characters that fits: the whole string
    // when it does (one layout), else searched character by character.
    let end = if text_width(s, scale) <= max_width {
        s.len()
    } else {
        let ends = s.char_indices().map(|(i, ch)| i + ch.len_utf8());
        ends.take_while(|&e| text_width(&s[..e], scale) <= max_width).last().unwrap_or(0)
    };
    let shown = &s[..end];
    if shown.is_empty() {
        return 0;
    }
    imageproc::drawing::draw_text_mut(img, Rgb(color), x as i32, y as i32, px(scale), font(), shown);
    text_width(shown, scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_follow_the_scale() {
        assert_eq!(text_width("", 1), 0);
        let (w1, w2) = (text_width("ab", 1), text_width("ab", 2));
        assert!((12..=16).contains(&w1), "{w1}");
        assert!((w2 as i64 - 2 * w1 as i64).abs() <= 2, "{w1} {w2}");
        assert!(text_width("mmmm", 1) > text_width("iiii", 1), "proportional");
        assert!((10..=13).contains(&text_height(1)), "{}", text_height(1));
        assert!(text_height(2) >= 2 * text_height(1) - 1);
    }

    #[test]
    fn draws_clipped_whole_characters() {
        let (w, h) = (60u32, 20u32);
        let mut img = RgbImage::new(w, h);
        let one = text_width("i", 1);
        // Room for one character and a half: only the first is drawn.
        let drawn = draw_text(&mut img, 0, 0, "ii", [255, 0, 0], 1, one + one / 2);
        assert_eq!(drawn, one);
        let inked = |img: &RgbImage, x0: u32, x1: u32| (x0..x1).any(|x| (0..h).any(|y| img.get_pixel(x, y)[0] > 0));
        assert!(inked(&img, 0, one as u32));
        assert!(!inked(&img, one as u32 + 1, w));
        // Anti-aliased red on black: only the red channel is set.
        assert!(img.pixels().all(|p| p[1] == 0 && p[2] == 0));
        // Text running off the image does not panic; the same call draws the same pixels.
        let mut a = RgbImage::new(w, h);
        let mut b = RgbImage::new(w, h);
        draw_text(&mut a, 50, 12, "wide", [1, 2, 3], 2, usize::MAX);
        draw_text(&mut b, 50, 12, "wide", [1, 2, 3], 2, usize::MAX);
        assert_eq!(a, b);
        assert_eq!(draw_text(&mut a, 0, 0, "x", [9, 9, 9], 1, 0), 0);
    }
}
