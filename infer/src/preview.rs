//! `rdsr-infer --preview`: one PNG per sketch, `<stem>.preview.png`, with
//! side by side: the input drawing, the cleaned 128x128 sketch over its
//! silhouette, the mesh shaded from the front and from three other views
//! (three-quarter, side, top; Lambert shading of the z-buffer,
//! [`crate::shading::shade`]), and SR-Net's sketch of the mesh's normal
//! map (the learned path's frozen SR-Net; without one the panel says why).
//! With `--refine`, a second row shows the mesh before refinement.

use crate::report::sketch_panel;
use crate::shading::{orbit_camera, shade};
use crate::sketch_input::Prepared;
use image::RgbImage;
use rdsr_formats::font::{text_height, text_width};
use rdsr_formats::picture::{picture, Draw};
use rdsr_formats::Mesh;
use rdsr_train::refine::SrSketch;

/// Side of a panel in pixels (the 128x128 renders at 2x).
pub const PANEL: usize = 256;
/// Panels in the row.
pub const PANELS: usize = 7;
const MARGIN: usize = 8;
const TITLE_H: usize = 20;
const FOOTER_H: usize = 20;
/// Width of a preview PNG.
pub const WIDTH: usize = MARGIN + PANELS * (PANEL + MARGIN);
/// Height of a preview PNG with one row of mesh panels.
pub const HEIGHT: usize = TITLE_H + PANEL + FOOTER_H;

const INK: [u8; 3] = [40, 40, 40];
const FRAME: [u8; 3] = [200, 200, 200];

/// The input drawing composited on white and fitted into a panel (aspect kept).
fn input_panel(input: &image::DynamicImage) -> RgbImage {
    let rgba = input.to_rgba8();
    let (w, h) = rgba.dimensions();
    let s = (PANEL as f64 / w.max(h) as f64).min(8.0);
    let (nw, nh) = (
        ((w as f64 * s).round() as u32).clamp(1, PANEL as u32),
        ((h as f64 * s).round() as u32).clamp(1, PANEL as u32),
    );
    let filter = if s < 1.0 { image::imageops::FilterType::Triangle } else { image::imageops::FilterType::Nearest };
    let small = image::imageops::resize(&rgba, nw, nh, filter);
    let mut img = picture(PANEL, PANEL, [255, 255, 255]);
    let (ox, oy) = ((PANEL - nw as usize) / 2, (PANEL - nh as usize) / 2);
    for (x, y, p) in small.enumerate_pixels() {
        let a = p[3] as f64 / 255.0;
        let c = [0, 1, 2].map(|k| (p[k] as f64 * a + 255.0 * (1.0 - a)).round() as u8);
        img.set(ox + x as usize, oy + y as usize, c);
    }
    img
}

/// SR-Net's sketch (`r x r` in [0, 1], dark lines on white) in a panel.
fn sketch_probabilities_panel(v: &[f32], r: usize) -> RgbImage {
    let mut small = picture(r, r, [255, 255, 255]);
    for (k, &p) in v.iter().take(r * r).enumerate() {
        let g = (255.0 * (1.0 - p.clamp(0.0, 1.0))).round() as u8;
        small.set(k % r, k / r, [g, g, g]);
    }
    let mut img = picture(PANEL, PANEL, [255, 255, 255]);
    img.blit(&small, 0, 0, (PANEL / r.max(1)).max(1));
    img
}

/// The panel when there is no SR-Net sketch: why, wrapped.
fn srnet_panel(why: &str) -> RgbImage {
    let mut img = picture(PANEL, PANEL, [238, 238, 238]);
    let mut lines = vec!["sr-net: no sketch".to_string(), String::new()];
    let mut line = String::new();
    for word in why.to_lowercase().split_whitespace() {
        if !line.is_empty() && text_width(&format!("{line} {word}"), 1) > PANEL - 16 {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    for (k, line) in lines.iter().take(14).enumerate() {
        let x = (PANEL.saturating_sub(text_width(line, 1))) / 2;
        img.text(x, 48 + k * (text_height(1) + 2), line, INK, 1);
    }
    img
}

/// What the SR-Net panel shows: SR-Net's sketch of the mesh's normal map
/// or why there is none.
pub type SrPanel<'a> = std::result::Result<&'a SrSketch, &'a str>;

/// One row of mesh panels: the mesh shaded from four views and SR-Net's
/// sketch of it.
pub struct MeshRow<'a> {
    /// Prefix of the panel titles ("mesh", "before refinement").
    pub label: &'a str,
    pub mesh: &'a Mesh,
    pub sr: SrPanel<'a>,
}

/// Height of a preview PNG with `rows` rows of mesh panels.
pub fn height(rows: usize) -> usize {
    rows.max(1) * (TITLE_H + PANEL) + FOOTER_H
}

/// The preview of one sketch: `input` as read, `prepared` its dataset
/// form, then one row per mesh in the front frame (the reconstruction
/// first; with `--refine`, the mesh before refinement under it); `footer`
/// goes under the panels (file name, method, mesh size).
pub fn preview(input: &image::DynamicImage, prepared: &Prepared, rows: &[MeshRow], footer: &str) -> RgbImage {
    let mut img = picture(WIDTH, height(rows.len()), [255, 255, 255]);
    let (w, h) = prepared.sketch.dimensions();
    let s = PANEL / w.max(h) as usize;
    let size = crate::front::SIZE as u32;
    let views = [
        ("front", crate::front::camera()),
        ("three-quarter", orbit_camera(45.0, 25.0, size)),
        ("side (right)", orbit_camera(90.0, 0.0, size)),
        ("top", rdsr_formats::frame::frame_cameras(size)[4]),
    ];
    let inputs: Vec<(String, RgbImage)> = vec![
        ("input".into(), input_panel(input)),
        ("cleaned sketch and silhouette".into(), {
            let small = sketch_panel(prepared.sketch.as_raw(), prepared.mask.as_raw(), w as usize, h as usize);
            let mut p = picture(PANEL, PANEL, [255, 255, 255]);
            p.blit(&small, 0, 0, s.max(1));
            p
        }),
    ];
    for (row, r) in rows.iter().enumerate() {
        let mut panels: Vec<(usize, String, RgbImage)> = Vec::new();
        if row == 0 {
            panels.extend(inputs.iter().cloned().enumerate().map(|(k, (t, p))| (k, t, p)));
        }
        for (k, (name, cam)) in views.iter().enumerate() {
            let shaded = shade(r.mesh, cam, None);
            let mut p = picture(PANEL, PANEL, [255, 255, 255]);
            p.blit(&shaded, 0, 0, (PANEL / shaded.width() as usize).max(1));
            panels.push((2 + k, format!("{}: {name}", r.label), p));
        }
        let sr = match r.sr {
            Ok(s) => sketch_probabilities_panel(&s.values, s.resolution),
            Err(why) => srnet_panel(why),
        };
        panels.push((6, format!("{}: sr-net sketch", r.label), sr));
        let y0 = row * (TITLE_H + PANEL);
        for (k, title, p) in &panels {
            let x = MARGIN + k * (PANEL + MARGIN);
            img.text(x, y0 + (TITLE_H - text_height(1)) / 2, title, INK, 1);
            img.fill_rect(x - 1, y0 + TITLE_H - 1, PANEL + 2, PANEL + 2, FRAME);
            img.blit(p, x, y0 + TITLE_H, 1);
        }
    }
    let y = rows.len().max(1) * (TITLE_H + PANEL);
    img.text(MARGIN, y + (FOOTER_H - text_height(1)) / 2 + 1, footer, INK, 1);
    img
}
