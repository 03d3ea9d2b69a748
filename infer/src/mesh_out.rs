//! Writing a predicted mesh with its vertex normals: OBJ (`v`, `vn`,
//! `f a//a b//b c//c`) or binary PLY (formats' writer), atomically.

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
}

impl MeshFormat {
    pub fn extension(self) -> &'static str {
        match self {
            MeshFormat::Obj => "obj",
            MeshFormat::Ply => "ply",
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

/// Writes `mesh` with `normals` to `path` in `format`, atomically.
pub fn write_mesh(path: &Path, mesh: &Mesh, normals: &[DVec3], format: MeshFormat) -> std::io::Result<()> {
    write_atomic_with(path, |f| match format {
        MeshFormat::Obj => write_obj_with_normals(mesh, normals, f),
        MeshFormat::Ply => rdsr_formats::ply::write_ply(mesh, Some(normals), &[], f),
    })
}
