//! Bilateral normal filtering for mesh denoising (Zheng, Fu, Au, Tai 2011,
//! "Bilateral Normal Filtering for Mesh Denoising", the local iterative
//! scheme of section 4): the face normals are filtered, then the vertices
//! are moved to fit the filtered normals.
//!
//! Normal step (Eq. 5), `normal_iterations` times, with centroids c and
//! areas A of the input mesh:
//!   n_i <- normalise( sum_{j in N(i)} A_j W_s(|c_i - c_j|) W_r(|n_i - n_j|) n_j ),
//! W_s, W_r Gaussians with sigma_s, sigma_r; N(i) = faces sharing a vertex
//! with face i, face i included.
//! Vertex step (Eq. 9 / Sun et al. 2007), `vertex_iterations` times:
//!   x_v <- x_v + 1/|F_v| sum_{f in F_v} n_f (n_f . (c_f - x_v)),
//! with the centroids c_f of the current positions.

use crate::config::BilateralParams;
use glam::DVec3;
use rayon::prelude::*;
use rdsr_formats::Mesh;
use std::collections::HashMap;

/// Faces around each vertex, in compressed rows.
pub struct VertexFaces {
    pub offsets: Vec<u32>,
    pub faces: Vec<u32>,
}

impl VertexFaces {
    pub fn new(mesh: &Mesh) -> Self {
        let mut counts = vec![0u32; mesh.positions.len() + 1];
        for f in &mesh.faces {
            for &v in f {
                counts[v as usize + 1] += 1;
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut faces = vec![0u32; *counts.last().unwrap() as usize];
        for (fi, f) in mesh.faces.iter().enumerate() {
            for &v in f {
                faces[fill[v as usize] as usize] = fi as u32;
                fill[v as usize] += 1;
            }
        }
        Self { offsets: counts, faces }
    }

    pub fn of(&self, v: usize) -> &[u32] {
        &self.faces[self.offsets[v] as usize..self.offsets[v + 1] as usize]
    }
}

/// Mean distance between the centroids of edge-adjacent faces (the
/// paper's default sigma_s).
fn mean_adjacent_centroid_distance(pairs: &[(u32, u32)], centroids: &[DVec3]) -> f64 {
    let sum: f64 = pairs.iter().map(|&(i, j)| (centroids[i as usize] - centroids[j as usize]).length()).sum();
    if pairs.is_empty() {
        0.0
    } else {
        sum / pairs.len() as f64
    }
}

/// Vertex-ring neighbourhood of every face (sorted, including the face),
/// in compressed rows, with for each entry the index of its unordered face
/// pair so that the symmetric range weight is computed once per pair.
struct Neighbourhoods {
    offsets: Vec<u32>,
    faces: Vec<u32>,
    pair: Vec<u32>,
    /// The (i, j), i <= j, of every pair.
    pairs: Vec<(u32, u32)>,
    /// Row (face i) of every entry.
    row_of: Vec<u32>,
    /// Edge-adjacent face pairs, for sigma_s.
    edge_pairs: Vec<(u32, u32)>,
}

fn face_neighbourhoods(mesh: &Mesh, vf: &VertexFaces) -> Neighbourhoods {
    let nf = mesh.faces.len();
    let mut offsets = Vec::with_capacity(nf + 1);
    let mut faces = Vec::with_capacity(nf * 13);
    offsets.push(0u32);
    let mut scratch = Vec::new();
    for f in &mesh.faces {
        scratch.clear();
        for &v in f {
            scratch.extend_from_slice(vf.of(v as usize));
        }
        scratch.sort_unstable();
        scratch.dedup();
        faces.extend_from_slice(&scratch);
        offsets.push(faces.len() as u32);
    }
    // Pair ids: the entry (i, j) with i <= j creates the pair; (j, i) finds it
    // by binary search in row j's sorted neighbours.
    let mut pair = vec![u32::MAX; faces.len()];
    let mut pairs = Vec::with_capacity(faces.len() / 2 + nf);
    for i in 0..nf {
        for k in offsets[i] as usize..offsets[i + 1] as usize {
            let j = faces[k] as usize;
            if i <= j {
                pair[k] = pairs.len() as u32;
                pairs.push((i as u32, j as u32));
            }
        }
    }
    for i in 0..nf {
        for k in offsets[i] as usize..offsets[i + 1] as usize {
            let j = faces[k] as usize;
            if i > j {
                let row = &faces[offsets[j] as usize..offsets[j + 1] as usize];
                let pos = row.binary_search(&(i as u32)).expect("vertex-ring adjacency is symmetric");
                pair[k] = pair[offsets[j] as usize + pos];
            }
        }
    }
    let row_of = (0..nf).flat_map(|i| std::iter::repeat_n(i as u32, (offsets[i + 1] - offsets[i]) as usize)).collect();
    Neighbourhoods { offsets, faces, pair, pairs, row_of, edge_pairs: edge_adjacent_pairs(mesh) }
}

/// Pairs of faces sharing an edge (each pair once).
fn edge_adjacent_pairs(mesh: &Mesh) -> Vec<(u32, u32)> {
    let mut edge_face: HashMap<(u32, u32), u32> = HashMap::with_capacity(mesh.faces.len() * 2);
    let mut pairs = Vec::with_capacity(mesh.faces.len() * 3 / 2);
    for (fi, f) in mesh.faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            let key = (a.min(b), a.max(b));
            match edge_face.get(&key) {
                Some(&g) => pairs.push((g, fi as u32)),
                None => {
                    edge_face.insert(key, fi as u32);
                }
            }
        }
    }
    pairs
}

