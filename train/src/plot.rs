//! The run's loss curve as a PNG (`loss.png`), drawn by hand: the training
//! loss of every step (light), its mean per epoch and the validation loss
//! per epoch, against the step, on a log scale, with the labels in the
//! 5x7 font of `rdsr_formats::font`.

use rdsr_formats::font::{draw_text, text_width};

const W: usize = 720;
const H: usize = 420;
const LEFT: usize = 70;
const RIGHT: usize = 20;
const TOP: usize = 40;
const BOTTOM: usize = 40;
const BG: [u8; 3] = [255, 255, 255];
const AXIS: [u8; 3] = [60, 60, 60];
const GRID: [u8; 3] = [225, 225, 225];
const STEP: [u8; 3] = [170, 200, 235];
const TRAIN: [u8; 3] = [20, 90, 200];
const VAL: [u8; 3] = [220, 80, 20];

/// A series: points `(step, value)` and its colour.
struct Series<'a> {
    points: &'a [(f64, f64)],
    color: [u8; 3],
    dots: bool,
}

struct Canvas {
    rgb: Vec<u8>,
}

impl Canvas {
    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let i = 3 * (y as usize * W + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        rdsr_formats::draw::line_pixels(a, b, |x, y, _| self.set(x, y, c));
    }

    fn text(&mut self, x: usize, y: usize, s: &str, c: [u8; 3]) {
        draw_text(&mut self.rgb, W, x, y, s, c, 1, W.saturating_sub(x));
    }
}

fn fmt(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else if v >= 0.01 {
        format!("{v:.3}")
    } else {
        format!("{v:.1e}")
    }
}

/// RGB8 pixels (`720 x 420`) of the curves: `steps` = training loss per
/// step, `train` and `val` = `(step, loss)` at the end of each epoch.
pub fn loss_plot(title: &str, steps: &[(f64, f64)], train: &[(f64, f64)], val: &[(f64, f64)]) -> (Vec<u8>, u32, u32) {
    let mut cv = Canvas { rgb: [BG].repeat(W * H).concat() };
    let series = [
        Series { points: steps, color: STEP, dots: false },
        Series { points: train, color: TRAIN, dots: true },
        Series { points: val, color: VAL, dots: true },
    ];
    let all = series.iter().flat_map(|s| s.points.iter()).filter(|p| p.1.is_finite() && p.1 > 0.0);
    let (mut xmax, mut lo, mut hi) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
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
    let (pw, ph) = ((W - LEFT - RIGHT) as f64, (H - TOP - BOTTOM) as f64);
    let px = |x: f64| (LEFT as f64 + x / xmax * pw).round() as i64;
    let py = |y: f64| (TOP as f64 + (l1 - y.log10()) / (l1 - l0) * ph).round() as i64;
    // Grid and y labels at each quarter decade.
    let mut l = l0;
    while l <= l1 + 1e-9 {
        let y = py(10f64.powf(l));
        cv.line((LEFT as i64, y), ((W - RIGHT) as i64, y), GRID);
        let label = fmt(10f64.powf(l));
        cv.text(LEFT.saturating_sub(6 + text_width(&label, 1)), (y - 3).max(0) as usize, &label, AXIS);
        l += 0.25;
    }
    // x labels at five steps.
    for k in 0..=4 {
        let x = xmax * k as f64 / 4.0;
        let label = format!("{}", x.round() as u64);
        let xp = px(x);
        cv.line((xp, (H - BOTTOM) as i64), (xp, (H - BOTTOM + 4) as i64), AXIS);
        cv.text((xp as usize).saturating_sub(text_width(&label, 1) / 2), H - BOTTOM + 8, &label, AXIS);
    }
    cv.line((LEFT as i64, TOP as i64), (LEFT as i64, (H - BOTTOM) as i64), AXIS);
    cv.line((LEFT as i64, (H - BOTTOM) as i64), ((W - RIGHT) as i64, (H - BOTTOM) as i64), AXIS);
    for s in &series {
        let pts: Vec<(i64, i64)> =
            s.points.iter().filter(|p| p.1.is_finite() && p.1 > 0.0).map(|&(x, y)| (px(x), py(y))).collect();
        for w in pts.windows(2) {
            cv.line(w[0], w[1], s.color);
        }
        if s.dots {
            for &(x, y) in &pts {
                for d in -2..=2 {
                    cv.line((x - 2, y + d), (x + 2, y + d), s.color);
                }
            }
        }
    }
    cv.text(LEFT, 10, title, AXIS);
    cv.text(W / 2 - 20, H - 14, "step", AXIS);
    let mut x = LEFT + 10;
    // A legend entry for each curve drawn.
    let named = [
        ("train loss (step)", STEP, steps.len()),
        ("train (epoch mean)", TRAIN, train.len()),
        ("val loss", VAL, val.len()),
    ];
    for (name, c, _) in named.into_iter().filter(|e| e.2 > 0) {
        for d in 0..3 {
            cv.line((x as i64, (TOP - 12 + d) as i64), ((x + 14) as i64, (TOP - 12 + d) as i64), c);
        }
        cv.text(x + 18, TOP - 14, name, AXIS);
        x += 18 + text_width(name, 1) + 20;
    }
    (cv.rgb, W as u32, H as u32)
}

