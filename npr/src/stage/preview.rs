//! Contact sheets of shard samples (`rdsr-preview`): one row per sample
//! with its normal map, depth, mask, six silhouettes and sketch side by
//! side, each tile labelled and each row labelled with the sample's key,
//! so a collection can be looked at before training.
//!
//! Layout (all sizes in sheet pixels, `s` the scale, `t` the text height
//! of the embedded font at `s`, `rdsr_formats::font`; see [`SheetLayout`]): a margin of [`MARGIN`] all round; a header
//! line (legend) of height `t` followed by [`HEADER_GAP`]; then per row the
//! key line (`t` + [`KEY_GAP`]), the tile labels (`t` + [`LABEL_GAP`]) and
//! the tiles (the largest image of the sheet times `s`), tiles [`GAP`]
//! apart, rows [`ROW_GAP`] apart with a one-pixel separator line halfway.
//! Output is a pure function of the samples and options, so the same input
//! gives the same bytes.

use anyhow::{anyhow, bail, Context, Result};
use image::RgbImage;
use rdsr_formats::font::{draw_text, text_height, text_width};
use rdsr_formats::meta::Manifest;
use rdsr_formats::picture::{picture, Draw};
use rdsr_formats::shard::{read_shard, DecodedSample};
use std::path::{Path, PathBuf};

/// The tiles of a row, left to right, with their labels.
pub const TILE_LABELS: [&str; 10] = [
    "normal",
    "depth",
    "mask",
    "sil0 front",
    "sil1 back",
    "sil2 left",
    "sil3 right",
    "sil4 top",
    "sil5 bottom",
    "sketch",
];
/// Number of tiles in a row.
pub const COLUMNS: usize = TILE_LABELS.len();

pub const MARGIN: usize = 6;
/// Between tiles of a row.
pub const GAP: usize = 3;
/// Between the header line and the first row.
pub const HEADER_GAP: usize = 8;
/// Below a row's key line.
pub const KEY_GAP: usize = 4;
/// Below the tile labels.
pub const LABEL_GAP: usize = 3;
/// Between rows (a separator line is drawn halfway).
pub const ROW_GAP: usize = 9;

pub const BACKGROUND: [u8; 3] = [40, 40, 40];
pub const HEADER_COLOR: [u8; 3] = [150, 150, 150];
pub const KEY_COLOR: [u8; 3] = [255, 200, 80];
pub const LABEL_COLOR: [u8; 3] = [205, 205, 205];
pub const SEPARATOR_COLOR: [u8; 3] = [85, 85, 85];
/// The "no sketch" tile: fill, cross and text.
pub const NO_SKETCH_FILL: [u8; 3] = [70, 22, 22];
pub const NO_SKETCH_MARK: [u8; 3] = [215, 55, 55];
pub const NO_SKETCH_TEXT: [u8; 3] = [255, 255, 255];

/// Darkest grey of the depth visualisation (the farthest object pixel of a
/// tile); the nearest is white and the background black.
pub const DEPTH_FAR_GREY: u8 = 64;

/// How to draw a sheet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SheetOptions {
    /// Integer pixel scale of the tiles and the text (1 or 2 in the CLI).
    pub scale: usize,
}

impl Default for SheetOptions {
    fn default() -> Self {
        Self { scale: 1 }
    }
}

/// Where everything of a sheet goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SheetLayout {
    pub rows: usize,
    pub scale: usize,
    /// Cell size: the largest sample image times `scale`.
    pub tile_w: usize,
    pub tile_h: usize,
    pub width: usize,
    pub height: usize,
}

impl SheetLayout {
    /// The layout of `rows` rows of images at most `max_w x max_h`.
    pub fn new(rows: usize, max_w: usize, max_h: usize, scale: usize) -> Self {
        let scale = scale.max(1);
        let (tile_w, tile_h) = (max_w * scale, max_h * scale);
        let t = text_height(scale);
        let width = 2 * MARGIN + COLUMNS * tile_w + (COLUMNS - 1) * GAP;
        let row_h = t + KEY_GAP + t + LABEL_GAP + tile_h;
        let body = if rows == 0 { 0 } else { rows * row_h + (rows - 1) * ROW_GAP };
        let height = 2 * MARGIN + t + HEADER_GAP + body;
        Self { rows, scale, tile_w, tile_h, width, height }
    }

