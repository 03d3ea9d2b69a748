//! OFF reader and writer, written by hand: `off-rs` refuses large files and
//! the `OFF<nv> <nf> <ne>` header of some Princeton files, and no other
//! maintained crate reads OFF. Accepts `OFF`, `COFF`, `NOFF`, `CNOFF` headers
//! (extra per-vertex values and per-face colours are ignored), `#` comments,
//! blank lines, and polygon faces (fan-triangulated).

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use crate::polygon::PolygonMesh;
use glam::DVec3;
use std::io::Write;

/// Lines of the file with comments stripped, blank lines skipped, each with
/// its 1-based line number.
struct Lines<'a> {
    inner: std::iter::Enumerate<std::str::Lines<'a>>,
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a str);
    fn next(&mut self) -> Option<Self::Item> {
        for (i, line) in self.inner.by_ref() {
            let line = match line.find('#') {
                Some(k) => &line[..k],
                None => line,
            };
            let line = line.trim();
            if !line.is_empty() {
                return Some((i + 1, line));
            }
        }
        None
    }
}

/// Parses OFF text into polygons, validating everything (see [`MeshError`]).
/// `name` is the file name used in error messages.
pub fn parse_off_polygons(bytes: &[u8], name: &str) -> Result<PolygonMesh, MeshError> {
    let err = |line: Option<usize>, kind| MeshError::new(name, line, kind);
    let text = std::str::from_utf8(bytes).map_err(|e| err(None, K::BadHeader(format!("file is not text ({e})"))))?;
    let mut lines = Lines { inner: text.lines().enumerate() };

    // Header keyword, possibly glued to the counts ("OFF4 2 0").
    let (hline, first) = lines.next().ok_or_else(|| err(None, K::Truncated("no OFF header".into())))?;
    let keyword_len = first.find(|c: char| !c.is_ascii_alphabetic()).unwrap_or(first.len());
    let keyword = &first[..keyword_len];
    if !matches!(keyword, "OFF" | "COFF" | "NOFF" | "CNOFF") {
        return Err(err(Some(hline), K::BadHeader(format!("expected 'OFF', found '{}'", truncate(first)))));
    }
    let vertex_has_normal = keyword.contains('N');
    let mut count_tokens: Vec<(usize, &str)> = first[keyword_len..].split_whitespace().map(|t| (hline, t)).collect();
    while count_tokens.len() < 3 {
        match lines.next() {
            Some((l, line)) => count_tokens.extend(line.split_whitespace().map(|t| (l, t))),
            None => {
                return Err(err(
                    Some(hline),
                    K::Truncated("header ends before the vertex, face and edge counts".into()),
                ))
            }
        }
        if count_tokens.len() > 3 {
            let l = count_tokens[3].0;
            return Err(err(Some(l), K::BadHeader("more than three counts in the header".into())));
        }
    }
    if count_tokens.len() > 3 {
        return Err(err(Some(hline), K::BadHeader("more than three counts in the header".into())));
    }
    let count = |(l, t): (usize, &str), what: &str| -> Result<usize, MeshError> {
        t.parse::<usize>().map_err(|_| {
            err(Some(l), K::BadHeader(format!("{what} count '{}' is not a non-negative integer", truncate(t))))
        })
    };
    let nv = count(count_tokens[0], "vertex")?;
    let nf = count(count_tokens[1], "face")?;
    count(count_tokens[2], "edge")?;
    let counts_line = count_tokens[2].0;

    // Never trust declared counts for allocation: each vertex line needs at
    // least 6 bytes ("0 0 0\n"), each face line at least 8.
    let mut positions = Vec::with_capacity(nv.min(bytes.len() / 6 + 1));
    let mut last_line = counts_line;
    for i in 0..nv {
        let (l, line) = lines
            .next()
            .ok_or_else(|| err(Some(last_line), K::Truncated(format!("expected {nv} vertices, found {i}"))))?;
        last_line = l;
        let mut it = line.split_whitespace();
        let mut p = [0.0f64; 3];
        for (k, c) in p.iter_mut().enumerate() {
            let t = it
                .next()
                .ok_or_else(|| err(Some(l), K::CountMismatch(format!("vertex {i} has {k} coordinates, expected 3"))))?;
            *c = parse_f64(t)
                .ok_or_else(|| err(Some(l), K::BadNumber(format!("vertex {i} coordinate '{}'", truncate(t)))))?;
            if !c.is_finite() {
                return Err(err(Some(l), K::NonFinite(format!("vertex {i} coordinate '{t}'"))));
            }
        }
        if vertex_has_normal && it.clone().count() < 3 {
            return Err(err(Some(l), K::CountMismatch(format!("vertex {i} lacks the normal NOFF declares"))));
        }
        positions.push(DVec3::from_array(p));
    }

    let mut polygons = Vec::with_capacity(nf.min(bytes.len() / 8 + 1));
    for i in 0..nf {
        let (l, line) = lines
            .next()
            .ok_or_else(|| err(Some(last_line), K::Truncated(format!("expected {nf} faces, found {i}"))))?;
        last_line = l;
        let mut it = line.split_whitespace();
        let t = it.next().unwrap_or("");
        let n: usize =
            t.parse().map_err(|_| err(Some(l), K::BadNumber(format!("face {i} vertex count '{}'", truncate(t)))))?;
        if n < 3 {
            return Err(err(Some(l), K::FaceTooSmall(n)));
        }
        let mut poly = Vec::with_capacity(n.min(line.len()));
        for k in 0..n {
            let t = it.next().ok_or_else(|| {
                err(Some(l), K::CountMismatch(format!("face {i} declares {n} vertices but lists {k}")))
            })?;
            let idx: i64 =
                t.parse().map_err(|_| err(Some(l), K::BadNumber(format!("face {i} index '{}'", truncate(t)))))?;
            if idx < 0 || idx as u64 >= nv as u64 {
                return Err(err(Some(l), K::IndexOutOfRange { index: idx, vertex_count: nv }));
            }
            poly.push(idx as u32);
        }
        polygons.push(poly);
    }
    if let Some((l, _)) = lines.next() {
        return Err(err(
            Some(l),
            K::CountMismatch(format!("data after the {nv} vertices and {nf} faces the header declares")),
        ));
    }
    Ok(PolygonMesh { positions, polygons })
}