/// [`loss_plot`] encoded as PNG.
pub fn loss_png(title: &str, steps: &[(f64, f64)], train: &[(f64, f64)], val: &[(f64, f64)]) -> Vec<u8> {
    let (rgb, w, h) = loss_plot(title, steps, train, val);
    rdsr_formats::png::encode_rgb8(&rgb, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_curves_deterministically() {
        let steps: Vec<(f64, f64)> = (1..100).map(|s| (s as f64, 1.0 / s as f64)).collect();
        let train = [(50.0, 0.03), (99.0, 0.012)];
        let val = [(50.0, 0.05), (99.0, 0.02)];
        let (rgb, w, h) = loss_plot("sr", &steps, &train, &val);
        assert_eq!(rgb.len(), (3 * w * h) as usize);
        let count = |c: [u8; 3]| rgb.chunks(3).filter(|p| *p == c).count();
        assert!(count(STEP) > 100 && count(TRAIN) > 10 && count(VAL) > 10);
        assert_eq!(loss_png("sr", &steps, &train, &val), loss_png("sr", &steps, &train, &val));
        // Empty and degenerate input still draws axes.
        let (rgb, _, _) = loss_plot("empty", &[], &[], &[(0.0, 0.0)]);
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
) -> Vec<u8> {
    let label = 14;
    let sheet_w = (6 * w).max(W);
    let sheet_h = 3 * (label + h) + H;
    let mut rgb = vec![255u8; 3 * sheet_w * sheet_h];
    let names = [
        "targets (shard sil0..5)",
        "fitted as rendered for the loss",
        "hard: green both / red fit only / blue target only",
    ];
    for (r, name) in names.iter().enumerate() {
        let y0 = r * (label + h);
        draw_text(&mut rgb, sheet_w, 4, y0 + 3, name, AXIS, 1, sheet_w - 4);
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
                    let p = 3 * ((y0 + label + y) * sheet_w + k * w + x);
                    rgb[p..p + 3].copy_from_slice(&c);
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
    let (plot, pw, ph) = loss_plot(&title, &steps, &[], &[]);
    let y0 = 3 * (label + h);
    for y in 0..ph as usize {
        let src = &plot[3 * y * pw as usize..3 * (y + 1) * pw as usize];
        let dst = 3 * ((y0 + y) * sheet_w);
        rgb[dst..dst + src.len()].copy_from_slice(src);
    }
    rdsr_formats::png::encode_rgb8(&rgb, sheet_w as u32, sheet_h as u32)
}
