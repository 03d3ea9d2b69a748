//! The preprocessing's settings, [`SketchConfig`], and the default target
//! extent: read by every step, so in a file of their own that all import.

/// Median bounding-box extent (larger side, in pixels) of the front masks
/// of the example data's shards (`make render`: 15 objects x 108 samples,
/// measured with `rdsr-eval mask-extent --shards build/shards`). Used by
/// `--method inflate` when no model's run folder gives its training masks'
/// median.
pub const DEFAULT_TARGET_EXTENT_PX: f64 = 85.0;

/// Settings of the preprocessing (pixel sizes are at 128x128).
#[derive(Debug, Clone, PartialEq)]
pub struct SketchConfig {
    /// Extent the object is scaled to (see [`DEFAULT_TARGET_EXTENT_PX`]).
    pub target_extent_px: f64,
    /// Width of the redrawn lines.
    pub line_width_px: f64,
    /// Grid cells per output pixel along each axis.
    pub supersample: usize,
    /// Share of an output pixel's cells that makes it a line pixel.
    pub coverage: f64,
    /// Strokes whose width, scaled to 128x128, is within this of
    /// `line_width_px` are resampled as drawn; others are thinned and
    /// redrawn. Redrawing a stroke of the right width only loses where its
    /// edges were. At 0.5, the dataset's own lines (1.25 px, rasterised 1
    /// or 2 px wide) are kept.
    pub keep_width_within_px: f64,
    /// Free stroke ends are linked to the nearest other stroke up to this
    /// far before flooding: the NPR sketches' outlines have gaps where
    /// visibility or the kr < 0 trim cuts a contour (the gear fixture has
    /// one of 4.5 px). Default 8: over every 7th sample of the example
    /// shards (231) drawn as 3x dark-on-white JPEGs (`examples/gap_sweep.rs`),
    /// 3, 4, 6, 8, 10 and 12 px gave mean mask IoUs of 0.952, 0.974, 0.981,
    /// 0.982, 0.982 and 0.982 against the dataset masks (best placement
    /// within 10 px); at 3 px two sketches enclosed nothing. Per category at
    /// 8: blob 0.995, fourleg 0.967, fruit 0.984, star 0.976, vase 0.987;
    /// 221 of the 231 are at 0.95 or more. (Thickening every stroke by half
    /// the gap instead, as before, gave 0.953 at 6 px.)
    pub close_gap_px: f64,
    /// Fewest enclosed pixels (not strokes) for a silhouette.
    pub min_enclosed_px: f64,
    /// Least difference of grey levels between the lightest and darkest pixel.
    pub min_contrast: u8,
    /// Largest width or height accepted.
    pub max_side_px: u32,
    /// Largest pixel count accepted.
    pub max_pixels: u64,
}

impl Default for SketchConfig {
    fn default() -> Self {
        Self {
            target_extent_px: DEFAULT_TARGET_EXTENT_PX,
            line_width_px: 1.25,
            supersample: 4,
            coverage: 0.5,
            keep_width_within_px: 0.5,
            close_gap_px: 8.0,
            min_enclosed_px: 4.0,
            min_contrast: 32,
            max_side_px: 8192,
            max_pixels: 64 << 20,
        }
    }
}