    /// The layout of a sheet of `samples`.
    pub fn for_samples(samples: &[DecodedSample], opts: &SheetOptions) -> Self {
        let max_w = samples.iter().map(|s| s.width as usize).max().unwrap_or(0);
        let max_h = samples.iter().map(|s| s.height as usize).max().unwrap_or(0);
        Self::new(samples.len(), max_w, max_h, opts.scale)
    }

    fn text_h(&self) -> usize {
        text_height(self.scale)
    }

    /// Top left of the header line.
    pub fn header_origin(&self) -> (usize, usize) {
        (MARGIN, MARGIN)
    }

    /// Height of one row (key line, labels, tiles).
    pub fn row_height(&self) -> usize {
        2 * self.text_h() + KEY_GAP + LABEL_GAP + self.tile_h
    }

    /// Top of row `r` (its key line).
    pub fn row_top(&self, r: usize) -> usize {
        MARGIN + self.text_h() + HEADER_GAP + r * (self.row_height() + ROW_GAP)
    }

    /// Top left of row `r`'s key line.
    pub fn key_origin(&self, r: usize) -> (usize, usize) {
        (MARGIN, self.row_top(r))
    }

    /// Left edge of column `c`.
    pub fn column_x(&self, c: usize) -> usize {
        MARGIN + c * (self.tile_w + GAP)
    }

    /// Top left of the label of tile `(r, c)`.
    pub fn label_origin(&self, r: usize, c: usize) -> (usize, usize) {
        (self.column_x(c), self.row_top(r) + self.text_h() + KEY_GAP)
    }

    /// Top left of tile `(r, c)`; the image (times `scale`) starts there.
    pub fn tile_origin(&self, r: usize, c: usize) -> (usize, usize) {
        (self.column_x(c), self.row_top(r) + 2 * self.text_h() + KEY_GAP + LABEL_GAP)
    }

    /// Row of the separator line below row `r` (for `r + 1 < rows`).
    pub fn separator_y(&self, r: usize) -> usize {
        self.row_top(r) + self.row_height() + ROW_GAP / 2
    }
}

/// The label of a sample's row.
pub fn row_label(s: &DecodedSample) -> String {
    let m = &s.meta;
    format!(
        "{}   split {}   category {}   level {}   view {:02} (viewpoint {} up {} zoom {})",
        s.key, m.split, m.category, m.level, m.view.view, m.view.viewpoint, m.view.up, m.view.scale_index
    )
}

/// The header line of a sheet of `n` samples.
pub fn header_label(n: usize) -> String {
    format!("rdsr-preview   {n} samples   depth: near light / far dark   background black")
}