/// e^x for x <= 0, to about 1e-16 (1 + |x|) relative (the one-constant
/// reduction x = k ln 2 + r, |r| <= ln2/2, loses about k ulp of r), e^r by
/// its Taylor series to degree 12. Written out because the filter
/// spends most of its time here and libm's `exp` is both slower and not
/// guaranteed bit-identical across platforms; this is.
#[inline]
fn exp_neg(x: f64) -> f64 {
    let x = x.max(-700.0);
    // Round to nearest by the 1.5 * 2^52 trick (|x log2 e| < 2^51): exact and branch-free.
    const SHIFT: f64 = 6755399441055744.0;
    let k = (x * std::f64::consts::LOG2_E + SHIFT) - SHIFT;
    let r = x - k * std::f64::consts::LN_2;
    let mut p = 1.0 / 479001600.0; // 1/12!
    for d in [39916800.0, 3628800.0, 362880.0, 40320.0, 5040.0, 720.0, 120.0, 24.0, 6.0, 2.0, 1.0, 1.0] {
        p = p * r + 1.0 / d;
    }
    p * f64::from_bits(((k as i64 + 1023) as u64) << 52)
}

/// Moves back to `prev` the vertices of every face whose orientation the
/// update `next` reversed (cross products pointing apart), repeating until
/// no face is reversed: the vertex step can fold thin or sliver triangles
/// over, which would ruin normal maps and contours. Returns how many
/// vertex moves were undone.
fn undo_flips(mesh: &Mesh, prev: &[DVec3], next: &mut [DVec3]) -> usize {
    let cross = |p: &[DVec3], f: &[u32; 3]| {
        let (a, b, c) = (p[f[0] as usize], p[f[1] as usize], p[f[2] as usize]);
        (b - a).cross(c - a)
    };
    let mut undone = 0;
    loop {
        let flipped: Vec<usize> = (0..mesh.faces.len())
            .into_par_iter()
            .with_min_len(4096)
            .filter(|&f| {
                let before = cross(prev, &mesh.faces[f]);
                before != DVec3::ZERO && cross(next, &mesh.faces[f]).dot(before) <= 0.0
            })
            .collect();
        let mut changed = false;
        for f in flipped {
            for &v in &mesh.faces[f] {
                if next[v as usize] != prev[v as usize] {
                    next[v as usize] = prev[v as usize];
                    undone += 1;
                    changed = true;
                }
            }
        }
        if !changed {
            return undone;
        }
    }
}

/// A mesh prepared for filtering: its adjacency, face areas and centroid
/// distances, shared by the smoothing levels.
pub struct BilateralFilter<'a> {
    mesh: &'a Mesh,
    vf: VertexFaces,
    nb: Neighbourhoods,
    /// A_j and |c_i - c_j|^2 of every neighbourhood entry, from the input mesh.
    area: Vec<f64>,
    dist2: Vec<f64>,
    mean_adjacent_distance: f64,
}

