//! PLY reading (ASCII, binary little and big endian) and binary
//! little-endian writing through `ply-rs-bw`, the maintained fork of ply-rs.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use crate::polygon::PolygonMesh;
use glam::DVec3;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult, PropertyDef, PropertyType,
    ScalarType,
};
use ply_rs_bw::writer::Writer;
use std::io::Write;

#[derive(Default)]
struct Vertex {
    p: [f64; 3],
    seen: [bool; 3],
}

fn scalar(p: &Property) -> Option<f64> {
    Some(match *p {
        Property::Char(v) => v as f64,
        Property::UChar(v) => v as f64,
        Property::Short(v) => v as f64,
        Property::UShort(v) => v as f64,
        Property::Int(v) => v as f64,
        Property::UInt(v) => v as f64,
        Property::Float(v) => v as f64,
        Property::Double(v) => v,
        _ => return None,
    })
}

fn index_list(p: Property) -> Option<Vec<i64>> {
    Some(match p {
        Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
        Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
        Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
        Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
        _ => return None,
    })
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        match scalar(&p) {
            Some(v) => {
                self.p[k] = v;
                self.seen[k] = true;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

#[derive(Default)]
struct Face {
    indices: Option<Vec<i64>>,
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Self::default()
    }
    fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
        if name != "vertex_indices" && name != "vertex_index" {
            return PropertyAccessResult::Ignored;
        }
        match index_list(p) {
            Some(v) => {
                self.indices = Some(v);
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::UnsupportedType,
        }
    }
}

/// An element we do not use (edges, materials): parsed and dropped.
struct Skip;
impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

fn ply_error(name: &str, e: ply_rs_bw::parser::ParseError) -> MeshError {
    use std::io::ErrorKind as E;
    let msg = e.to_string();
    let kind = match e.kind() {
        E::UnexpectedEof => K::Truncated(msg),
        _ => K::Format(format!("PLY: {msg}")),
    };
    MeshError::new(name, e.line(), kind)
}

/// ply-rs-bw keys an element's properties by name, so a repeated name would
/// be read with the wrong record size and silently misparsed: refuse it.
fn check_unique_properties(bytes: &[u8], name: &str) -> Result<(), MeshError> {
    let head = &bytes[..bytes.len().min(1 << 16)];
    let text = String::from_utf8_lossy(head);
    let mut element = String::new();
    let mut seen: Vec<String> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.first().copied() {
            Some("end_header") => break,
            Some("element") => {
                element = t.get(1).unwrap_or(&"").to_string();
                seen.clear();
            }
            Some("property") => {
                let prop = t.last().unwrap_or(&"").to_string();
                if seen.contains(&prop) {
                    return Err(MeshError::new(
                        name,
                        Some(i + 1),
                        K::BadHeader(format!("element '{element}' declares property '{prop}' twice")),
                    ));
                }
                seen.push(prop);
            }
            _ => {}
        }
    }
    Ok(())
}

/// Parses a PLY file into polygons, validating counts, indices and coordinates.
pub fn parse_ply_polygons(bytes: &[u8], name: &str) -> Result<PolygonMesh, MeshError> {
    let err = |kind| MeshError::new(name, None, kind);
    let mut reader = Reader::new(std::io::Cursor::new(bytes));
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| ply_error(name, e))?;
    check_unique_properties(bytes, name)?;
    // Declared counts are checked against the bytes left before any
    // allocation: a vertex takes at least 3 bytes (binary) and a face at least 4.
    let payload_len = bytes.len();
    let mut positions = Vec::new();
    let mut polygons = Vec::new();
    let mut have_vertex = false;
    let mut have_face = false;
    for (ename, def) in &header.elements {
        let min_size = if header.encoding == Encoding::Ascii { 2 } else { 1 };
        if def.count.saturating_mul(min_size) > payload_len {
            return Err(err(K::Truncated(format!(
                "header declares {} '{}' elements but the file has only {} bytes",
                def.count, ename, payload_len
            ))));
        }
        match ename.as_str() {
            "vertex" => {
                have_vertex = true;
                let vs = Parser::<Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| ply_error(name, e))?;
                positions.reserve(vs.len());
                for (i, v) in vs.iter().enumerate() {
                    if v.seen != [true; 3] {
                        return Err(err(K::CountMismatch(format!("vertex {i} lacks an x, y or z property"))));
                    }
                    if v.p.iter().any(|c| !c.is_finite()) {
                        return Err(err(K::NonFinite(format!("vertex {i} = {:?}", v.p))));
                    }
                    positions.push(DVec3::from_array(v.p));
                }
            }
            "face" => {
                have_face = true;
                let fs = Parser::<Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| ply_error(name, e))?;
                polygons.reserve(fs.len());
                for (i, f) in fs.into_iter().enumerate() {
                    let idx = f
                        .indices
                        .ok_or_else(|| err(K::CountMismatch(format!("face {i} has no vertex_indices list"))))?;
                    polygons.push((i, idx));
                }
            }
            _ => {
                Parser::<Skip>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(|e| ply_error(name, e))?;
            }
        }
    }
    if !have_vertex {
        return Err(err(K::BadHeader("no 'vertex' element".into())));
    }
    if !have_face {
        return Err(err(K::BadHeader("no 'face' element".into())));
    }
    let nv = positions.len();
    let mut out = Vec::with_capacity(polygons.len());
    for (_i, idx) in polygons {
        if idx.len() < 3 {
            return Err(err(K::FaceTooSmall(idx.len())));
        }
        let mut poly = Vec::with_capacity(idx.len());
        for &k in &idx {
            if k < 0 || k as u64 >= nv as u64 {
                return Err(err(K::IndexOutOfRange { index: k, vertex_count: nv }));
            }
            poly.push(k as u32);
        }
        out.push(poly);
    }
    Ok(PolygonMesh { positions, polygons: out })
}