/// The depth tile's grey for each pixel: background (0) black, object
/// pixels linear from white (nearest in the tile) to [`DEPTH_FAR_GREY`]
/// (farthest); a tile of one depth is all white.
pub fn depth_grey(depth: &[u16]) -> Vec<u8> {
    let fg = depth.iter().copied().filter(|&v| v != 0);
    let (lo, hi) = fg.fold((u16::MAX, 0u16), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let span = hi.saturating_sub(lo) as u64;
    let range = (255 - DEPTH_FAR_GREY) as u64;
    depth
        .iter()
        .map(|&v| match v {
            0 => 0,
            _ if span == 0 => 255,
            _ => (255 - ((v - lo) as u64 * range + span / 2) / span) as u8,
        })
        .collect()
}

/// The sheet being drawn (`rdsr_formats::picture`'s canvas).
struct Canvas {
    img: RgbImage,
}

impl Canvas {
    fn fill(&mut self, x: usize, y: usize, w: usize, h: usize, c: [u8; 3]) {
        self.img.fill_rect(x, y, w, h, c);
    }

    /// Draws a `w x h` image given per pixel by `px`, scaled by `s`.
    fn blit(&mut self, x0: usize, y0: usize, w: usize, h: usize, s: usize, px: impl Fn(usize) -> [u8; 3]) {
        for sy in 0..h {
            for sx in 0..w {
                let c = px(sy * w + sx);
                for dy in 0..s {
                    for dx in 0..s {
                        self.img.set(x0 + sx * s + dx, y0 + sy * s + dy, c);
                    }
                }
            }
        }
    }

    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3], scale: usize, max_w: usize) {
        draw_text(&mut self.img, x, y, s, c, scale, max_w);
    }

    /// The "no sketch" mark: a dark red tile with a red cross and the words
    /// centred on a dark box.
    fn no_sketch(&mut self, x0: usize, y0: usize, w: usize, h: usize, scale: usize) {
        let long = w.max(h).max(1) as i64;
        let half_thick = scale as i64 * long;
        for y in 0..h {
            for x in 0..w {
                let (xi, yi, wi, hi) = (x as i64, y as i64, w as i64, h as i64);
                let d1 = (xi * hi - yi * wi).abs();
                let d2 = (xi * hi - (hi - 1 - yi) * wi).abs();
                let c = if d1 <= half_thick || d2 <= half_thick { NO_SKETCH_MARK } else { NO_SKETCH_FILL };
                self.img.set(x0 + x, y0 + y, c);
            }
        }
        let text = "no sketch";
        let (tw, th) = (text_width(text, scale), text_height(scale));
        let pad = 3 * scale;
        if tw + 2 * pad <= w && th + 2 * pad <= h {
            let (bx, by) = (x0 + (w - tw - 2 * pad) / 2, y0 + (h - th - 2 * pad) / 2);
            self.fill(bx, by, tw + 2 * pad, th + 2 * pad, BACKGROUND);
            self.text(bx + pad, by + pad, text, NO_SKETCH_TEXT, scale, tw);
        } else {
            // A tile too small for the words: the label above still says "sketch".
            let tw = text_width("no", scale);
            if tw <= w && th <= h {
                self.text(x0 + (w - tw) / 2, y0 + (h - th) / 2, "no", NO_SKETCH_TEXT, scale, tw);
            }
        }
    }
}

fn grey(v: u8) -> [u8; 3] {
    [v, v, v]
}

/// Draws the contact sheet of `samples`, one row each in the given order.
/// Returns `(width, height, RGB8 pixels)`.
///
/// Panics when a sample's buffers do not match its `width x height` (a
/// [`DecodedSample`] from [`rdsr_formats::shard::RawSample::decode`] always does).
pub fn contact_sheet(samples: &[DecodedSample], opts: &SheetOptions) -> (u32, u32, Vec<u8>) {
    let l = SheetLayout::for_samples(samples, opts);
    let s = l.scale;
    let mut cv = Canvas { img: picture(l.width, l.height, BACKGROUND) };
    let inner_w = l.width - 2 * MARGIN;
    let (hx, hy) = l.header_origin();
    cv.text(hx, hy, &header_label(samples.len()), HEADER_COLOR, s, inner_w);
    for (r, smp) in samples.iter().enumerate() {
        let (w, h) = (smp.width as usize, smp.height as usize);
        let n = w * h;
        let check = |what: &str, len: usize, per: usize| {
            assert_eq!(len, n * per, "sample {}: {what} has {len} bytes, expected {} for {w}x{h}", smp.key, n * per)
        };
        check("normal", smp.normal.len(), 3);
        check("depth", smp.depth.len(), 1);
        check("mask", smp.mask.len(), 1);
        for (k, sil) in smp.silhouettes.iter().enumerate() {
            check(&format!("sil{k}"), sil.len(), 1);
        }
        if let Some(sk) = &smp.sketch {
            check("sketch", sk.len(), 1);
        }
        let (kx, ky) = l.key_origin(r);
        cv.text(kx, ky, &row_label(smp), KEY_COLOR, s, inner_w);
        for (c, label) in TILE_LABELS.iter().enumerate() {
            let (lx, ly) = l.label_origin(r, c);
            cv.text(lx, ly, label, LABEL_COLOR, s, l.tile_w);
        }
        let at = |c: usize| l.tile_origin(r, c);
        let (x, y) = at(0);
        cv.blit(x, y, w, h, s, |i| [smp.normal[3 * i], smp.normal[3 * i + 1], smp.normal[3 * i + 2]]);
        let dg = depth_grey(&smp.depth);
        let (x, y) = at(1);
        cv.blit(x, y, w, h, s, |i| grey(dg[i]));
        let (x, y) = at(2);
        cv.blit(x, y, w, h, s, |i| grey(smp.mask[i]));
        for (k, sil) in smp.silhouettes.iter().enumerate() {
            let (x, y) = at(3 + k);
            cv.blit(x, y, w, h, s, |i| grey(sil[i]));
        }
        let (x, y) = at(9);
        match &smp.sketch {
            Some(sk) => cv.blit(x, y, w, h, s, |i| grey(sk[i])),
            None => cv.no_sketch(x, y, w * s, h * s, s),
        }
        if r + 1 < samples.len() {
            cv.fill(MARGIN, l.separator_y(r), inner_w, 1, SEPARATOR_COLOR);
        }
    }
    (l.width as u32, l.height as u32, cv.img.into_raw())
}

