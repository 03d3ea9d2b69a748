//! `gallery.png`: the best, median and worst samples by normal distance,
//! each as its sketch, the prediction and the ground truth shaded from the
//! front and coloured by the distance to the other surface.

use super::plots::{fmt_axis, nice_ceil_fine};
use crate::eval::GalleryRow;
use crate::shading::{colour_map, shade};
use image::RgbImage;
use rdsr_formats::font::text_height;
use rdsr_formats::picture::{picture, Draw};
use rdsr_formats::Mesh;

const INK: [u8; 3] = [40, 40, 40];

/// Per-vertex distance of `from` to the surface of `to`.
pub fn vertex_distances(from: &Mesh, to: &Mesh) -> Vec<f64> {
    let cp = rdsr_formats::measure::closest::ClosestPoints::new(to);
    from.positions.iter().map(|&p| cp.query(p).map(|c| c.distance).unwrap_or(f64::NAN)).collect()
}

/// The colour scale of the gallery: the 90th percentile of the distances shown, rounded up by [`nice_ceil_fine`].
fn gallery_scale(d: &[&[f64]]) -> f64 {
    let mut all: Vec<f64> = d.iter().flat_map(|x| x.iter().copied()).filter(|v| v.is_finite()).collect();
    if all.is_empty() {
        return 0.1;
    }
    all.sort_by(f64::total_cmp);
    nice_ceil_fine(all[((all.len() - 1) as f64 * 0.9) as usize].max(1e-4))
}

/// The sketch panel: lines black on white, the silhouette tinted.
pub fn sketch_panel(sketch: &[u8], mask: &[u8], w: usize, h: usize) -> RgbImage {
    let mut img = picture(w, h, [255, 255, 255]);
    for k in 0..w * h {
        let c = if sketch[k] > 127 {
            [0, 0, 0]
        } else if mask[k] > 127 {
            [215, 228, 245]
        } else {
            [255, 255, 255]
        };
        img.set(k % w, k / w, c);
    }
    img
}

pub const GALLERY_SCALE: usize = 2;

/// `gallery.png`: per row sketch | prediction | ground truth, the meshes
/// shaded from the front and coloured by each vertex's distance to the
/// other surface, one colour bar for all.
pub fn gallery(rows: &[GalleryRow], method: &str) -> RgbImage {
    let s = GALLERY_SCALE;
    let panel = 128 * s;
    let (margin, gap, head, label_h, bar_w) = (12usize, 10usize, 44usize, 16usize, 16usize);
    let cols = 3;
    let width = margin + cols * (panel + gap) + bar_w + 70;
    let height = head + rows.len().max(1) * (label_h + panel + gap) + margin;
    let mut img = picture(width, height, [255, 255, 255]);
    let dist: Vec<(Vec<f64>, Vec<f64>)> =
        rows.iter().map(|r| (vertex_distances(&r.pred, &r.gt), vertex_distances(&r.gt, &r.pred))).collect();
    let refs: Vec<&[f64]> = dist.iter().flat_map(|(a, b)| [a.as_slice(), b.as_slice()]).collect();
    let scale = gallery_scale(&refs);
    img.text(margin, 6, &format!("{method}: best / median / worst by normal distance"), INK, 2);
    let titles = ["sketch and mask", "prediction (distance to gt)", "ground truth (distance to prediction)"];
    for (c, t) in titles.iter().enumerate() {
        img.text(margin + c * (panel + gap), head - text_height(1) - 2, t, INK, 1);
    }
    let front = crate::front::camera();
    let colours = |d: &[f64]| -> Vec<[f64; 3]> { d.iter().map(|&v| colour_map(v / scale)).collect() };
    for (i, r) in rows.iter().enumerate() {
        let y = head + i * (label_h + panel + gap);
        let label = format!(
            "{}: {}  normal {:.2} deg  depth {:.4}  six-view iou {:.3}",
            r.role, r.result.key, r.result.normal_distance_deg, r.result.depth_error, r.result.iou_mean
        );
        img.text(margin, y + 1, &label, INK, 1);
        let y = y + label_h;
        img.blit(&sketch_panel(&r.sketch, &r.mask, r.width, r.height), margin, y, s);
        let (dp, dg) = &dist[i];
        img.blit(&shade(&r.pred, &front, Some(&colours(dp))), margin + panel + gap, y, s);
        img.blit(&shade(&r.gt, &front, Some(&colours(dg))), margin + 2 * (panel + gap), y, s);
    }
    // Colour bar.
    let bx = margin + cols * (panel + gap);
    let (by0, by1) = (head + label_h, height - margin - gap);
    for y in by0..by1 {
        let t = 1.0 - (y - by0) as f64 / (by1 - by0 - 1).max(1) as f64;
        let c = colour_map(t).map(|v| (v * 255.0).round() as u8);
        img.fill_rect(bx, y, bar_w, 1, c);
    }
    for k in 0..=4 {
        let v = scale * k as f64 / 4.0;
        let y = by1 - 1 - ((by1 - by0 - 1) as f64 * k as f64 / 4.0).round() as usize;
        img.fill_rect(bx + bar_w, y, 4, 1, INK);
        img.text(bx + bar_w + 6, y.saturating_sub(text_height(1) / 2), &fmt_axis(v), INK, 1);
    }
    img.text(bx, by0 - text_height(1) - 2, "distance", INK, 1);
    img
}