impl<'a> BilateralFilter<'a> {
    pub fn new(mesh: &'a Mesh) -> Self {
        let vf = VertexFaces::new(mesh);
        let nb = face_neighbourhoods(mesh, &vf);
        let centroids = mesh.face_centroids();
        let areas = mesh.face_areas();
        let (area, dist2) = (0..nb.faces.len())
            .into_par_iter()
            .with_min_len(4096)
            .map(|k| {
                let (i, j) = (nb.row_of[k] as usize, nb.faces[k] as usize);
                (areas[j], (centroids[i] - centroids[j]).length_squared())
            })
            .unzip();
        let mean_adjacent_distance = mean_adjacent_centroid_distance(&nb.edge_pairs, &centroids);
        Self { mesh, vf, nb, area, dist2, mean_adjacent_distance }
    }

    /// Smooths the mesh (positions only; topology unchanged): `outer_iterations`
    /// rounds, each reading the face normals of the current positions,
    /// filtering them `normal_iterations` times and fitting the vertices to
    /// them `vertex_iterations` times. Re-reading the normals each round keeps
    /// the normal field close to one a surface can realise, which one long run
    /// of normal iterations does not on coarse meshes. The spatial weights
    /// A_j W_s(|c_i - c_j|) are those of the input mesh, as in the paper's
    /// local scheme (the vertices move little relative to the face spacing).
    pub fn run(&self, p: &BilateralParams) -> Mesh {
        let sigma_s = p.sigma_s_factor * self.mean_adjacent_distance;
        let inv2s2 = if sigma_s > 0.0 { 1.0 / (2.0 * sigma_s * sigma_s) } else { 0.0 };
        let spatial: Vec<f64> =
            self.area.par_iter().zip(&self.dist2).with_min_len(4096).map(|(a, d2)| a * exp_neg(-d2 * inv2s2)).collect();
        let mut current = self.mesh.clone();
        for _ in 0..p.outer_iterations {
            let normals = self.filter_normals(current.face_normals(), &spatial, p.sigma_r, p.normal_iterations);
            current.positions = fit_vertices(&current, &self.vf, &normals, p.vertex_iterations);
        }
        current
    }

    /// The normal step (Eq. 5).
    fn filter_normals(&self, mut normals: Vec<DVec3>, spatial: &[f64], sigma_r: f64, iterations: u32) -> Vec<DVec3> {
        let nb = &self.nb;
        let inv2r2 = 1.0 / (2.0 * sigma_r * sigma_r);
        for _ in 0..iterations {
            let range: Vec<f64> = nb
                .pairs
                .par_iter()
                .with_min_len(4096)
                .map(|&(i, j)| exp_neg(-(normals[i as usize] - normals[j as usize]).length_squared() * inv2r2))
                .collect();
            normals = (0..normals.len())
                .into_par_iter()
                .with_min_len(1024)
                .map(|i| {
                    let ni = normals[i];
                    if ni == DVec3::ZERO {
                        return ni;
                    }
                    let mut sum = DVec3::ZERO;
                    for k in nb.offsets[i] as usize..nb.offsets[i + 1] as usize {
                        sum += spatial[k] * range[nb.pair[k] as usize] * normals[nb.faces[k] as usize];
                    }
                    let s = sum.normalize_or_zero();
                    if s == DVec3::ZERO {
                        ni
                    } else {
                        s
                    }
                })
                .collect();
        }
        normals
    }
}

/// Smooths `mesh` with one parameter set (see [`BilateralFilter::run`]).
pub fn bilateral_filter(mesh: &Mesh, p: &BilateralParams) -> Mesh {
    if mesh.faces.is_empty() {
        return mesh.clone();
    }
    BilateralFilter::new(mesh).run(p)
}