/// Parses an OFF file into a triangle mesh (polygons fan-triangulated).
pub fn parse_off(bytes: &[u8], name: &str) -> Result<Mesh, MeshError> {
    Ok(parse_off_polygons(bytes, name)?.triangulate())
}

/// Writes a mesh as ASCII OFF with 6 significant decimals of each
/// coordinate (`{:.6}` of values in the unit sphere: ~1e-6 resolution).
pub fn write_off<W: Write>(mesh: &Mesh, out: &mut W) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(out);
    writeln!(w, "OFF")?;
    writeln!(w, "{} {} 0", mesh.positions.len(), mesh.faces.len())?;
    for p in &mesh.positions {
        writeln!(w, "{} {} {}", fmt6(p.x), fmt6(p.y), fmt6(p.z))?;
    }
    for f in &mesh.faces {
        writeln!(w, "3 {} {} {}", f[0], f[1], f[2])?;
    }
    w.flush()
}

/// `{:.6}` without a negative zero, so output does not depend on rounding noise.
fn fmt6(x: f64) -> String {
    let s = format!("{x:.6}");
    if s == "-0.000000" {
        "0.000000".to_string()
    } else {
        s
    }
}

/// Rust's float parser accepts "nan", "inf" and "infinity": we report those
/// as non-finite rather than as bad numbers, which is what the user wrote.
fn parse_f64(t: &str) -> Option<f64> {
    t.parse::<f64>().ok()
}

