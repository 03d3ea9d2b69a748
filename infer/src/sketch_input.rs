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
//! 4. **Line width**: the strokes are resampled onto a grid `supersample`
//!    times finer than 128x128, thinned to one-cell centre lines
//!    (Zhang-Suen; imageproc has no thinning), and redrawn `line_width_px`
//!    wide; an output pixel is a line pixel when at least `coverage` of its
//!    cells are, as the NPR stage rasterises.
//! 5. **Silhouette**: the centre lines, thickened so gaps up to
//!    `close_gap_px` are bridged, stop a flood fill from the border; the
//!    flooded outside is grown back by as much (dilation, flood fill:
//!    imageproc), and the rest is the object, at majority of its cells. A
//!    given mask replaces this step.

use image::{DynamicImage, GrayImage, ImageReader, Limits, Luma};
use imageproc::contrast::otsu_level;
use imageproc::distance_transform::{euclidean_squared_distance_transform, Norm};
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
    /// Gaps in the strokes up to this width are closed before flooding.
    /// Default 6: over every 7th sample of the example shards (231) drawn
    /// as 3x dark-on-white JPEGs (`examples/gap_sweep.rs`), widths 1, 2, 3,
    /// 4, 6 gave mean mask IoUs 0.893, 0.898, 0.943, 0.948, 0.953 against
    /// the dataset masks (best placement within 10 px), with 9, 6, 2, 0, 0
    /// sketches enclosing nothing: the NPR sketches' outlines have gaps
    /// where visibility or the kr < 0 trim cuts a contour (the gear fixture
    /// has one of 4.5 px). Per category at 6: blob 0.976, fourleg 0.921,
    /// fruit 0.972, star 0.930, vase 0.968.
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
            close_gap_px: 6.0,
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
    /// Whether the strokes were darker than the paper.
    pub dark_on_light: bool,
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
    let grid = Grid::new(cfg.supersample, scale, centre);
    let cells = grid.resample(&strokes, true);
    let skeleton = thin(&cells, grid.side);
    let line_cells = widen(&skeleton, grid.side, cfg.line_width_px * cfg.supersample as f64 / 2.0);
    let sketch = grid.reduce(&line_cells, cfg.coverage);
    let mask = match &given {
        Some((m, _)) => grid.reduce(&grid.resample(m, false), 0.5),
        None => {
            let (inside, enclosed_cells) =
                flood_silhouette(&skeleton, grid.side, cfg.close_gap_px * cfg.supersample as f64 / 2.0);
            let enclosed_px = enclosed_cells as f64 / (cfg.supersample * cfg.supersample) as f64;
            if enclosed_px < cfg.min_enclosed_px {
                return Err(err(name, SketchErrorKind::EnclosesNothing { enclosed_px }));
            }
            grid.reduce(&inside, 0.5)
        }
    };
    Ok(Prepared { sketch, mask, scale, stroke_width_px: stroke_width, dark_on_light: strokes.dark_on_light })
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
        let need = (share * (self.ss * self.ss) as f64).ceil() as usize;
        GrayImage::from_fn(128, 128, |x, y| {
            let mut n = 0;
            for a in y as usize * self.ss..(y as usize + 1) * self.ss {
                for b in x as usize * self.ss..(x as usize + 1) * self.ss {
                    n += cells[a * self.side + b] as usize;
                }
            }
            Luma([if n >= need.max(1) { 255 } else { 0 }])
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

/// The silhouette on the fine grid. Gaps up to `2 radius` cells are
/// closed by thickening the centre lines by `radius` before a 4-connected
/// flood from the border, then growing the flooded outside back by
/// `radius`: a closing of the outline as a barrier. (A plain morphological
/// closing of thin strokes does not bridge a gap between two collinear
/// dashes: a disc touching the gap from the side misses both.) What the
/// grown outside does not cover is the object, centre lines included.
/// Also returns the count of enclosed cells: those neither on the
/// thickened lines nor reached by the flood.
fn flood_silhouette(skeleton: &[bool], side: usize, radius: f64) -> (Vec<bool>, usize) {
    let k = radius.round().clamp(0.0, 250.0) as u8;
    let pad = k as usize + 1;
    let s = (side + 2 * pad) as u32;
    let at = |x: u32, y: u32| {
        let (x, y) = (x as usize, y as usize);
        x >= pad && y >= pad && x < side + pad && y < side + pad && skeleton[(y - pad) * side + (x - pad)]
    };
    let lines = GrayImage::from_fn(s, s, |x, y| Luma([if at(x, y) { 255 } else { 0 }]));
    let mut barrier = if k > 0 { imageproc::morphology::dilate(&lines, Norm::L2, k) } else { lines };
    imageproc::drawing::flood_fill_mut(&mut barrier, 0, 0, Luma([128u8]));
    let outside = GrayImage::from_fn(s, s, |x, y| Luma([if barrier.get_pixel(x, y)[0] == 128 { 255 } else { 0 }]));
    let outside = if k > 0 { imageproc::morphology::dilate(&outside, Norm::L2, k) } else { outside };
    let mut inside = vec![false; side * side];
    let mut enclosed = 0;
    for a in 0..side {
        for b in 0..side {
            let (x, y) = ((b + pad) as u32, (a + pad) as u32);
            inside[a * side + b] = outside.get_pixel(x, y)[0] == 0;
            // Neither the thickened lines nor reached by the flood.
            if barrier.get_pixel(x, y)[0] == 0 {
                enclosed += 1;
            }
        }
    }
    (inside, enclosed)
}
