//! The run's loss curve as a PNG (`loss.png`, plotters): the training loss
//! of every step (light), its mean per epoch and the validation loss per
//! epoch, against the step, on a log scale; and `rdsr-train fit`'s sheet.

use plotters::prelude::*;
use rdsr_formats::font::draw_text;
use rdsr_formats::plot::{colour, draw_rgb, text_style, Area, PlotError};

const W: u32 = 720;
const H: u32 = 420;
const AXIS: [u8; 3] = [60, 60, 60];
const GRID: [u8; 3] = [225, 225, 225];
const STEP: [u8; 3] = [170, 200, 235];
const TRAIN: [u8; 3] = [20, 90, 200];
const VAL: [u8; 3] = [220, 80, 20];

/// A loss value as an axis label.
fn fmt(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 0.01 {
        format!("{v:.3}")
    } else {
        format!("{v:.1e}")
    }
}

/// The finite, positive points of a series (a log axis shows no others).
fn positive(points: &[(f64, f64)]) -> Vec<(f64, f64)> {
    points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite() && p.1 > 0.0).collect()
}

fn draw_curves(
    area: &Area,
    title: &str,
    steps: &[(f64, f64)],
    train: &[(f64, f64)],
    val: &[(f64, f64)],
) -> Result<(), PlotError> {
    let series = [
        ("train loss (step)", STEP, positive(steps), false),
        ("train (epoch mean)", TRAIN, positive(train), true),
        ("val loss", VAL, positive(val), true),
    ];
    let (mut xmax, mut lo, mut hi) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in series.iter().flat_map(|s| s.2.iter()) {
        xmax = xmax.max(x);
        lo = lo.min(y);
        hi = hi.max(y);
    }
    if !lo.is_finite() {
        (lo, hi) = (0.1, 1.0);
    }
    // Log axis padded to whole quarter decades.
    let (l0, mut l1) = ((lo.log10() * 4.0).floor() / 4.0, (hi.log10() * 4.0).ceil() / 4.0);
    if l1 <= l0 {
        l1 = l0 + 0.25;
    }
    let text = |size: u32| text_style(size, AXIS);
    let mut chart = ChartBuilder::on(area)
        .caption(title, text(13))
        .margin(12)
        .x_label_area_size(32)
        .y_label_area_size(64)
        // The y axis is log10 of the loss, labelled with the loss itself.
        .build_cartesian_2d(0.0..xmax, l0..l1)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(colour(GRID))
        .axis_style(colour(AXIS))
        .label_style(text(11))
        .axis_desc_style(text(11))
        .x_desc("step")
        .x_labels(5)
        .x_label_formatter(&|x| format!("{}", x.round() as u64))
        .y_labels(((l1 - l0) / 0.25).round() as usize + 1)
        .y_label_formatter(&|y| fmt(10f64.powf(*y)))
        .draw()?;
    for (name, c, points, dots) in &series {
        if points.is_empty() {
            continue;
        }
        let points: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x, y.log10())).collect();
        let style = colour(*c).stroke_width(if *dots { 2 } else { 1 });
        chart
            .draw_series(LineSeries::new(points.iter().copied(), style))?
            .label(*name)
            .legend(move |(x, y)| Rectangle::new([(x, y - 1), (x + 14, y + 1)], colour(*c).filled()));
        if *dots {
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 3, colour(*c).filled())))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(colour(GRID))
        .label_font(text(11))
        .draw()?;
    Ok(())
}

/// RGB8 pixels (`720 x 420`) of the curves: `steps` = training loss per
/// step, `train` and `val` = `(step, loss)` at the end of each epoch.
pub fn loss_plot(
    title: &str,
    steps: &[(f64, f64)],
    train: &[(f64, f64)],
    val: &[(f64, f64)],
) -> Result<(Vec<u8>, u32, u32), String> {
    let rgb = draw_rgb(W, H, |area| draw_curves(area, title, steps, train, val))?;
    Ok((rgb, W, H))
}

