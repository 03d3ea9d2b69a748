//! `rdsr-train terms`: the mesh regularisers (Eq. 12-14,
//! [`crate::losses::regular`]) of a mesh file with the template's topology,
//! which the Python oracle (`tests/oracle/test_regularizers.py`) recomputes.

use crate::host::positions_tensor;
use crate::losses::regular::{edge_length2, laplacian_l1, normal_consistency};
use crate::template::Template;
use anyhow::{anyhow, bail, Result};
use burn::tensor::{Device, Tensor};
use serde::Serialize;
use std::path::Path;

/// The three terms of one mesh, with the counts they average over.
#[derive(Debug, Clone, Serialize)]
pub struct TermsReport {
    pub vertices: usize,
    pub faces: usize,
    pub edges: usize,
    pub face_pairs: usize,
    pub laplacian_l1: f64,
    pub edge_length2: f64,
    pub normal_consistency: f64,
}

/// Eq. 12-14 of a mesh file that has the template's topology (the
/// template of `level` and `radius`: same vertex count, exactly its faces).
pub fn terms_of_file(path: &Path, level: u32, radius: f64) -> Result<TermsReport> {
    let mesh = rdsr_formats::io::read_mesh(path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let t = Template::icosphere(level, radius);
    if mesh.positions.len() != t.vertex_count() || mesh.faces != t.faces {
        bail!(
            "{}: not the level-{level} template's topology ({} vertices and {} faces; the template has {} and {}, \
             and the faces must be the template's, in order)",
            path.display(),
            mesh.positions.len(),
            mesh.faces.len(),
            t.vertex_count(),
            t.faces.len()
        );
    }
    let device = Device::flex();
    let topo = t.topology(&device);
    let v = positions_tensor(&mesh.positions, &device);
    let val = |x: Tensor<1>| x.into_scalar::<f32>() as f64;
    Ok(TermsReport {
        vertices: t.vertex_count(),
        faces: t.faces.len(),
        edges: t.edges.len(),
        face_pairs: t.face_pairs.len(),
        laplacian_l1: val(laplacian_l1(&topo, v.clone())),
        edge_length2: val(edge_length2(&topo, v.clone())),
        normal_consistency: val(normal_consistency(&topo, v)),
    })
}
