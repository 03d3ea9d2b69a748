//! Any drawing a person hands over, brought into the dataset's form: a
//! 128x128 binary sketch (255 = line of 1.25 px on 0, as `configs/npr.toml`
//! draws them) and its silhouette (255 inside).
//!
//! Steps, each in its own file; this one runs them in order
//! ([`prepare_bytes`]), `config.rs` holds the settings and `error.rs` the
//! errors:
//! 1. **Decode** (`decode.rs`) PNG or JPEG (grey, RGB, RGBA, 8 or 16 bit)
//!    after checking the size against the limits; alpha is composited on
//!    the background colour (the border's colour; for a transparent
//!    border, the opposite of the opaque pixels, so black strokes on
//!    transparency stay visible).
//! 2. **Binarise** (`binarise.rs`) with Otsu's threshold (imageproc); the
//!    side of the threshold most border pixels are on is the paper, so
//!    dark-on-light and light-on-dark both work.
//! 3. **Crop and scale** (`grid.rs`): the strokes' bounding box is centred
//!    in the frame and scaled so the object's extent (the larger box side,
//!    less the stroke width, since the outline's centre line is the
//!    silhouette's edge) is `target_extent_px`. With a mask, its box sets
//!    both.
//! 4. **Grid phase** (`grid.rs`): the frame is moved by under half a pixel
//!    so that the fewest output pixels are partly on a stroke: an enlarged
//!    raster (a dataset sketch saved at 3x) lands pixel on pixel.
//! 5. **Line width** (`grid.rs`, `strokes.rs`): the strokes are resampled
//!    onto a grid `supersample` times finer than 128x128. Strokes whose
//!    width, scaled, is within `keep_width_within_px` of `line_width_px`
//!    are kept as drawn; others are thinned to one-cell centre lines
//!    (Zhang-Suen; imageproc has no thinning) and redrawn `line_width_px`
//!    wide. An output pixel is a line pixel when at least `coverage` of its
//!    cells are, as the NPR stage rasterises.
//! 6. **Silhouette** (`silhouette.rs`): free stroke ends are linked to the
//!    nearest other stroke within `close_gap_px`, a flood from the border
//!    (imageproc) stops at the strokes and links, and outline strokes are
//!    split along their middle (see `flood_silhouette`). An output pixel is
//!    inside at half its cells. A given mask replaces this step.

mod binarise;
mod config;
mod decode;
mod error;
mod grid;
mod silhouette;
mod strokes;

pub use config::{SketchConfig, DEFAULT_TARGET_EXTENT_PX};
pub use error::{SketchError, SketchErrorKind};

use binarise::{binarise, stroke_width};
use decode::decode_grey;
use grid::Grid;
use image::GrayImage;
use silhouette::flood_silhouette;
use std::path::Path;
use strokes::{thin, widen};

/// A drawing in the dataset's form.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// 128x128, 255 on lines.
    pub sketch: GrayImage,
    /// 128x128, 255 inside the object.
    pub mask: GrayImage,
    /// Output pixels per input pixel.
    pub scale: f64,
    /// Estimated stroke width in input pixels.
    pub stroke_width_px: f64,
    /// Whether the strokes were thinned and redrawn `line_width_px` wide
    /// (false: already that wide, resampled as drawn).
    pub restroked: bool,
    /// Whether the strokes were darker than the paper.
    pub dark_on_light: bool,
}

impl Prepared {
    /// A sketch and silhouette already in the dataset's form (a shard's
    /// `sketch.png` and `mask.png`): taken as they are, at scale 1 and the
    /// dataset's line width.
    pub fn from_dataset(sketch: GrayImage, mask: GrayImage) -> Self {
        let stroke_width_px = SketchConfig::default().line_width_px;
        Self { sketch, mask, scale: 1.0, stroke_width_px, restroked: false, dark_on_light: false }
    }
}

