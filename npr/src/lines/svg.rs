//! The visible polylines as an SVG drawing (black strokes of the raster
//! width on a transparent page of the image's size, one group per line kind).

use crate::lines::segment::LineKind;
use crate::lines::visibility::Polyline;
use std::fmt::Write;

/// SVG text for `lines` drawn in a `width x height` image.
pub fn svg(lines: &[Polyline], width: u32, height: u32, stroke_px: f64) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width}\" height=\"{height}\" viewBox=\"0 0 {width} {height}\">"
    );
    for kind in [LineKind::Contour, LineKind::Suggestive] {
        let name = match kind {
            LineKind::Contour => "contours",
            LineKind::Suggestive => "suggestive",
        };
        let _ = writeln!(
            s,
            "<g id=\"{name}\" fill=\"none\" stroke=\"black\" stroke-width=\"{stroke_px}\" stroke-linecap=\"round\" stroke-linejoin=\"round\">"
        );
        for l in lines.iter().filter(|l| l.kind == kind) {
            s.push_str("<polyline points=\"");
            for (i, p) in l.points.iter().enumerate() {
                // Pixel centres are at integers here and at +0.5 in SVG user units.
                let _ = write!(s, "{}{:.3},{:.3}", if i > 0 { " " } else { "" }, p[0] + 0.5, p[1] + 0.5);
            }
            s.push_str("\"/>\n");
        }
        s.push_str("</g>\n");
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polylines_become_svg_polylines() {
        let l = vec![
            Polyline { kind: LineKind::Contour, points: vec![[0.0, 0.0], [9.5, 3.25]] },
            Polyline { kind: LineKind::Suggestive, points: vec![[1.0, 1.0], [2.0, 2.0]] },
        ];
        let s = svg(&l, 128, 64, 1.25);
        assert!(s.starts_with("<svg") && s.trim_end().ends_with("</svg>"));
        assert!(s.contains("points=\"0.500,0.500 10.000,3.750\""));
        assert_eq!(s.matches("<polyline").count(), 2);
        assert!(s.contains("viewBox=\"0 0 128 64\""));
    }
}