/// Picks samples of a shard: `n` in all, shared out over `levels` in the
/// given order (earlier levels get the remainder), each level's views
/// spread over the views present with a stride coprime to their count
/// (13 of 36: views 0, 13, 26 cover every viewpoint and every zoom, then
/// 3, 16, 29, ...), sorted by view within a level. `ids` are the samples'
/// `(level, view)`; returns positions in `ids`, level by level. A level
/// without samples is an error.
pub fn select_samples(ids: &[(u32, usize)], levels: &[u32], n: usize) -> Result<Vec<usize>, String> {
    let mut lv: Vec<u32> = Vec::new();
    for &l in levels {
        if !lv.contains(&l) {
            lv.push(l);
        }
    }
    let mut present: Vec<u32> = ids.iter().map(|&(l, _)| l).collect();
    present.sort_unstable();
    present.dedup();
    let mut out = Vec::new();
    for (k, &level) in lv.iter().enumerate() {
        let mut views: Vec<usize> = ids.iter().filter(|&&(l, _)| l == level).map(|&(_, v)| v).collect();
        views.sort_unstable();
        views.dedup();
        if views.is_empty() {
            let p: Vec<String> = present.iter().map(|l| l.to_string()).collect();
            return Err(format!("has no samples of level {level} (levels present: {})", p.join(", ")));
        }
        let want = (n / lv.len() + usize::from(k < n % lv.len())).min(views.len());
        let m = views.len();
        let mut stride = m / 3 + 1;
        while gcd(stride, m) != 1 {
            stride += 1;
        }
        let mut chosen: Vec<usize> = (0..want).map(|j| views[j * stride % m]).collect();
        chosen.sort_unstable();
        for v in chosen {
            out.push(ids.iter().position(|&id| id == (level, v)).expect("view taken from ids"));
        }
    }
    Ok(out)
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

/// Reads a shard and decodes the samples [`select_samples`] picks.
pub fn load_samples(shard: &Path, levels: &[u32], n: usize) -> Result<Vec<DecodedSample>> {
    #[derive(serde::Deserialize)]
    struct Id {
        level: u32,
        view: usize,
    }
    let raw = read_shard(shard)?;
    if raw.is_empty() {
        bail!("{}: the shard has no samples", shard.display());
    }
    let ids = raw
        .iter()
        .map(|r| {
            let json = r
                .get("json")
                .ok_or_else(|| anyhow!("{}: sample {}: no {}.json member", shard.display(), r.key, r.key))?;
            let id: Id = serde_json::from_slice(json)
                .map_err(|e| anyhow!("{}: sample {}: {}.json: {e}", shard.display(), r.key, r.key))?;
            Ok((id.level, id.view))
        })
        .collect::<Result<Vec<_>>>()?;
    let picked = select_samples(&ids, levels, n).map_err(|e| anyhow!("{}: {e}", shard.display()))?;
    picked.into_iter().map(|i| Ok(raw[i].decode(shard)?)).collect()
}

/// `OUT/shards/manifest.json`.
pub fn manifest_path(out_dir: &Path) -> PathBuf {
    out_dir.join("shards").join("manifest.json")
}

/// Reads `OUT/shards/manifest.json`, saying how to make one when it is missing.
pub fn read_manifest(out_dir: &Path) -> Result<Manifest> {
    let p = manifest_path(out_dir);
    let bytes = std::fs::read(&p).map_err(|e| {
        anyhow!(
            "{}: {e} (object ids are looked up there: run `rdsr-render manifest --out {}`, set --out-dir, or pass shard .tar paths)",
            p.display(),
            out_dir.display()
        )
    })?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not a shard manifest", p.display()))
}

/// The shard of `object` in the manifest of `out_dir`.
pub fn object_shard(manifest: &Manifest, out_dir: &Path, object: &str) -> Result<PathBuf> {
    if let Some(s) = manifest.shards.iter().find(|s| s.object == object) {
        return Ok(out_dir.join("shards").join(&s.path));
    }
    let names: Vec<&str> = manifest.shards.iter().map(|s| s.object.as_str()).collect();
    let cat = object.split('-').next().unwrap_or(object);
    let near: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| n.contains(object) || object.contains(n) || n.split('-').next() == Some(cat))
        .take(5)
        .collect();
    let hint = if names.is_empty() {
        "it lists no shards".to_string()
    } else if near.is_empty() {
        format!("{} objects there, e.g. {}", names.len(), names.iter().take(5).copied().collect::<Vec<_>>().join(", "))
    } else {
        format!("did you mean {}?", near.join(", "))
    };
    bail!("unknown object '{object}': not in {} ({hint})", manifest_path(out_dir).display())
}