/// Parses a PLY file into a triangle mesh.
pub fn parse_ply(bytes: &[u8], name: &str) -> Result<Mesh, MeshError> {
    Ok(parse_ply_polygons(bytes, name)?.triangulate())
}

struct OutVertex {
    p: [f32; 3],
    n: Option<[f32; 3]>,
}
impl PropertyAccess for OutVertex {
    fn new() -> Self {
        OutVertex { p: [0.0; 3], n: None }
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        match name {
            "x" => Some(self.p[0]),
            "y" => Some(self.p[1]),
            "z" => Some(self.p[2]),
            "nx" => self.n.map(|n| n[0]),
            "ny" => self.n.map(|n| n[1]),
            "nz" => self.n.map(|n| n[2]),
            _ => None,
        }
    }
}

struct OutFace([i32; 3]);
impl PropertyAccess for OutFace {
    fn new() -> Self {
        OutFace([0; 3])
    }
    fn get_list_int(&self, name: &str) -> Option<&[i32]> {
        (name == "vertex_indices").then_some(&self.0[..])
    }
}

/// Writes binary little-endian PLY: `float x y z` (and `float nx ny nz`
/// when `normals` is given) per vertex, `list uchar int vertex_indices` per face.
/// Coordinates are stored in single precision. The header carries `comments`.
pub fn write_ply<W: Write>(
    mesh: &Mesh,
    normals: Option<&[DVec3]>,
    comments: &[String],
    out: &mut W,
) -> std::io::Result<()> {
    let io_err = |e: std::io::Error| e;
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments = comments.to_vec();
    let mut vdef = ElementDef::new("vertex".to_string());
    let mut names = vec!["x", "y", "z"];
    if normals.is_some() {
        names.extend(["nx", "ny", "nz"]);
    }
    for n in names {
        vdef.properties.add(PropertyDef::new(n.to_string(), PropertyType::Scalar(ScalarType::Float)));
    }
    vdef.count = mesh.positions.len();
    header.elements.add(vdef);
    let mut fdef = ElementDef::new("face".to_string());
    fdef.properties
        .add(PropertyDef::new("vertex_indices".to_string(), PropertyType::List(ScalarType::UChar, ScalarType::Int)));
    fdef.count = mesh.faces.len();
    header.elements.add(fdef);

    let mut w = std::io::BufWriter::new(out);
    let vw = Writer::<OutVertex>::new();
    vw.write_header(&mut w, &header).map_err(io_err)?;
    let verts: Vec<OutVertex> = mesh
        .positions
        .iter()
        .enumerate()
        .map(|(i, p)| OutVertex { p: p.as_vec3().to_array(), n: normals.map(|n| n[i].as_vec3().to_array()) })
        .collect();
    vw.write_payload_of_element(&mut w, &verts, &header.elements["vertex"], &header).map_err(io_err)?;
    let faces: Vec<OutFace> = mesh.faces.iter().map(|f| OutFace([f[0] as i32, f[1] as i32, f[2] as i32])).collect();
    Writer::<OutFace>::new()
        .write_payload_of_element(&mut w, &faces, &header.elements["face"], &header)
        .map_err(io_err)?;
    w.flush()
}

