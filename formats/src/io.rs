//! Reading any supported mesh file by extension, and writing levels.

use crate::error::{MeshError, MeshErrorKind as K};
use crate::mesh::Mesh;
use std::path::Path;

/// Mesh file formats we read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    Off,
    Obj,
    Ply,
}

impl MeshFormat {
    /// The format for a file name's extension (case-insensitive).
    pub fn from_name(name: &str) -> Option<Self> {
        let ext = Path::new(name).extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "off" => Some(Self::Off),
            "obj" => Some(Self::Obj),
            "ply" => Some(Self::Ply),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Off => "off",
            Self::Obj => "obj",
            Self::Ply => "ply",
        }
    }
}

/// Parses mesh bytes; `name` is used for the format (its extension) and
/// in error messages. No cleaning is done here (see [`crate::clean`]).
pub fn parse_mesh(bytes: &[u8], name: &str) -> Result<Mesh, MeshError> {
    match MeshFormat::from_name(name) {
        Some(MeshFormat::Off) => crate::off::parse_off(bytes, name),
        Some(MeshFormat::Obj) => crate::obj::parse_obj(bytes, name),
        Some(MeshFormat::Ply) => crate::ply::parse_ply(bytes, name),
        None => Err(MeshError::new(name, None, K::UnknownFormat("expected a .off, .obj or .ply file".into()))),
    }
}

/// Reads and parses a mesh file.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshError> {
    let name = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| MeshError::new(&name, None, K::Io(e.to_string())))?;
    parse_mesh(&bytes, &name)
}

/// Writes a mesh by extension (`.ply` binary with vertex normals, `.obj`, `.off`), atomically.
pub fn write_mesh(path: &Path, mesh: &Mesh) -> std::io::Result<()> {
    let name = path.display().to_string();
    crate::atomic::write_atomic_with(path, |f| match MeshFormat::from_name(&name) {
        Some(MeshFormat::Ply) => crate::ply::write_ply(mesh, Some(&mesh.vertex_normals()), &[], f),
        Some(MeshFormat::Obj) => crate::obj::write_obj(mesh, f),
        Some(MeshFormat::Off) => crate::off::write_off(mesh, f),
        None => Err(std::io::Error::other(format!("{name}: unknown mesh extension"))),
    })
}