/// The vertex step (Sun et al. 2007) towards the planes of `normals`,
/// with reversed faces undone after each iteration.
fn fit_vertices(mesh: &Mesh, vf: &VertexFaces, normals: &[DVec3], iterations: u32) -> Vec<DVec3> {
    let mut positions = mesh.positions.clone();
    for _ in 0..iterations {
        let c: Vec<DVec3> = mesh
            .faces
            .par_iter()
            .map(|f| (positions[f[0] as usize] + positions[f[1] as usize] + positions[f[2] as usize]) / 3.0)
            .collect();
        let mut next: Vec<DVec3> = (0..positions.len())
            .into_par_iter()
            .map(|v| {
                let x = positions[v];
                let fs = vf.of(v);
                if fs.is_empty() {
                    return x;
                }
                let mut d = DVec3::ZERO;
                for &f in fs {
                    let n = normals[f as usize];
                    d += n * n.dot(c[f as usize] - x);
                }
                x + d / fs.len() as f64
            })
            .collect();
        undo_flips(mesh, &positions, &mut next);
        positions = next;
    }
    positions
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> BilateralParams {
        BilateralParams {
            sigma_s_factor: 1.0,
            sigma_r: 0.35,
            outer_iterations: 2,
            normal_iterations: 4,
            vertex_iterations: 10,
        }
    }

    /// A cube of `n x n` quads per side, each split in two triangles.
    pub fn grid_cube(n: usize) -> Mesh {
        let mut positions = Vec::new();
        let mut index = HashMap::new();
        let mut faces = Vec::new();
        let mut vid = |p: DVec3, positions: &mut Vec<DVec3>| -> u32 {
            let key = ((p * n as f64 * 2.0).round().as_ivec3().to_array()).map(|x| x as i64);
            *index.entry(key).or_insert_with(|| {
                positions.push(p);
                positions.len() as u32 - 1
            })
        };
        for axis in 0..3 {
            for sign in [-1.0, 1.0] {
                let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                for i in 0..n {
                    for j in 0..n {
                        let corner = |a: usize, b: usize| {
                            let mut p = [0.0; 3];
                            p[axis] = sign;
                            p[u] = -1.0 + 2.0 * a as f64 / n as f64;
                            p[v] = -1.0 + 2.0 * b as f64 / n as f64;
                            DVec3::from_array(p)
                        };
                        let q = [corner(i, j), corner(i + 1, j), corner(i + 1, j + 1), corner(i, j + 1)];
                        let ids: Vec<u32> = q.iter().map(|p| vid(*p, &mut positions)).collect();
                        if sign > 0.0 {
                            faces.push([ids[0], ids[1], ids[2]]);
                            faces.push([ids[0], ids[2], ids[3]]);
                        } else {
                            faces.push([ids[0], ids[2], ids[1]]);
                            faces.push([ids[0], ids[3], ids[2]]);
                        }
                    }
                }
            }
        }
        Mesh::new(positions, faces)
    }

    #[test]
    fn exp_matches_std() {
        // The bound of the doc comment, with room for libm's own error (which
        // differs by CPU and libm): measured 9.95e-15 at x = -91.2, where the
        // bound is 3.7e-14; an absolute 1e-14 had 0.5% to spare.
        let mut worst = 0.0f64;
        for i in 0..100_000 {
            let x = -(i as f64) * 1e-3;
            worst = worst.max((exp_neg(x) - x.exp()).abs() / x.exp() / (4e-16 * (1.0 + x.abs())));
        }
        assert!(worst < 1.0, "{worst} of the bound 4e-16 (1 + |x|)");
        assert_eq!(exp_neg(-1e9), exp_neg(-700.0));
    }

    #[test]
    fn flat_and_cube_are_fixed_points() {
        // A clean cube's faces already agree with their normals; across a
        // 90 degree crease the range weight is 3e-4, so vertices move by
        // less than 1e-3 (the cube's side is 2): the creases stay sharp.
        let m = grid_cube(6);
        assert_eq!(rdsr_formats::topology::topology(&m).genus, Some(0));
        let s = bilateral_filter(&m, &params());
        let max = m.positions.iter().zip(&s.positions).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        assert!(max < 1e-3, "moved {max}");
    }

    #[test]
    fn denoises_a_noisy_cube() {
        let clean = grid_cube(10);
        let mut noisy = clean.clone();
        // Deterministic noise along the face-plane normal of each vertex's largest axis.
        for (i, p) in noisy.positions.iter_mut().enumerate() {
            let h = ((i as u64).wrapping_mul(0x9E3779B97F4A7C15) >> 40) as f64 / (1u64 << 24) as f64 - 0.5;
            let axis = p.abs().max_position();
            let mut d = DVec3::ZERO;
            d[axis] = p[axis].signum();
            *p += d * h * 0.04;
        }
        let err = |m: &Mesh| {
            let (a, b) = (m.face_normals(), clean.face_normals());
            a.iter().zip(&b).map(|(x, y)| x.dot(*y).clamp(-1.0, 1.0).acos().to_degrees()).sum::<f64>() / a.len() as f64
        };
        let before = err(&noisy);
        let after = err(&bilateral_filter(&noisy, &params()));
        assert!(after < before * 0.3, "before {before} after {after}");
    }
}
