//! Any drawing a person hands over, brought into the dataset's form: a
//! 128x128 binary sketch (255 = line of 1.25 px on 0, as `configs/npr.toml`
//! draws them) and its silhouette (255 inside).
//!
//! Steps, each a function below:
//! 1. **Decode** PNG or JPEG (grey, RGB, RGBA, 8 or 16 bit) after checking
//!    the size against the limits; alpha is composited on the background
//!    colour (the border's colour; for a transparent border, the opposite
//!    of the opaque pixels, so black strokes on transparency stay visible).
//! 2. **Binarise** with Otsu's threshold (imageproc); the side of the
//!    threshold most border pixels are on is the paper, so dark-on-light
//!    and light-on-dark both work.
//! 3. **Crop and scale**: the strokes' bounding box is centred in the
//!    frame and scaled so the object's extent (the larger box side, less
//!    the stroke width, since the outline's centre line is the silhouette's
//!    edge) is `target_extent_px`. With a mask, its box sets both.
//! 4. **Grid phase**: the frame is moved by under half a pixel so that
//!    the fewest output pixels are partly on a stroke: an enlarged raster
//!    (a dataset sketch saved at 3x) lands pixel on pixel.
//! 5. **Line width**: the strokes are resampled onto a grid `supersample`
//!    times finer than 128x128. Strokes whose width, scaled, is within
//!    `keep_width_within_px` of `line_width_px` are kept as drawn; others
//!    are thinned to one-cell centre lines (Zhang-Suen; imageproc has no
//!    thinning) and redrawn `line_width_px` wide. An output pixel is a
//!    line pixel when at least `coverage` of its cells are, as the NPR
//!    stage rasterises.
//! 6. **Silhouette**: free stroke ends are linked to the nearest other
//!    stroke within `close_gap_px`, a flood from the border (imageproc)
//!    stops at the strokes and links, and outline strokes are split along
//!    their middle (see `flood_silhouette`). An output pixel is inside at
//!    half its cells. A given mask replaces this step.

use image::{DynamicImage, GrayImage, ImageReader, Limits, Luma};
use imageproc::contrast::otsu_level;
use imageproc::distance_transform::euclidean_squared_distance_transform;
use std::io::Cursor;
use std::path::Path;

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

/// What is wrong with an input drawing or mask.
#[derive(Debug, Clone, PartialEq)]
pub enum SketchErrorKind {
    Io(String),
    /// Not a PNG or JPEG, or damaged.
    NotAnImage(String),
    /// The file ends before the image data does.
    Truncated(String),
    TooLarge {
        width: u32,
        height: u32,
        max_side: u32,
        max_pixels: u64,
    },
    /// All pixels (nearly) the same grey.
    Uniform {
        contrast: u8,
    },
    /// No stroke pixels after binarisation.
    Empty,
    /// The flood from the border reaches everything but the strokes.
    EnclosesNothing {
        enclosed_px: f64,
    },
    /// A mask whose size differs from the sketch's.
    MaskSize {
        mask: (u32, u32),
        sketch: (u32, u32),
    },
}

/// An error about one input file.
#[derive(Debug, Clone, PartialEq)]
pub struct SketchError {
    pub file: String,
    pub kind: SketchErrorKind,
}

impl std::fmt::Display for SketchError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use SketchErrorKind::*;
        write!(f, "{}: ", self.file)?;
        match &self.kind {
            Io(m) => write!(f, "cannot read: {m}"),
            NotAnImage(m) => write!(f, "not a PNG or JPEG image: {m}"),
            Truncated(m) => write!(f, "truncated image: {m}"),
            TooLarge { width, height, max_side, max_pixels } => write!(
                f,
                "image of {width}x{height} pixels is above the size limit ({max_side} pixels a side, {} Mpx)",
                max_pixels >> 20
            ),
            Uniform { contrast } => {
                write!(f, "empty or uniform image (grey levels differ by {contrast} at most; no strokes to find)")
            }
            Empty => write!(f, "no strokes found"),
            EnclosesNothing { enclosed_px } => write!(
                f,
                "the strokes enclose nothing: a flood from the border reaches all but {enclosed_px:.1} pixels \
                 (close the outline, or give --mask)"
            ),
            MaskSize { mask, sketch } => {
                write!(f, "mask is {}x{} pixels, the sketch {}x{}", mask.0, mask.1, sketch.0, sketch.1)
            }
        }
    }
}

impl std::error::Error for SketchError {}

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

