//! PNG encoding and decoding of the sample images through `image`: L8
//! (masks, silhouettes, sketches), L16 (depth) and RGB8 (normal maps).
//! Fast compression (image's default in 0.25): 13-35x faster to encode than
//! the default level at about the same size for these small images.

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder};

/// Pixel layout of an image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    L8,
    L16,
    Rgb8,
}

fn encode(data: &[u8], width: u32, height: u32, color: ExtendedColorType) -> Vec<u8> {
    let mut out = Vec::with_capacity(data.len() / 4 + 128);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(data, width, height, color)
        .expect("in-memory PNG encoding of a correctly sized buffer");
    out
}

/// 8-bit grey PNG of `width * height` bytes.
pub fn encode_l8(data: &[u8], width: u32, height: u32) -> Vec<u8> {
    assert_eq!(data.len(), (width * height) as usize);
    encode(data, width, height, ExtendedColorType::L8)
}

/// 16-bit grey PNG.
pub fn encode_l16(data: &[u16], width: u32, height: u32) -> Vec<u8> {
    assert_eq!(data.len(), (width * height) as usize);
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_ne_bytes()).collect();
    encode(&bytes, width, height, ExtendedColorType::L16)
}

/// 8-bit RGB PNG of `3 * width * height` bytes.
pub fn encode_rgb8(data: &[u8], width: u32, height: u32) -> Vec<u8> {
    assert_eq!(data.len(), (3 * width * height) as usize);
    encode(data, width, height, ExtendedColorType::Rgb8)
}

/// A decoded image: its size and pixels (`L16` as native `u16`s in `wide`).
#[derive(Debug, Clone, PartialEq)]
pub struct Decoded {
    pub width: u32,
    pub height: u32,
    pub layout: Layout,
    /// L8 or RGB8 pixels.
    pub bytes: Vec<u8>,
    /// L16 pixels.
    pub wide: Vec<u16>,
}

/// Decodes a PNG that must have `layout`; the error says what was found.
pub fn decode(png: &[u8], layout: Layout) -> Result<Decoded, String> {
    let img = image::load_from_memory_with_format(png, image::ImageFormat::Png).map_err(|e| format!("bad PNG: {e}"))?;
    let (width, height) = (img.width(), img.height());
    let found = img.color();
    let ok = matches!(
        (layout, found),
        (Layout::L8, image::ColorType::L8)
            | (Layout::L16, image::ColorType::L16)
            | (Layout::Rgb8, image::ColorType::Rgb8)
    );
    if !ok {
        return Err(format!("PNG is {found:?}, expected {layout:?}"));
    }
    Ok(match layout {
        Layout::L16 => Decoded { width, height, layout, bytes: Vec::new(), wide: img.into_luma16().into_raw() },
        Layout::L8 => Decoded { width, height, layout, bytes: img.into_luma8().into_raw(), wide: Vec::new() },
        Layout::Rgb8 => Decoded { width, height, layout, bytes: img.into_rgb8().into_raw(), wide: Vec::new() },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        let l8: Vec<u8> = (0..12).map(|i| i * 20).collect();
        let d = decode(&encode_l8(&l8, 4, 3), Layout::L8).unwrap();
        assert_eq!((d.width, d.height, d.bytes), (4, 3, l8.clone()));
        let l16: Vec<u16> = (0..12).map(|i| i * 5000 + 1).collect();
        assert_eq!(decode(&encode_l16(&l16, 3, 4), Layout::L16).unwrap().wide, l16);
        let rgb: Vec<u8> = (0..36).map(|i| i * 7).collect();
        assert_eq!(decode(&encode_rgb8(&rgb, 4, 3), Layout::Rgb8).unwrap().bytes, rgb);
        assert!(decode(&encode_l8(&l8, 4, 3), Layout::Rgb8).unwrap_err().contains("expected Rgb8"));
        assert!(decode(b"not a png", Layout::L8).is_err());
        // Deterministic bytes.
        assert_eq!(encode_l8(&l8, 4, 3), encode_l8(&l8, 4, 3));
    }
}
