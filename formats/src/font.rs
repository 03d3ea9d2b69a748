//! A tiny 5x7 bitmap font and a function that draws a string into an RGB8
//! buffer, for the labels of `rdsr-preview`'s contact sheets and
//! `rdsr-train`'s plots.
//!
//! Why hand-written: the labels need ~45 glyphs (a-z, 0-9, space and
//! `_ - . : / ( ) ?`); a font crate (and a font file to ship or find on
//! the user's machine) would be a rasteriser, a file format and a
//! dependency for what is a 300-byte table here, and there is no maintained
//! tiny-bitmap-font crate worth depending on for that. The glyphs follow
//! the classic 5x7 LCD character shapes.
//!
//! Letters are drawn with capital shapes whatever their case: at 5x7 a
//! capital uses the whole cell and reads clearly, while lowercase would
//! leave 3-4 rows of x-height and no room for descenders. Characters
//! without a glyph are drawn as `?`.

/// Glyph cell width and height in pixels (at scale 1).
pub const GLYPH_W: usize = 5;
pub const GLYPH_H: usize = 7;
/// Horizontal advance per character (glyph plus one column of space).
pub const ADVANCE: usize = GLYPH_W + 1;

/// `(character, rows top to bottom)`; in each row bit 4 is the leftmost
/// column and bit 0 the rightmost.
const GLYPHS: [(char, [u8; GLYPH_H]); 45] = [
    ('a', [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('b', [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110]),
    ('c', [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('d', [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100]),
    ('e', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111]),
    ('f', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('g', [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111]),
    ('h', [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('i', [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('j', [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('k', [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001]),
    ('l', [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111]),
    ('m', [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001]),
    ('n', [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001]),
    ('o', [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('p', [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('q', [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101]),
    ('r', [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001]),
    ('s', [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110]),
    ('t', [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100]),
    ('u', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('v', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('w', [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010]),
    ('x', [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001]),
    ('y', [0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100]),
    ('z', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111]),
    ('0', [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110]),
    ('1', [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('2', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111]),
    ('3', [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110]),
    ('4', [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010]),
    ('5', [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110]),
    ('6', [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110]),
    ('7', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000]),
    ('8', [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110]),
    ('9', [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100]),
    (' ', [0, 0, 0, 0, 0, 0, 0]),
    ('_', [0, 0, 0, 0, 0, 0, 0b11111]),
    ('-', [0, 0, 0, 0b11111, 0, 0, 0]),
    ('.', [0, 0, 0, 0, 0, 0b01100, 0b01100]),
    (':', [0, 0b01100, 0b01100, 0, 0b01100, 0b01100, 0]),
    ('/', [0, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0]),
    ('(', [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010]),
    (')', [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000]),
    ('?', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0, 0b00100]),
];

/// The rows of `c`'s glyph (letters case-insensitively; `?` for a
/// character the font lacks).
pub fn glyph(c: char) -> [u8; GLYPH_H] {
    let c = c.to_ascii_lowercase();
    GLYPHS
        .iter()
        .find(|(g, _)| *g == c)
        .or_else(|| GLYPHS.iter().find(|(g, _)| *g == '?'))
        .map(|(_, rows)| *rows)
        .expect("the table has '?'")
}

/// Whether the font has a glyph of its own for `c`.
pub fn has_glyph(c: char) -> bool {
    let c = c.to_ascii_lowercase();
    GLYPHS.iter().any(|(g, _)| *g == c)
}

/// Width in pixels of `s` drawn at `scale` (no trailing space column).
pub fn text_width(s: &str, scale: usize) -> usize {
    let n = s.chars().count();
    if n == 0 {
        0
    } else {
        (n * ADVANCE - 1) * scale
    }
}

/// Height in pixels of a line drawn at `scale`.
pub fn text_height(scale: usize) -> usize {
    GLYPH_H * scale
}

/// Draws `s` into the RGB8 image `rgb` (`width` pixels a row) with its top
/// left corner at `(x, y)`, each font pixel a `scale x scale` block of
/// `color`. Only whole characters that fit within `max_width` pixels from
/// `x` are drawn, and pixels outside the image are clipped. Returns the
/// width drawn.
#[allow(clippy::too_many_arguments)]
pub fn draw_text(
    rgb: &mut [u8],
    width: usize,
    x: usize,
    y: usize,
    s: &str,
    color: [u8; 3],
    scale: usize,
    max_width: usize,
) -> usize {
    let height = if width == 0 { 0 } else { rgb.len() / (3 * width) };
    let scale = scale.max(1);
    let mut drawn = 0;
    for (i, c) in s.chars().enumerate() {
        let x0 = x + i * ADVANCE * scale;
        if (i * ADVANCE + GLYPH_W) * scale > max_width {
            break;
        }
        let rows = glyph(c);
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits & (1 << (GLYPH_W - 1 - col)) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    let py = y + r * scale + dy;
                    if py >= height {
                        continue;
                    }
                    for dx in 0..scale {
                        let px = x0 + col * scale + dx;
                        if px >= width {
                            continue;
                        }
                        let o = 3 * (py * width + px);
                        rgb[o..o + 3].copy_from_slice(&color);
                    }
                }
            }
        }
        drawn = (i * ADVANCE + GLYPH_W) * scale;
    }
    drawn
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glyphs_fit_the_cell_and_are_distinct() {
        for (c, rows) in GLYPHS {
            assert!(rows.iter().all(|r| *r < 32), "{c:?} wider than 5 columns");
        }
        for (i, (a, ra)) in GLYPHS.iter().enumerate() {
            for (b, rb) in &GLYPHS[i + 1..] {
                assert_ne!(a, b);
                assert!(ra != rb || *a == ' ', "{a:?} and {b:?} look alike");
            }
        }
        for c in "abcdefghijklmnopqrstuvwxyz0123456789 _-.:/()?".chars() {
            assert!(has_glyph(c), "{c:?}");
        }
        assert_eq!(glyph('A'), glyph('a'));
        assert_eq!(glyph('#'), glyph('?'));
        assert!(!has_glyph('#'));
    }

    #[test]
    fn draws_clipped_whole_characters() {
        let (w, h) = (20usize, 9usize);
        let mut img = vec![0u8; 3 * w * h];
        // "i" at scale 1: top row 01110 -> columns 1..=3 of row 0.
        let drawn = draw_text(&mut img, w, 0, 0, "ii", [255, 0, 0], 1, 8);
        assert_eq!(drawn, 5, "the second 'i' does not fit in 8 px");
        let px = |img: &[u8], x: usize, y: usize| img[3 * (y * w + x)];
        assert_eq!((px(&img, 0, 0), px(&img, 1, 0), px(&img, 3, 0), px(&img, 4, 0)), (0, 255, 255, 0));
        assert_eq!(px(&img, 2, 3), 255);
        assert!((6..w).all(|x| (0..h).all(|y| px(&img, x, y) == 0)));
        // Scale 2 and clipping at the image edge do not panic.
        let mut img2 = vec![0u8; 3 * w * h];
        draw_text(&mut img2, w, 15, 5, "w", [1, 2, 3], 2, usize::MAX);
        assert_eq!(text_width("ab", 2), 22);
        assert_eq!(text_width("", 1), 0);
    }
}