/// Reads the per-vertex normals (`nx ny nz`) of a PLY file, if it has them.
pub fn read_ply_normals(bytes: &[u8], name: &str) -> Result<Option<Vec<DVec3>>, MeshError> {
    #[derive(Default)]
    struct N {
        n: [f64; 3],
        seen: u8,
    }
    impl PropertyAccess for N {
        fn new() -> Self {
            Self::default()
        }
        fn set_property(&mut self, name: &str, p: Property) -> PropertyAccessResult {
            let k = match name {
                "nx" => 0,
                "ny" => 1,
                "nz" => 2,
                _ => return PropertyAccessResult::Ignored,
            };
            self.n[k] = scalar(&p).unwrap_or(f64::NAN);
            self.seen |= 1 << k;
            PropertyAccessResult::Set
        }
    }
    let mut reader = Reader::new(std::io::Cursor::new(bytes));
    let header = Parser::<Skip>::new().read_header(&mut reader).map_err(|e| ply_error(name, e))?;
    let Some(def) = header.elements.get("vertex") else {
        return Ok(None);
    };
    if !def.properties.contains_key("nx") {
        return Ok(None);
    }
    if def.count > bytes.len() {
        return Err(MeshError::new(name, None, K::Truncated("vertex count exceeds file size".into())));
    }
    let ns = Parser::<N>::new().read_payload_for_element(&mut reader, def, &header).map_err(|e| ply_error(name, e))?;
    Ok(Some(ns.into_iter().map(|n| DVec3::from_array(n.n)).collect()))
}

#[cfg(test)]
mod tests {
    use super::*;

    const ASCII: &str = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty double y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";

    fn kind(s: &[u8]) -> K {
        let e = parse_ply(s, "t.ply").unwrap_err();
        assert_eq!(e.file, "t.ply");
        e.kind
    }

    #[test]
    fn reads_ascii_with_quads() {
        let m = parse_ply(ASCII.as_bytes(), "a").unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.faces, vec![[0, 1, 2], [0, 2, 3]]);
    }

    #[test]
    fn binary_round_trip_with_normals() {
        let m = parse_ply(ASCII.as_bytes(), "a").unwrap();
        let n = m.vertex_normals();
        let mut buf = Vec::new();
        write_ply(&m, Some(&n), &["hello".into()], &mut buf).unwrap();
        let back = parse_ply(&buf, "b").unwrap();
        assert_eq!(back, m);
        let nb = read_ply_normals(&buf, "b").unwrap().unwrap();
        assert_eq!(nb, n);
        // Without normals
        let mut buf2 = Vec::new();
        write_ply(&m, None, &[], &mut buf2).unwrap();
        assert_eq!(parse_ply(&buf2, "c").unwrap(), m);
        assert!(read_ply_normals(&buf2, "c").unwrap().is_none());
    }

    #[test]
    fn truncated_binary() {
        let m = parse_ply(ASCII.as_bytes(), "a").unwrap();
        let mut buf = Vec::new();
        write_ply(&m, None, &[], &mut buf).unwrap();
        assert!(matches!(kind(&buf[..buf.len() - 3]), K::Truncated(_)));
    }

    #[test]
    fn truncated_ascii_and_bad_index_and_nan_and_small_face() {
        assert!(matches!(kind(ASCII[..ASCII.len() - 10].as_bytes()), K::Truncated(_)));
        let s = ASCII.replace("4 0 1 2 3", "4 0 1 2 7");
        assert_eq!(kind(s.as_bytes()), K::IndexOutOfRange { index: 7, vertex_count: 4 });
        let s = ASCII.replace("1 1 0\n", "1 nan 0\n");
        assert!(matches!(kind(s.as_bytes()), K::NonFinite(_) | K::Format(_)));
        let s = ASCII.replace("4 0 1 2 3", "2 0 1");
        assert_eq!(kind(s.as_bytes()), K::FaceTooSmall(2));
    }

    #[test]
    fn huge_declared_count_fails_fast() {
        let s = "ply\nformat binary_little_endian 1.0\nelement vertex 2147483648\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
        assert!(matches!(kind(s.as_bytes()), K::Truncated(_)));
    }

    #[test]
    fn missing_face_element() {
        let s = "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n";
        assert!(matches!(kind(s.as_bytes()), K::BadHeader(_)));
    }
}
