//! Wavefront OBJ reading through `tobj` (positions and faces only) and a
//! plain OBJ writer.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use glam::DVec3;
use std::collections::HashMap;
use std::io::Write;

/// Parses OBJ text. `triangulate` alone (no `single_index`), so vt/vn do not
/// duplicate positions. tobj splits the file into one model per `o`/`g`
/// group, each with its own vertex list: the models are concatenated and
/// bit-identical positions welded, which restores the sharing across group
/// boundaries of the original index space.
pub fn parse_obj(bytes: &[u8], name: &str) -> Result<Mesh, MeshError> {
    let err = |kind| MeshError::new(name, None, kind);
    // tobj reports faces with fewer than 3 vertices only through its
    // triangulation; check the face statements first for a precise error.
    let text = String::from_utf8_lossy(bytes);
    for (i, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        if it.next() == Some("f") {
            let n = it.take_while(|t| !t.starts_with('#')).count();
            if n < 3 {
                return Err(MeshError::new(name, Some(i + 1), K::FaceTooSmall(n)));
            }
        }
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ..Default::default()
    };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _) = tobj::load_obj_buf(&mut reader, &opts, |_| Ok(Default::default()))
        .map_err(|e| err(K::Format(format!("OBJ: {e}"))))?;
    let mut positions = Vec::new();
    let mut faces = Vec::new();
    let mut weld: HashMap<[u64; 3], u32> = HashMap::new();
    for model in &models {
        let m = &model.mesh;
        let mut local = Vec::with_capacity(m.positions.len() / 3);
        for p in m.positions.chunks_exact(3) {
            let v = DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64);
            if !v.is_finite() {
                return Err(err(K::NonFinite(format!(
                    "vertex {} = {:?}",
                    positions.len(),
                    p
                ))));
            }
            let key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
            let id = if models.len() > 1 {
                *weld.entry(key).or_insert_with(|| {
                    positions.push(v);
                    (positions.len() - 1) as u32
                })
            } else {
                positions.push(v);
                (positions.len() - 1) as u32
            };
            local.push(id);
        }
        for t in m.indices.chunks(3) {
            if t.len() < 3 {
                return Err(err(K::FaceTooSmall(t.len())));
            }
            let mut f = [0u32; 3];
            for k in 0..3 {
                f[k] = *local.get(t[k] as usize).ok_or_else(|| {
                    err(K::IndexOutOfRange {
                        index: t[k] as i64,
                        vertex_count: local.len(),
                    })
                })?;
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
        let s = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/1/1\nf 1/2/1 3/1/1 4/2/1\n";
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
        assert!(
            matches!(e.kind, K::Format(_) | K::IndexOutOfRange { .. }),
            "{e}"
        );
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