/// Reads and prepares a drawing file, with an optional mask file.
pub fn prepare_file(sketch: &Path, mask: Option<&Path>, cfg: &SketchConfig) -> Result<Prepared, SketchError> {
    let read = |p: &Path| {
        std::fs::read(p)
            .map_err(|e| SketchError { file: p.display().to_string(), kind: SketchErrorKind::Io(e.to_string()) })
    };
    let bytes = read(sketch)?;
    let mask_bytes = mask.map(read).transpose()?;
    let mask_name = mask.map(|p| p.display().to_string());
    prepare_bytes(&bytes, &sketch.display().to_string(), mask_bytes.as_deref().zip(mask_name.as_deref()), cfg)
}

/// Prepares a drawing from its bytes; `name` (and the mask's) appear in errors.
pub fn prepare_bytes(
    bytes: &[u8],
    name: &str,
    mask: Option<(&[u8], &str)>,
    cfg: &SketchConfig,
) -> Result<Prepared, SketchError> {
    let err = |file: &str, kind| SketchError { file: file.to_string(), kind };
    let grey = decode_grey(bytes, name, cfg)?;
    let strokes = binarise(&grey, cfg).map_err(|k| err(name, k))?;
    let given = match mask {
        Some((mb, mname)) => {
            let g = decode_grey(mb, mname, cfg)?;
            if g.dimensions() != grey.dimensions() {
                return Err(err(mname, SketchErrorKind::MaskSize { mask: g.dimensions(), sketch: grey.dimensions() }));
            }
            Some((binarise(&g, cfg).map_err(|k| err(mname, k))?, mname))
        }
        None => None,
    };
    let sbox = strokes.bbox().ok_or_else(|| err(name, SketchErrorKind::Empty))?;
    let stroke_width = stroke_width(&strokes);
    // Extent and centre: the mask's box when there is one, else the strokes' less their width.
    let (bx, extent) = match &given {
        Some((m, mname)) => {
            let b = m.bbox().ok_or_else(|| err(mname, SketchErrorKind::Empty))?;
            (b, ((b.2 - b.0 + 1).max(b.3 - b.1 + 1)) as f64)
        }
        None => (sbox, (((sbox.2 - sbox.0 + 1).max(sbox.3 - sbox.1 + 1)) as f64 - stroke_width).max(1.0)),
    };
    let scale = cfg.target_extent_px / extent;
    let centre = ((bx.0 + bx.2) as f64 / 2.0, (bx.1 + bx.3) as f64 / 2.0);
    let grid = Grid::aligned(cfg.supersample, scale, centre, &strokes);
    let scale = grid.scale;
    let restroked = (stroke_width * scale - cfg.line_width_px).abs() > cfg.keep_width_within_px;
    // Strokes kept as drawn are at least 3/4 px wide: nearest sampling keeps
    // them whole, and splatting would widen them.
    let cells = grid.resample(&strokes, restroked);
    let skeleton = thin(&cells, grid.side);
    let sketch = if restroked {
        grid.reduce(&widen(&skeleton, grid.side, cfg.line_width_px * cfg.supersample as f64 / 2.0), cfg.coverage)
    } else {
        grid.reduce(&cells, cfg.coverage)
    };
    let mask = match &given {
        Some((m, _)) => grid.reduce(&grid.resample(m, false), 0.5),
        None => {
            let (inside, enclosed_cells) =
                flood_silhouette(&cells, &skeleton, cfg.supersample, stroke_width * scale, cfg.close_gap_px);
            let enclosed_px = enclosed_cells as f64 / (cfg.supersample * cfg.supersample) as f64;
            if enclosed_px < cfg.min_enclosed_px {
                return Err(err(name, SketchErrorKind::EnclosesNothing { enclosed_px }));
            }
            grid.reduce_weights(&inside, 0.5)
        }
    };
    Ok(Prepared { sketch, mask, scale, stroke_width_px: stroke_width, restroked, dark_on_light: strokes.dark_on_light })
}
