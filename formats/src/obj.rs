//! Wavefront OBJ reading through `tobj` (positions and faces only) and a
//! plain OBJ writer.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;
use std::io::Write;

/// Parses OBJ text: positions and faces only. Faces go through `tobj`
/// (`triangulate` alone, no `single_index`, so vt/vn do not duplicate
/// positions). A first pass of our own checks what tobj reports only
/// vaguely or not at all, with the line: coordinates (NaN, inf, not a
/// number), faces with fewer than 3 vertices, face indices out of range; it
/// also keeps the file's vertex list as it is (tobj renumbers per group in
/// order of use and drops unused vertices, which would hide them from
/// cleaning) and drops `l`/`p` statements, which tobj would read as faces.
/// tobj's positions are mapped back to file indices by their exact f32 bits.
pub fn parse_obj(bytes: &[u8], name: &str) -> Result<Mesh, MeshError> {
    let err = |line: Option<usize>, kind| MeshError::new(name, line, kind);
    let text = String::from_utf8_lossy(bytes);
    let total_v = text.lines().filter(|l| l.split_whitespace().next() == Some("v")).count();
    let mut positions = Vec::with_capacity(total_v);
    let mut first_index: HashMap<[u32; 3], u32> = HashMap::with_capacity(total_v);
    let mut kept = String::with_capacity(text.len());
    for (i, line) in text.lines().enumerate() {
        let l = Some(i + 1);
        let content = line.split('#').next().unwrap_or("");
        let mut it = content.split_whitespace();
        match it.next() {
            Some("v") => {
                let mut p = [0f32; 3];
                for (k, c) in p.iter_mut().enumerate() {
                    let t = it.next().ok_or_else(|| {
                        err(l, K::CountMismatch(format!("vertex {} has {k} coordinates, expected 3", positions.len())))
                    })?;
                    *c = t.parse::<f32>().map_err(|_| {
                        err(
                            l,
                            K::BadNumber(format!(
                                "vertex {} coordinate '{}'",
                                positions.len(),
                                crate::off::truncate(t)
                            )),
                        )
                    })?;
                    if !c.is_finite() {
                        return Err(err(l, K::NonFinite(format!("vertex {} coordinate '{t}'", positions.len()))));
                    }
                }
                first_index.entry(p.map(f32::to_bits)).or_insert(positions.len() as u32);
                positions.push(DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
            }
            Some("f") => {
                let mut n = 0;
                for t in it {
                    n += 1;
                    let v = t.split('/').next().unwrap_or("");
                    let idx: i64 = v
                        .parse()
                        .map_err(|_| err(l, K::BadNumber(format!("face index '{}'", crate::off::truncate(t)))))?;
                    let ok = if idx > 0 {
                        idx as usize <= total_v
                    } else {
                        idx < 0 && idx.unsigned_abs() as usize <= positions.len()
                    };
                    if !ok {
                        return Err(err(l, K::IndexOutOfRange { index: idx, vertex_count: total_v }));
                    }
                }
                if n < 3 {
                    return Err(err(l, K::FaceTooSmall(n)));
                }
            }
            Some("l") | Some("p") => continue, // polylines and points are not surface
            _ => {}
        }
        kept.push_str(content);
        kept.push('\n');
    }
    let opts = tobj::LoadOptions { triangulate: true, single_index: false, ..Default::default() };
    let mut reader = std::io::BufReader::new(kept.as_bytes());
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_| Ok(Default::default()))
        .map_err(|e| err(None, K::Format(format!("OBJ: {e}"))))?;
    let mut faces = Vec::new();
    for model in &models {
        let m = &model.mesh;
        let local: Vec<u32> = m
            .positions
            .chunks_exact(3)
            .map(|p| {
                let key = [p[0].to_bits(), p[1].to_bits(), p[2].to_bits()];
                first_index
                    .get(&key)
                    .copied()
                    .ok_or_else(|| err(None, K::Format("OBJ: tobj returned an unknown position".into())))
            })
            .collect::<Result<_, _>>()?;
        for t in m.indices.chunks(3) {
            if t.len() < 3 {
                return Err(err(None, K::FaceTooSmall(t.len())));
            }
            let mut f = [0u32; 3];
            for k in 0..3 {
                f[k] = *local
                    .get(t[k] as usize)
                    .ok_or_else(|| err(None, K::IndexOutOfRange { index: t[k] as i64, vertex_count: local.len() }))?;
            }
            faces.push(f);
        }
    }
    Ok(Mesh { positions, faces })
}

/// Writes `v x y z` and `f a b c` lines (1-based), nothing else.
pub fn write_obj<W: Write>(mesh: &Mesh, out: &mut W) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(out);
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p.x as f32, p.y as f32, p.z as f32)?;
    }
    for f in &mesh.faces {
        writeln!(w, "f {} {} {}", f[0] + 1, f[1] + 1, f[2] + 1)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_with_vt_vn_without_duplication() {
        let s =
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/1/1\nf 1/2/1 3/1/1 4/2/1\n";
        let m = parse_obj(s.as_bytes(), "a.obj").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces.len(), 2);
    }

    #[test]
    fn groups_are_welded() {
        let s = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nf 1 3 4\n";
        let m = parse_obj(s.as_bytes(), "a.obj").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces.len(), 2);
    }

    #[test]
    fn errors() {
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nf 1 2\n", "b.obj").unwrap_err();
        assert_eq!((e.line, e.kind), (Some(3), K::FaceTooSmall(2)));
        let e = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "b.obj").unwrap_err();
        assert!(matches!(e.kind, K::Format(_) | K::IndexOutOfRange { .. }), "{e}");
        let e = parse_obj(b"v 0 nan 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "b.obj").unwrap_err();
        assert!(matches!(e.kind, K::NonFinite(_)), "{e}");
    }

    #[test]
    fn round_trip() {
        let m = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]]);
        let mut buf = Vec::new();
        write_obj(&m, &mut buf).unwrap();
        assert_eq!(parse_obj(&buf, "r").unwrap(), m);
    }
}
