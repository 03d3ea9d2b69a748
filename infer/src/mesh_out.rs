//! Writing a predicted mesh with its vertex normals: OBJ (`v`, `vn`,
//! `f a//a b//b c//c`), binary PLY (formats' writer) or binary glTF
//! ([`crate::glb`]), atomically.

use glam::DVec3;
use rdsr_formats::atomic::write_atomic_with;
use rdsr_formats::Mesh;
use std::io::Write;
use std::path::Path;

/// Output mesh formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MeshFormat {
    Obj,
    Ply,
    /// Binary glTF 2.0 (for web viewers).
    Glb,
}

impl MeshFormat {
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
            MeshFormat::Glb => "glb",
        }
    }

    /// The media type of the format (`rdsr-infer serve`'s answers).
    pub fn media_type(self) -> &'static str {
        match self {
            MeshFormat::Obj => "model/obj",
            MeshFormat::Ply => "application/x-ply",
            MeshFormat::Glb => "model/gltf-binary",
        }
    }
}

/// OBJ text with positions, normals and faces (1-based, each corner's normal index = its vertex's).
pub fn write_obj_with_normals<W: Write>(mesh: &Mesh, normals: &[DVec3], out: &mut W) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::new(out);
    writeln!(w, "# rdsr-infer: front camera frame (x right, y up, z towards the viewer, eye at (0, 0, 3))")?;
    for p in &mesh.positions {
        writeln!(w, "v {} {} {}", p.x as f32, p.y as f32, p.z as f32)?;
    }
    for n in normals {
        writeln!(w, "vn {} {} {}", n.x as f32, n.y as f32, n.z as f32)?;
    }
    for f in &mesh.faces {
        let [a, b, c] = f.map(|v| v + 1);
        writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    w.flush()
}

/// Writes `mesh` with `normals` to `out` in `format`.
pub fn encode_mesh<W: Write>(mesh: &Mesh, normals: &[DVec3], format: MeshFormat, out: &mut W) -> std::io::Result<()> {
    match format {
        MeshFormat::Obj => write_obj_with_normals(mesh, normals, out),
        MeshFormat::Ply => rdsr_formats::ply::write_ply(mesh, Some(normals), &[], out),
        MeshFormat::Glb => out.write_all(&crate::glb::encode_glb(mesh, normals).map_err(std::io::Error::other)?),
    }
}

/// Writes `mesh` with `normals` to `path` in `format`, atomically.
pub fn write_mesh(path: &Path, mesh: &Mesh, normals: &[DVec3], format: MeshFormat) -> std::io::Result<()> {
    write_atomic_with(path, |f| encode_mesh(mesh, normals, format, f))
}