/// Whether a command-line argument names a shard file rather than an
/// object id: it ends in `.tar`, contains a `/`, or is an existing file.
pub fn is_shard_path(arg: &str) -> bool {
    arg.ends_with(".tar") || arg.contains('/') || Path::new(arg).is_file()
}

/// The sheet as PNG bytes.
pub fn encode_sheet(width: u32, height: u32, rgb: &[u8]) -> Vec<u8> {
    rdsr_formats::png::encode_rgb8(rgb, width, height)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn selection_spreads_views_and_levels() {
        let ids: Vec<(u32, usize)> = (0..3).flat_map(|l| (0..36).map(move |v| (l, v))).collect();
        let pick = select_samples(&ids, &[0, 2], 6).unwrap();
        let got: Vec<(u32, usize)> = pick.iter().map(|&i| ids[i]).collect();
        assert_eq!(got, [(0, 0), (0, 13), (0, 26), (2, 0), (2, 13), (2, 26)]);
        let got: Vec<(u32, usize)> = select_samples(&ids, &[1], 1).unwrap().iter().map(|&i| ids[i]).collect();
        assert_eq!(got, [(1, 0)]);
        // More than there are: every view once.
        let all = select_samples(&ids, &[0], 100).unwrap();
        assert_eq!(all, (0..36).collect::<Vec<_>>());
        // Remainder to the first levels.
        assert_eq!(select_samples(&ids, &[2, 0, 1], 4).unwrap().len(), 4);
        assert!(select_samples(&ids, &[7], 1).unwrap_err().contains("level 7 (levels present: 0, 1, 2)"));
    }

    #[test]
    fn depth_grey_maps_near_to_white() {
        assert_eq!(depth_grey(&[0, 100, 200, 150]), [0, 255, DEPTH_FAR_GREY, 159]);
        assert_eq!(depth_grey(&[0, 9, 9]), [0, 255, 255]);
        assert_eq!(depth_grey(&[0, 0]), [0, 0]);
    }
}
