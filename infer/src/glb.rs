//! Binary glTF 2.0 (`.glb`) of a predicted mesh with its vertex normals:
//! one buffer (positions, normals, u32 indices), one mesh, one node, in the
//! front camera's frame (glTF's axes are ours: y up, the viewer on +z). The
//! JSON is `gltf-json`'s and the container `gltf`'s; only the byte layout
//! of the buffer is ours.

use glam::DVec3;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use rdsr_formats::Mesh;
use std::borrow::Cow;
use std::collections::BTreeMap;

/// The `.glb` bytes of `mesh` with `normals` (one per vertex).
pub fn encode_glb(mesh: &Mesh, normals: &[DVec3]) -> Result<Vec<u8>, String> {
    let n = mesh.positions.len();
    if normals.len() != n {
        return Err(format!("{} normals for {n} vertices", normals.len()));
    }
    let mut bin = Vec::with_capacity(n * 24 + mesh.faces.len() * 12);
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    for p in &mesh.positions {
        let v = [p.x as f32, p.y as f32, p.z as f32];
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
            bin.extend_from_slice(&v[k].to_le_bytes());
        }
    }
    for q in normals {
        for v in [q.x as f32, q.y as f32, q.z as f32] {
            bin.extend_from_slice(&v.to_le_bytes());
        }
    }
    for f in &mesh.faces {
        for &i in f {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let mut root = json::Root::default();
    let buffer = root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let mut view = |offset: usize, length: usize, target| {
        root.push(json::buffer::View {
            buffer,
            byte_length: USize64::from(length),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            target: Some(Valid(target)),
            extensions: None,
            extras: Default::default(),
        })
    };
    let vertex_bytes = n * 12;
    let views = [
        view(0, vertex_bytes, json::buffer::Target::ArrayBuffer),
        view(vertex_bytes, vertex_bytes, json::buffer::Target::ArrayBuffer),
        view(2 * vertex_bytes, mesh.faces.len() * 12, json::buffer::Target::ElementArrayBuffer),
    ];
    let mut accessor = |view, count: usize, component, type_, bounds: Option<([f32; 3], [f32; 3])>| {
        root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min: bounds.map(|(l, _)| json::Value::from(l.to_vec())),
            max: bounds.map(|(_, h)| json::Value::from(h.to_vec())),
            normalized: false,
            sparse: None,
        })
    };
    use json::accessor::{ComponentType, Type};
    let position = accessor(views[0], n, ComponentType::F32, Type::Vec3, Some((lo, hi)));
    let normal = accessor(views[1], n, ComponentType::F32, Type::Vec3, None);
    let indices = accessor(views[2], mesh.faces.len() * 3, ComponentType::U32, Type::Scalar, None);
    let attributes = BTreeMap::from([
        (Valid(json::mesh::Semantic::Positions), position),
        (Valid(json::mesh::Semantic::Normals), normal),
    ]);
    let primitive = json::mesh::Primitive {
        attributes,
        extensions: None,
        extras: Default::default(),
        indices: Some(indices),
        material: None,
        mode: Valid(json::mesh::Mode::Triangles),
        targets: None,
    };
    let mesh_index = root.push(json::Mesh {
        extensions: None,
        extras: Default::default(),
        primitives: vec![primitive],
        weights: None,
    });
    let node = root.push(json::Node { mesh: Some(mesh_index), ..Default::default() });
    root.push(json::Scene { extensions: None, extras: Default::default(), nodes: vec![node] });
    root.scene = Some(json::Index::new(0));
    root.asset.generator = Some(format!("rdsr-infer {}", env!("CARGO_PKG_VERSION")));
    let text = json::serialize::to_vec(&root).map_err(|e| e.to_string())?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(text),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tetrahedron read back by `gltf`'s own reader: the same positions,
    /// normals and indices.
    #[test]
    fn reads_back_with_the_gltf_crate() {
        let positions = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z];
        let faces = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        let normals: Vec<DVec3> = positions.iter().map(|p| (*p - DVec3::splat(0.25)).normalize()).collect();
        let mesh = Mesh::new(positions.clone(), faces.clone());
        let bytes = encode_glb(&mesh, &normals).unwrap();
        let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
        assert_eq!(glb.header.length as usize, bytes.len());
        let doc = gltf::Gltf::from_slice(&bytes).unwrap();
        let bin = glb.bin.unwrap();
        let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
        let reader = prim.reader(|_| Some(&bin));
        let read_p: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
        let read_n: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
        let read_i: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
        assert_eq!(read_p, positions.iter().map(|p| p.as_vec3().to_array()).collect::<Vec<_>>());
        assert_eq!(read_n, normals.iter().map(|p| p.as_vec3().to_array()).collect::<Vec<_>>());
        assert_eq!(read_i, faces.iter().flatten().copied().collect::<Vec<_>>());
        assert!(encode_glb(&mesh, &normals[..3]).is_err());
    }
}