/// [`loss_plot`] encoded as PNG.
pub fn loss_png(
    title: &str,
    steps: &[(f64, f64)],
    train: &[(f64, f64)],
    val: &[(f64, f64)],
) -> Result<Vec<u8>, String> {
    let (rgb, w, h) = loss_plot(title, steps, train, val)?;
    Ok(rdsr_formats::png::encode_rgb8(&rgb, w, h))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_curves_deterministically() {
        let steps: Vec<(f64, f64)> = (1..100).map(|s| (s as f64, 1.0 / s as f64)).collect();
        let train = [(50.0, 0.03), (99.0, 0.012)];
        let val = [(50.0, 0.05), (99.0, 0.02)];
        let (rgb, w, h) = loss_plot("sr", &steps, &train, &val).unwrap();
        assert_eq!(rgb.len(), (3 * w * h) as usize);
        let count = |c: [u8; 3]| rgb.chunks(3).filter(|p| *p == c).count();
        assert!(count(STEP) > 100 && count(TRAIN) > 10 && count(VAL) > 10);
        assert_eq!(loss_png("sr", &steps, &train, &val), loss_png("sr", &steps, &train, &val));
        // Empty and degenerate input still draws axes.
        let (rgb, _, _) = loss_plot("empty", &[], &[], &[(0.0, 0.0)]).unwrap();
        assert!(rgb.chunks(3).any(|p| p == AXIS));
    }
}

/// `rdsr-train fit`'s picture (PNG): the six target silhouettes, the six
/// fitted soft silhouettes (grey levels), their difference of the hard
/// silhouettes (green both, red fitted only, blue target only), and the
/// loss curve with the IoU in its title. `rows` are `(step, loss, iou)`.
pub fn fit_sheet(
    key: &str,
    target: &[f32],
    fitted: &[f32],
    hard: &[bool],
    (w, h): (usize, usize),
    rows: &[(usize, f64, f64, f64)],
) -> Result<Vec<u8>, String> {
    let label = 16;
    let sheet_w = (6 * w).max(W as usize);
    let sheet_h = 3 * (label + h) + H as usize;
    let mut img = image::RgbImage::from_pixel(sheet_w as u32, sheet_h as u32, image::Rgb([255, 255, 255]));
    let names = [
        "targets (shard sil0..5)",
        "fitted as rendered for the loss",
        "hard: green both / red fit only / blue target only",
    ];
    for (r, name) in names.iter().enumerate() {
        let y0 = r * (label + h);
        draw_text(&mut img, 4, y0 + 2, name, AXIS, 1, sheet_w - 4);
        for k in 0..6 {
            for y in 0..h {
                for x in 0..w {
                    let i = k * w * h + y * w + x;
                    let (t, f, fh) = (target[i], fitted[i], hard[i]);
                    let c = match r {
                        0 => [(t * 255.0) as u8; 3],
                        1 => [(f.clamp(0.0, 1.0) * 255.0) as u8; 3],
                        _ => match (fh, t > 0.5) {
                            (true, true) => [40, 170, 60],
                            (true, false) => [220, 40, 30],
                            (false, true) => [40, 80, 220],
                            (false, false) => [0, 0, 0],
                        },
                    };
                    img.put_pixel((k * w + x) as u32, (y0 + label + y) as u32, image::Rgb(c));
                }
            }
        }
    }
    let steps: Vec<(f64, f64)> = rows.iter().map(|&(s, l, _, _)| (s.max(1) as f64, l)).collect();
    let last = rows.last().map(|r| r.2).unwrap_or(0.0);
    let title = format!(
        "fit {key}: loss per step. hard six-view IoU {:.3} to {last:.3}",
        rows.first().map(|r| r.2).unwrap_or(0.0)
    );
    let (plot, pw, ph) = loss_plot(&title, &steps, &[], &[])?;
    let plot = image::RgbImage::from_raw(pw, ph, plot).expect("the plot's buffer is pw x ph");
    image::imageops::replace(&mut img, &plot, 0, (3 * (label + h)) as i64);
    Ok(rdsr_formats::png::encode_rgb8(img.as_raw(), sheet_w as u32, sheet_h as u32))
}
