//! `plot_<metric>.png`: a bar per category and one for all samples (the
//! mean, labelled), the median as a tick, and the paper's four-legs figure
//! as a dashed line where it has one; drawn with plotters
//! (`rdsr_formats::plot`).

use super::tables::{Metric, Stat, Tables};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use rdsr_formats::plot::{colour, draw_rgb, text_style as font, Area, PlotError};
use std::collections::BTreeMap;

const INK: [u8; 3] = [40, 40, 40];
const GRID: [u8; 3] = [225, 225, 225];
const BAR: [u8; 3] = [70, 120, 190];
const BAR_ALL: [u8; 3] = [120, 120, 120];
const PAPER: [u8; 3] = [210, 60, 30];

/// The smallest of 1, 2, 2.5, 5 times a power of ten at or above `v`.
pub fn nice_ceil(v: f64) -> f64 {
    if !(v > 0.0) || !v.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    for m in [1.0, 2.0, 2.5, 5.0, 10.0] {
        if m * p >= v * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 times a power of ten at or above `v`.
pub fn nice_ceil_fine(v: f64) -> f64 {
    if !(v > 0.0) || !v.is_finite() {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    for m in [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0] {
        if m * p >= v * (1.0 - 1e-12) {
            return m * p;
        }
    }
    10.0 * p
}

/// A number for an axis: no trailing zeros after the point.
pub fn fmt_axis(v: f64) -> String {
    let s = fmt_axis_raw(v);
    if s.contains('.') && !s.contains('e') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn fmt_axis_raw(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.2}")
    } else if v.abs() >= 0.001 {
        format!("{v:.4}")
    } else {
        format!("{v:.1e}")
    }
}

pub const PLOT_W: usize = 640;
pub const PLOT_H: usize = 360;

/// A bar per group of `t` (categories, then "all"): the mean, with the
/// median as a tick; PNG bytes.
pub fn bar_plot(m: &Metric, t: &Tables, subtitle: &str) -> Result<Vec<u8>, String> {
    let groups: Vec<&(String, usize, BTreeMap<String, Stat>)> = t.iter().skip(1).chain(t.first()).collect();
    let vals: Vec<Stat> = groups.iter().map(|g| g.2[m.id]).collect();
    let hi = if m.unit_range {
        1.0
    } else {
        let top_v =
            vals.iter().flat_map(|s| [s.mean, s.median]).chain(m.paper).filter(|v| v.is_finite()).fold(0.0, f64::max);
        nice_ceil(top_v * 1.05)
    };
    let rgb = draw_rgb(PLOT_W as u32, PLOT_H as u32, |area| draw_bars(area, m, &groups, &vals, hi, subtitle))?;
    Ok(rdsr_formats::png::encode_rgb8(&rgb, PLOT_W as u32, PLOT_H as u32))
}

fn draw_bars(
    area: &Area,
    m: &Metric,
    groups: &[&(String, usize, BTreeMap<String, Stat>)],
    vals: &[Stat],
    hi: f64,
    subtitle: &str,
) -> Result<(), PlotError> {
    let better = if m.higher_is_better { "higher is better" } else { "lower is better" };
    area.draw(&Text::new(format!("{} by category ({better})", m.title), (70, 8), font(17, INK)))?;
    area.draw(&Text::new(subtitle.to_string(), (70, 30), font(11, INK)))?;
    area.draw(&Text::new("bar: mean. tick: median. (samples)".to_string(), (70, PLOT_H as i32 - 18), font(11, INK)))?;
    let n = groups.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .margin_top(50)
        .margin_bottom(24)
        .margin_right(20)
        .x_label_area_size(26)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..n as f64, 0.0..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_labels(5)
        .light_line_style(TRANSPARENT)
        .bold_line_style(colour(GRID))
        .axis_style(colour(INK))
        .label_style(font(11, INK))
        .y_label_formatter(&|v| fmt_axis(*v))
        .draw()?;
    let centre = |i: usize, v: f64| chart.backend_coord(&(i as f64 + 0.5, v.clamp(0.0, hi)));
    let slot = {
        let (a, b) = (chart.backend_coord(&(0.0, 0.0)), chart.backend_coord(&(1.0, 0.0)));
        (b.0 - a.0).max(1)
    };
    let half = (slot * 3 / 10).max(1);
    for (i, (g, st)) in groups.iter().zip(vals).enumerate() {
        let (cx, base) = centre(i, 0.0);
        if st.mean.is_finite() {
            let (_, top) = centre(i, st.mean);
            let c = if g.0 == "all" { BAR_ALL } else { BAR };
            area.draw(&Rectangle::new([(cx - half, top), (cx + half, base)], colour(c).filled()))?;
            let label = fmt_axis(st.mean);
            area.draw(&Text::new(label, (cx, top - 4), font(11, INK).pos(Pos::new(HPos::Center, VPos::Bottom))))?;
        }
        if st.median.is_finite() {
            let (_, y) = centre(i, st.median);
            area.draw(&Rectangle::new([(cx - half - 3, y), (cx + half + 3, y + 1)], colour(INK).filled()))?;
        }
        let name = format!("{} ({})", g.0, g.1);
        area.draw(&Text::new(name, (cx, base + 8), font(11, INK).pos(Pos::new(HPos::Center, VPos::Top))))?;
    }
    if let Some(p) = m.paper {
        let paper = colour(PAPER).stroke_width(1);
        chart.draw_series(DashedLineSeries::new([(0.0, p), (n as f64, p)], 5, 3, paper))?;
        let (x, y) = chart.backend_coord(&(n as f64, p.clamp(0.0, hi)));
        let label = format!("paper: four-legs (full) {}", fmt_axis(p));
        area.draw(&Text::new(label, (x, y - 4), font(11, PAPER).pos(Pos::new(HPos::Right, VPos::Bottom))))?;
    }
    Ok(())
}
