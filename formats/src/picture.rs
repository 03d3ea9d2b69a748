//! Drawing on RGB8 pictures: image's [`RgbImage`] with imageproc's
//! rectangles and lines and the embedded font ([`crate::font`]), the one
//! canvas of the contact sheets, the previews and the report pictures.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

/// A `width x height` picture filled with `colour`.
pub fn picture(width: usize, height: usize, colour: [u8; 3]) -> RgbImage {
    RgbImage::from_pixel(width as u32, height as u32, Rgb(colour))
}

/// The drawing operations of the project's pictures. Everything is
/// clipped to the picture: drawing outside it is not an error.
pub trait Draw {
    /// The colour at `(x, y)` (inside the picture).
    fn get(&self, x: usize, y: usize) -> [u8; 3];
    /// Sets one pixel.
    fn set(&mut self, x: usize, y: usize, c: [u8; 3]);
    /// Fills the `w x h` rectangle with its top left at `(x, y)`.
    fn fill_rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]);
    /// Copies `src` scaled by an integer factor (nearest) with its top left at `(x, y)`.
    fn blit(&mut self, src: &RgbImage, x: usize, y: usize, scale: usize);
    /// A one-pixel segment between two pixel centres.
    fn line(&mut self, a: (f32, f32), b: (f32, f32), c: [u8; 3]);
    /// Draws `s` with the top left of its line at `(x, y)`, in whole
    /// characters up to `max_width` pixels; returns the width drawn.
    fn text_within(&mut self, x: usize, y: usize, s: &str, c: [u8; 3], scale: usize, max_width: usize) -> usize;
    /// [`Draw::text_within`] up to the picture's right edge.
    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3], scale: usize) -> usize;
    /// The picture as PNG.
    fn png(&self) -> Vec<u8>;
}

impl Draw for RgbImage {
    fn get(&self, x: usize, y: usize) -> [u8; 3] {
        self.get_pixel(x as u32, y as u32).0
    }

    fn set(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.width() as usize && y < self.height() as usize {
            self.put_pixel(x as u32, y as u32, Rgb(c));
        }
    }

    fn fill_rect(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]) {
        if w > 0 && h > 0 {
            draw_filled_rect_mut(self, Rect::at(x as i32, y as i32).of_size(w as u32, h as u32), Rgb(c));
        }
    }

    fn blit(&mut self, src: &RgbImage, x: usize, y: usize, scale: usize) {
        let s = scale.max(1);
        for sy in 0..src.height() as usize * s {
            for sx in 0..src.width() as usize * s {
                self.set(x + sx, y + sy, src.get(sx / s, sy / s));
            }
        }
    }

    fn line(&mut self, a: (f32, f32), b: (f32, f32), c: [u8; 3]) {
        draw_line_segment_mut(self, a, b, Rgb(c));
    }

    fn text_within(&mut self, x: usize, y: usize, s: &str, c: [u8; 3], scale: usize, max_width: usize) -> usize {
        crate::font::draw_text(self, x, y, s, c, scale, max_width)
    }

    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3], scale: usize) -> usize {
        let room = (self.width() as usize).saturating_sub(x);
        self.text_within(x, y, s, c, scale, room)
    }

    fn png(&self) -> Vec<u8> {
        crate::png::encode_rgb8(self.as_raw(), self.width(), self.height())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drawing_is_clipped_to_the_picture() {
        let mut p = picture(8, 6, [255, 255, 255]);
        p.fill_rect(6, 4, 10, 10, [1, 2, 3]);
        assert_eq!((p.get(7, 5), p.get(5, 5)), ([1, 2, 3], [255, 255, 255]));
        p.set(100, 100, [0, 0, 0]);
        let mut src = picture(2, 1, [9, 9, 9]);
        src.set(1, 0, [7, 7, 7]);
        p.blit(&src, 0, 0, 2);
        assert_eq!((p.get(1, 1), p.get(2, 0), p.get(4, 0)), ([9, 9, 9], [7, 7, 7], [255, 255, 255]));
        p.line((0.0, 5.0), (20.0, 5.0), [0, 0, 0]);
        assert_eq!(p.get(3, 5), [0, 0, 0]);
        assert_eq!(p.text(7, 0, "abc", [0, 0, 0], 1), 0, "no room for a character");
        assert!(!p.png().is_empty());
    }
}