/// At most 40 characters of a token, for error messages.
pub(crate) fn truncate(s: &str) -> String {
    if s.chars().count() > 40 {
        format!("{}...", s.chars().take(40).collect::<String>())
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kind(s: &str) -> (Option<usize>, K) {
        let e = parse_off(s.as_bytes(), "t.off").unwrap_err();
        assert_eq!(e.file, "t.off");
        (e.line, e.kind)
    }

    #[test]
    fn reads_plain_and_glued_headers_and_comments() {
        let a = parse_off(b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "a").unwrap();
        let b = parse_off(b"# c\nOFF3 1 0 # counts\n\n0 0 0\n1 0 0 # v\n0 1 0\n3 0 1 2\n", "b").unwrap();
        assert_eq!(a, b);
        assert_eq!(a.faces, vec![[0, 1, 2]]);
        let c = parse_off(b"OFF\n3\n1\n0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255 0 0\n", "c").unwrap();
        assert_eq!(a, c);
    }

    #[test]
    fn triangulates_polygons() {
        let m = parse_off(b"OFF 4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", "q").unwrap();
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn truncated() {
        assert!(
            matches!(kind("OFF\n3 1 0\n0 0 0\n1 0 0\n"), (Some(4), K::Truncated(m)) if m.contains("expected 3 vertices, found 2"))
        );
        assert!(
            matches!(kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n"), (Some(5), K::Truncated(m)) if m.contains("expected 1 faces, found 0"))
        );
        assert!(matches!(kind(""), (None, K::Truncated(_))));
        assert!(matches!(kind("OFF\n3 1\n"), (Some(1), K::Truncated(_))));
    }

    #[test]
    fn count_mismatch() {
        assert!(
            matches!(kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n"), (Some(6), K::CountMismatch(m)) if m.contains("declares 4 vertices but lists 3"))
        );
        assert!(matches!(kind("OFF\n3 1 0\n0 0\n1 0 0\n0 1 0\n3 0 1 2\n"), (Some(3), K::CountMismatch(_))));
        assert!(
            matches!(kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n"), (Some(7), K::CountMismatch(m)) if m.contains("data after"))
        );
    }

    #[test]
    fn index_out_of_range() {
        assert_eq!(
            kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n"),
            (Some(6), K::IndexOutOfRange { index: 3, vertex_count: 3 })
        );
        assert_eq!(
            kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n"),
            (Some(6), K::IndexOutOfRange { index: -1, vertex_count: 3 })
        );
    }

    #[test]
    fn non_finite() {
        for bad in ["nan", "inf", "-inf", "NaN", "1e999"] {
            let s = format!("OFF\n3 1 0\n0 0 0\n1 {bad} 0\n0 1 0\n3 0 1 2\n");
            assert!(matches!(kind(&s), (Some(4), K::NonFinite(_))), "{bad}");
        }
        assert!(matches!(kind("OFF\n3 1 0\n0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n"), (Some(4), K::BadNumber(_))));
    }

    #[test]
    fn small_faces() {
        assert_eq!(kind("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n"), (Some(6), K::FaceTooSmall(2)));
    }

    #[test]
    fn bad_header() {
        assert!(matches!(kind("PLY\n3 1 0\n"), (Some(1), K::BadHeader(_))));
        assert!(matches!(kind("OFF\n-3 1 0\n"), (Some(2), K::BadHeader(_))));
    }

    #[test]
    fn huge_declared_counts_fail_fast() {
        // 10 bytes claiming 2^31 vertices: must fail without allocating.
        let t = std::time::Instant::now();
        let (_, k) = kind("OFF 2147483648 1 0\n");
        assert!(matches!(k, K::Truncated(_)));
        let (_, k) = kind("OFF\n3 4294967295 0\n0 0 0\n1 0 0\n0 1 0\n");
        assert!(matches!(k, K::Truncated(_)));
        assert!(t.elapsed().as_secs_f64() < 1.0);
    }

    #[test]
    fn write_read_round_trip() {
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::new(1.0, -0.0, 0.5), DVec3::new(0.25, 1.0, -2.0)], vec![[0, 1, 2]]);
        let mut buf = Vec::new();
        write_off(&m, &mut buf).unwrap();
        assert_eq!(parse_off(&buf, "rt").unwrap(), m);
    }
}