/// A binarised input: `true` on strokes (or inside, for a mask).
struct Binary {
    width: usize,
    height: usize,
    on: Vec<bool>,
    dark_on_light: bool,
}

impl Binary {
    fn get(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.on[y as usize * self.width + x as usize]
    }

    /// Positions of the edges between set and unset pixels: along x
    /// (within rows) and along y (within columns), in input pixels; at most
    /// about 20 000 of each, evenly taken.
    fn edges(&self) -> (Vec<f64>, Vec<f64>) {
        let (mut xs, mut ys) = (Vec::new(), Vec::new());
        for y in 0..self.height {
            for x in 0..self.width {
                let on = self.on[y * self.width + x];
                if x > 0 && on != self.on[y * self.width + x - 1] {
                    xs.push(x as f64 - 0.5);
                }
                if y > 0 && on != self.on[(y - 1) * self.width + x] {
                    ys.push(y as f64 - 0.5);
                }
            }
        }
        let thin = |v: Vec<f64>| {
            let step = v.len().div_ceil(20_000).max(1);
            v.into_iter().step_by(step).collect::<Vec<_>>()
        };
        (thin(xs), thin(ys))
    }

    /// Inclusive bounding box (x0, y0, x1, y1) of the set pixels.
    fn bbox(&self) -> Option<(usize, usize, usize, usize)> {
        let mut b: Option<(usize, usize, usize, usize)> = None;
        for y in 0..self.height {
            for x in 0..self.width {
                if self.on[y * self.width + x] {
                    b = Some(match b {
                        None => (x, y, x, y),
                        Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
                    });
                }
            }
        }
        b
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

/// Decodes PNG or JPEG into grey levels, alpha composited on the background.
fn decode_grey(bytes: &[u8], name: &str, cfg: &SketchConfig) -> Result<GrayImage, SketchError> {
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

fn classify(e: image::ImageError, name: &str) -> SketchError {
    let msg = e.to_string();
    let lower = msg.to_ascii_lowercase();
    let truncated = matches!(&e, image::ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof)
        || lower.contains("eof")
        || lower.contains("end of")
        || lower.contains("truncat")
        || lower.contains("not enough")
        || lower.contains("no more data");
    let kind = if truncated { SketchErrorKind::Truncated(msg) } else { SketchErrorKind::NotAnImage(msg) };
    SketchError { file: name.to_string(), kind }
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

/// Otsu's threshold; the side with most border pixels is the paper.
fn binarise(grey: &GrayImage, cfg: &SketchConfig) -> Result<Binary, SketchErrorKind> {
    let (lo, hi) = grey.pixels().fold((255u8, 0u8), |(lo, hi), p| (lo.min(p[0]), hi.max(p[0])));
    let contrast = hi.saturating_sub(lo);
    if contrast < cfg.min_contrast {
        return Err(SketchErrorKind::Uniform { contrast });
    }
    let t = otsu_level(grey);
    let (w, h) = grey.dimensions();
    let (mut light, mut n) = (0usize, 0usize);
    for (x, y, p) in grey.enumerate_pixels() {
        if x == 0 || y == 0 || x + 1 == w || y + 1 == h {
            n += 1;
            if p[0] > t {
                light += 1;
            }
        }
    }
    let dark_on_light = 2 * light >= n;
    let on: Vec<bool> = grey.pixels().map(|p| (p[0] > t) != dark_on_light).collect();
    if !on.iter().any(|&b| b) {
        return Err(SketchErrorKind::Empty);
    }
    Ok(Binary { width: w as usize, height: h as usize, on, dark_on_light })
}

/// Stroke width in input pixels: `2 d - 1` for `d` the median, over the
/// strokes' ridge pixels (local maxima), of the distance to the paper.
fn stroke_width(b: &Binary) -> f64 {
    let paper = GrayImage::from_fn(b.width as u32, b.height as u32, |x, y| {
        Luma([if b.on[y as usize * b.width + x as usize] { 0 } else { 255 }])
    });
    let d2 = euclidean_squared_distance_transform(&paper);
    let at = |x: i64, y: i64| {
        if x < 0 || y < 0 || x as usize >= b.width || y as usize >= b.height {
            0.0
        } else {
            d2.get_pixel(x as u32, y as u32)[0]
        }
    };
    let mut ridge = Vec::new();
    for y in 0..b.height as i64 {
        for x in 0..b.width as i64 {
            if !b.get(x, y) {
                continue;
            }
            let v = at(x, y);
            let top = (-1..=1).all(|dy| (-1..=1).all(|dx| at(x + dx, y + dy) <= v));
            if top {
                ridge.push(v.sqrt());
            }
        }
    }
    if ridge.is_empty() {
        return 1.0;
    }
    ridge.sort_by(f64::total_cmp);
    (2.0 * ridge[ridge.len() / 2] - 1.0).max(1.0)
}

/// How far (relative) [`Grid::aligned`] looks from the box-derived scale
/// for one that puts an enlarged raster's pixels on whole output pixels:
/// the box of a dataset sketch's strokes, less their width, differs from
/// its mask's extent by up to 1 %.
const SCALE_SEARCH: f64 = 0.015;
const SCALE_STEP: f64 = 0.0005;

/// The fine grid: `side = 128 * supersample` cells over the output frame,
/// mapped onto the input by the crop-and-scale transform.
struct Grid {
    ss: usize,
    side: usize,
    /// Output pixels per input pixel.
    scale: f64,
    /// Input pixel position that lands on the frame's centre.
    centre: (f64, f64),
}

impl Grid {
    fn new(ss: usize, scale: f64, centre: (f64, f64)) -> Self {
        Self { ss, side: 128 * ss, scale, centre }
    }

    /// The grid that puts the strokes' edges nearest the output pixels'
    /// edges. A drawing that is an enlarged raster (a dataset sketch saved
    /// at 3x) then lands pixel on pixel: centred on its box, it can sit half
    /// a pixel off, and every line would straddle two pixels and come out
    /// thicker; scaled by its strokes' box, its scale can be 1 % off, and
    /// the lines drift by a pixel towards the edges.
    /// - The offset is searched in eighths of an output pixel, from -3/8
    ///   to 1/2 along each axis, and kept only for a clear gain (10 %), so
    ///   drawings without a pixel grid stay put.
    /// - The scale is searched within `SCALE_SEARCH` of `scale` and kept
    ///   only where the edges then fall on pixel edges at least twice as
    ///   well: a drawing with a pixel grid.
    fn aligned(ss: usize, scale: f64, centre: (f64, f64), strokes: &Binary) -> Self {
        let (along_x, along_y) = strokes.edges();
        let c = crate::front::CENTRE;
        // Summed distance, in output pixels, of the edges from the nearest pixel edge.
        let cost = |edges: &[f64], at: f64, scale: f64| {
            edges
                .iter()
                .map(|&e| {
                    let t = (e - at) * scale + c - 0.5;
                    (t - t.round()).abs()
                })
                .sum::<f64>()
        };
        // The best offset along one axis, and its cost.
        let phase = |edges: &[f64], at: f64, scale: f64| {
            let mut pick = (at, cost(edges, at, scale));
            for k in [1, -1, 2, -2, 3, -3, 4] {
                let moved = at + k as f64 / 8.0 / scale;
                let v = cost(edges, moved, scale);
                if v < 0.9 * pick.1 {
                    pick = (moved, v);
                }
            }
            pick
        };
        let fit = |scale: f64| {
            let ((x, cx), (y, cy)) = (phase(&along_x, centre.0, scale), phase(&along_y, centre.1, scale));
            ((x, y), cx + cy)
        };
        let (at, least) = fit(scale);
        let mut pick = (scale, at, least);
        let steps = (SCALE_SEARCH / SCALE_STEP).round() as i64;
        for k in -steps..=steps {
            let s = scale * (1.0 + k as f64 * SCALE_STEP);
            let (at, v) = fit(s);
            if v < pick.2 {
                pick = (s, at, v);
            }
        }
        if pick.2 < 0.5 * least {
            Self::new(ss, pick.0, pick.1)
        } else {
            Self::new(ss, scale, at)
        }
    }

    /// Input position of cell (row a, column b)'s centre.
    fn to_input(&self, a: usize, b: usize) -> (f64, f64) {
        let c = crate::front::CENTRE;
        let j = (b as f64 + 0.5) / self.ss as f64 - 0.5;
        let i = (a as f64 + 0.5) / self.ss as f64 - 0.5;
        (self.centre.0 + (j - c) / self.scale, self.centre.1 + (i - c) / self.scale)
    }

    /// Cell of input pixel (x, y)'s centre, if inside the grid.
    fn to_cell(&self, x: usize, y: usize) -> Option<(usize, usize)> {
        let c = crate::front::CENTRE;
        let j = (x as f64 - self.centre.0) * self.scale + c;
        let i = (y as f64 - self.centre.1) * self.scale + c;
        let b = ((j + 0.5) * self.ss as f64).floor();
        let a = ((i + 0.5) * self.ss as f64).floor();
        (a >= 0.0 && b >= 0.0 && (a as usize) < self.side && (b as usize) < self.side).then(|| (a as usize, b as usize))
    }

    /// Nearest-input sampling at every cell; with `splat`, also every set
    /// input pixel marks its cell, so strokes thinner than a cell survive
    /// downscaling.
    fn resample(&self, input: &Binary, splat: bool) -> Vec<bool> {
        let mut cells = vec![false; self.side * self.side];
        for a in 0..self.side {
            for b in 0..self.side {
                let (x, y) = self.to_input(a, b);
                cells[a * self.side + b] = input.get(x.round() as i64, y.round() as i64);
            }
        }
        if splat && self.scale * (self.ss as f64) < 1.0 {
            for y in 0..input.height {
                for x in 0..input.width {
                    if input.on[y * input.width + x] {
                        if let Some((a, b)) = self.to_cell(x, y) {
                            cells[a * self.side + b] = true;
                        }
                    }
                }
            }
        }
        cells
    }

    /// 128x128 image: 255 where at least `share` of a pixel's cells are set.
    fn reduce(&self, cells: &[bool], share: f64) -> GrayImage {
        let w: Vec<f32> = cells.iter().map(|&c| c as u8 as f32).collect();
        self.reduce_weights(&w, share)
    }

    /// 128x128 image: 255 where a pixel's cells' weights sum to at least
    /// `share` of its cell count (and to more than zero).
    fn reduce_weights(&self, cells: &[f32], share: f64) -> GrayImage {
        let need = (share * (self.ss * self.ss) as f64) as f32;
        GrayImage::from_fn(128, 128, |x, y| {
            let mut n = 0.0f32;
            for a in y as usize * self.ss..(y as usize + 1) * self.ss {
                for b in x as usize * self.ss..(x as usize + 1) * self.ss {
                    n += cells[a * self.side + b];
                }
            }
            Luma([if n >= need && n > 0.0 { 255 } else { 0 }])
        })
    }
}

/// Zhang-Suen thinning (1984) to 8-connected one-cell centre lines.
fn thin(cells: &[bool], side: usize) -> Vec<bool> {
    let mut img = cells.to_vec();
    let at = |img: &[bool], a: i64, b: i64| {
        a >= 0 && b >= 0 && (a as usize) < side && (b as usize) < side && img[a as usize * side + b as usize]
    };
    loop {
        let mut changed = false;
        for pass in 0..2 {
            let mut remove = Vec::new();
            for a in 0..side as i64 {
                for b in 0..side as i64 {
                    if !img[a as usize * side + b as usize] {
                        continue;
                    }
                    // Neighbours P2..P9 clockwise from north.
                    let p = [
                        at(&img, a - 1, b),
                        at(&img, a - 1, b + 1),
                        at(&img, a, b + 1),
                        at(&img, a + 1, b + 1),
                        at(&img, a + 1, b),
                        at(&img, a + 1, b - 1),
                        at(&img, a, b - 1),
                        at(&img, a - 1, b - 1),
                    ];
                    let count = p.iter().filter(|&&v| v).count();
                    if !(2..=6).contains(&count) {
                        continue;
                    }
                    let transitions = (0..8).filter(|&k| !p[k] && p[(k + 1) % 8]).count();
                    if transitions != 1 {
                        continue;
                    }
                    let (p2, p4, p6, p8) = (p[0], p[2], p[4], p[6]);
                    let ok = if pass == 0 {
                        !(p2 && p4 && p6) && !(p4 && p6 && p8)
                    } else {
                        !(p2 && p4 && p8) && !(p2 && p6 && p8)
                    };
                    if ok {
                        remove.push(a as usize * side + b as usize);
                    }
                }
            }
            changed |= !remove.is_empty();
            for k in remove {
                img[k] = false;
            }
        }
        if !changed {
            return img;
        }
    }
}

/// Cells within `radius` cells of a set cell (Euclidean distance transform).
fn widen(cells: &[bool], side: usize, radius: f64) -> Vec<bool> {
    let img = GrayImage::from_fn(side as u32, side as u32, |x, y| {
        Luma([if cells[y as usize * side + x as usize] { 255 } else { 0 }])
    });
    let d2 = euclidean_squared_distance_transform(&img);
    d2.pixels().map(|p| p[0] <= radius * radius).collect()
}

/// Gaussian blur of the strokes whose ridge is taken as their middle (see
/// [`flood_silhouette`]). 0.5 px evens out the 1- and 2-pixel steps of a
/// rasterised 1.25 px line; over every 7th sample of the example shards
/// (`examples/gap_sweep.rs`, before the scale search of [`Grid::aligned`])
/// it raised the mean mask IoU from 0.966 (nearest side by distance alone)
/// to 0.971, and 0.75 or 1 px lowered it.
const RIDGE_SIGMA_PX: f64 = 0.5;

/// A stroke cell is on an outline (between the outside and the enclosed
/// cells) when its distances to both sum to at most the stroke width plus
/// this; strokes inside the object (creases, suggestive contours) are not.
const BOUNDARY_MARGIN_PX: f64 = 1.0;

/// The silhouette on the fine grid (`128 ss` cells a side), as a weight
/// per cell (0, 1/2 or 1), and the count of enclosed cells (neither stroke
/// nor reached from the border).
///
/// 1. **Barrier:** the strokes as drawn, plus a straight link from every
///    free end of the centre lines to the nearest centre-line cell within
///    `gap_px` that is not its own stroke's (not within `3 gap_px` along
///    the line). Outlines are open where a contour was trimmed or hidden;
///    joining ends, rather than thickening every stroke until the gaps
///    close, keeps narrow spaces between parts (a leg and the body)
///    outside and thin parts whole.
/// 2. **Flood:** a 4-connected flood from the border (imageproc) over the
///    rest is the outside; an 8-connected barrier stops it.
/// 3. **Stroke cells:** the silhouette's edge runs along an outline's
///    middle. A cell of an outline stroke is inside when it lies on the
///    inner side of the stroke's ridge, the ridge of the strokes blurred by
///    [`RIDGE_SIGMA_PX`]: the ink rises towards the outside there (the
///    blur's gradient against the gradient of distance-to-outside minus
///    distance-to-enclosed). The blur averages along the line, so a line
///    rasterised in 1- and 2-pixel steps splits where its centre is rather
///    than at each pixel's middle. Other stroke cells (and those with no
///    gradient) go to the nearer of the enclosed cells and the outside,
///    half when equally near.
fn flood_silhouette(strokes: &[bool], skeleton: &[bool], ss: usize, stroke_px: f64, gap_px: f64) -> (Vec<f32>, usize) {
    let side = 128 * ss;
    let gap = gap_px * ss as f64;
    let mut barrier = strokes.to_vec();
    for (from, to) in end_links(skeleton, side, gap) {
        for (a, b) in line_cells(from, to) {
            barrier[a * side + b] = true;
        }
    }
    // One cell of padding so the flood goes round objects touching the frame.
    let s = side as u32 + 2;
    let at = |x: u32, y: u32| x >= 1 && y >= 1 && x <= side as u32 && y <= side as u32;
    let idx = |x: u32, y: u32| (y as usize - 1) * side + (x as usize - 1);
    let mut img = GrayImage::from_fn(s, s, |x, y| Luma([if at(x, y) && barrier[idx(x, y)] { 255 } else { 0 }]));
    imageproc::drawing::flood_fill_mut(&mut img, 0, 0, Luma([128u8]));
    let region = |code: u8| {
        GrayImage::from_fn(side as u32, side as u32, |x, y| {
            Luma([if img.get_pixel(x + 1, y + 1)[0] == code { 255 } else { 0 }])
        })
    };
    let (outside, enclosed) = (region(128), region(0));
    let n_enclosed = enclosed.pixels().filter(|p| p[0] > 0).count();
    let d_out = euclidean_squared_distance_transform(&outside);
    let d_in = euclidean_squared_distance_transform(&enclosed);
    let ss = ss as f64;
    let band = (stroke_px + BOUNDARY_MARGIN_PX) * ss;
    let ink = image::ImageBuffer::<Luma<f32>, Vec<f32>>::from_fn(side as u32, side as u32, |x, y| {
        Luma([barrier[y as usize * side + x as usize] as u8 as f32])
    });
    let blurred = imageproc::filter::gaussian_blur_f32(&ink, (RIDGE_SIGMA_PX * ss) as f32);
    // Cell coordinates clamped to the grid (the gradients' edge cells).
    let clamp = |v: i64| v.clamp(0, side as i64 - 1) as u32;
    let depth =
        |x: i64, y: i64| d_out.get_pixel(clamp(x), clamp(y))[0].sqrt() - d_in.get_pixel(clamp(x), clamp(y))[0].sqrt();
    let ink_at = |x: i64, y: i64| blurred.get_pixel(clamp(x), clamp(y))[0] as f64;
    let weights = (0..side * side)
        .map(|k| {
            let (x, y) = ((k % side) as u32, (k / side) as u32);
            if !barrier[k] {
                return if enclosed.get_pixel(x, y)[0] > 0 { 1.0 } else { 0.0 };
            }
            let (o, i) = (d_out.get_pixel(x, y)[0], d_in.get_pixel(x, y)[0]);
            // A stroke between the outside and the enclosed cells: the
            // side of its blurred ridge (where the ink rises) decides.
            if n_enclosed > 0 && o.sqrt() + i.sqrt() <= band {
                let (xi, yi) = (x as i64, y as i64);
                let g = (ink_at(xi + 1, yi) - ink_at(xi - 1, yi)) * (depth(xi + 1, yi) - depth(xi - 1, yi))
                    + (ink_at(xi, yi + 1) - ink_at(xi, yi - 1)) * (depth(xi, yi + 1) - depth(xi, yi - 1));
                if g.abs() > 1e-9 {
                    return if g < 0.0 { 1.0 } else { 0.0 };
                }
            }
            if n_enclosed == 0 || i > o {
                0.0
            } else if i < o {
                1.0
            } else {
                0.5
            }
        })
        .collect();
    (weights, n_enclosed)
}

/// Links (end cell, target cell) from each free end of the centre lines
/// (a cell with one 8-neighbour) to the nearest centre-line cell within
/// `gap` cells that is more than `3 gap` cells away along the lines.
fn end_links(skeleton: &[bool], side: usize, gap: f64) -> Vec<((usize, usize), (usize, usize))> {
    let on = |a: i64, b: i64| {
        a >= 0 && b >= 0 && (a as usize) < side && (b as usize) < side && skeleton[a as usize * side + b as usize]
    };
    let neighbours = |a: i64, b: i64| {
        (-1i64..=1)
            .flat_map(move |da| (-1i64..=1).map(move |db| (a + da, b + db)))
            .filter(move |&(x, y)| (x, y) != (a, b))
    };
    let r = gap.ceil() as i64;
    let own_steps = (3.0 * gap).ceil() as u32;
    // Steps along the lines from the current end; u32::MAX where unvisited.
    let mut steps = vec![u32::MAX; side * side];
    let mut links = Vec::new();
    for a in 0..side as i64 {
        for b in 0..side as i64 {
            if !on(a, b) || neighbours(a, b).filter(|&(x, y)| on(x, y)).count() != 1 {
                continue;
            }
            // Breadth-first along the lines: the end's own stroke.
            let mut visited = vec![(a, b)];
            steps[a as usize * side + b as usize] = 0;
            let mut k = 0;
            while k < visited.len() {
                let (x, y) = visited[k];
                let d = steps[x as usize * side + y as usize];
                k += 1;
                if d >= own_steps {
                    continue;
                }
                for (nx, ny) in neighbours(x, y) {
                    if on(nx, ny) && steps[nx as usize * side + ny as usize] == u32::MAX {
                        steps[nx as usize * side + ny as usize] = d + 1;
                        visited.push((nx, ny));
                    }
                }
            }
            let mut best: Option<(i64, (i64, i64))> = None;
            for x in a - r..=a + r {
                for y in b - r..=b + r {
                    let d2 = (x - a).pow(2) + (y - b).pow(2);
                    if on(x, y)
                        && steps[x as usize * side + y as usize] == u32::MAX
                        && (d2 as f64) <= gap * gap
                        && best.is_none_or(|(bd, _)| d2 < bd)
                    {
                        best = Some((d2, (x, y)));
                    }
                }
            }
            if let Some((_, (x, y))) = best {
                links.push(((a as usize, b as usize), (x as usize, y as usize)));
            }
            for (x, y) in visited {
                steps[x as usize * side + y as usize] = u32::MAX;
            }
        }
    }
    links
}

/// The cells of an 8-connected straight line from `p` to `q`, both included.
fn line_cells(p: (usize, usize), q: (usize, usize)) -> impl Iterator<Item = (usize, usize)> {
    let (da, db) = (q.0 as f64 - p.0 as f64, q.1 as f64 - p.1 as f64);
    let n = da.abs().max(db.abs()) as usize;
    (0..=n).map(move |k| {
        let t = if n == 0 { 0.0 } else { k as f64 / n as f64 };
        ((p.0 as f64 + t * da).round() as usize, (p.1 as f64 + t * db).round() as usize)
    })
}
