//! Plots drawn with plotters on an RGB8 buffer (its bitmap backend, no
//! font lookup on the machine: the embedded font of [`crate::font`] is
//! registered as plotters' `sans-serif`), so that every machine writes the
//! same PNG bytes: `rdsr-train`'s loss curves and `rdsr-eval`'s bar charts.

use plotters::coord::Shift;
use plotters::prelude::*;

/// The drawing area of a picture.
pub type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

/// A drawing's error (plotters' errors, boxed).
pub type PlotError = Box<dyn std::error::Error>;

/// The font family of the plots' text.
pub const FAMILY: &str = "sans-serif";

/// Registers the embedded font with plotters (once per process).
fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if plotters::style::register_font(FAMILY, FontStyle::Normal, crate::font::FONT_BYTES).is_err() {
            unreachable!("the embedded font parses (crate::font::font checks the same bytes)");
        }
    });
}

/// The RGB8 pixels of a `width x height` picture on white, drawn by `draw`.
pub fn draw_rgb(width: u32, height: u32, draw: impl FnOnce(&Area) -> Result<(), PlotError>) -> Result<Vec<u8>, String> {
    register_font();
    let mut buf = vec![255u8; 3 * width as usize * height as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        draw(&root).map_err(|e| format!("drawing a plot: {e}"))?;
        root.present().map_err(|e| format!("drawing a plot: {e}"))?;
    }
    Ok(buf)
}

/// The plots' text style: the embedded font at `size` pixels in colour `c`.
pub fn text_style(size: u32, c: [u8; 3]) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&colour(c))
}

/// An RGB colour of plotters from bytes.
pub fn colour(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_the_same_pixels_every_time() {
        let draw = |area: &Area| -> Result<(), PlotError> {
            area.draw(&Text::new("12.5", (5, 5), text_style(14, [0, 0, 0])))?;
            area.draw(&Rectangle::new([(20, 20), (40, 30)], colour([200, 0, 0]).filled()))?;
            Ok(())
        };
        let a = draw_rgb(64, 40, draw).unwrap();
        let b = draw_rgb(64, 40, draw).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.len(), 3 * 64 * 40);
        let at = |x: usize, y: usize| &a[3 * (y * 64 + x)..3 * (y * 64 + x) + 3];
        assert_eq!(at(30, 25), [200, 0, 0]);
        assert_eq!(at(60, 38), [255, 255, 255]);
        // The text left ink in its corner.
        assert!((5..25).any(|x| (5..18).any(|y| at(x, y)[0] < 128)));
    }
}
