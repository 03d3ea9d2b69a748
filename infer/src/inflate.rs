//! The non-learned baseline: Poisson inflation of a silhouette into a
//! closed mesh (Teddy, Monster Mash; Baran and Lehtinen's notes on
//! inflating curves), placed in the front camera's frame.
//!
//! Per region of the silhouette: trace and simplify its outline
//! ([`crate::outline`]), triangulate the inside with a refined constrained
//! Delaunay triangulation (spade), solve `laplace(h) = -c` inside with
//! `h = 0` on the outline (cotangent Laplacian, lumped mass, faer's sparse
//! Cholesky), and put a front and a back vertex on the camera ray of every
//! inside vertex, sharing the outline vertices: one closed, genus-0,
//! outward-oriented sheet pair per region.
//!
//! **The constant and the lift.** `h` is solved in normalised image
//! coordinates `q` (see [`crate::front`]). For a disc of radius `r` in
//! those units, `h = c (r^2 - |q|^2) / 4`; `c = 4` makes `h = r^2 - |q|^2`,
//! and `z = sqrt(h)` would be the hemisphere of an orthographic view. In
//! the perspective front view a sphere of radius `R` about the look-at
//! point cuts the ray `EYE + t (q, -1)` where
//! `(1 + |q|^2) t^2 - 6 t + 9 - R^2 = 0`, whose discriminant is
//! `(9 - R^2) (r^2 - |q|^2) = k h` with `k = 9 / (1 + r^2)`, and where
//! `1 + |q|^2 = 1 + h_max - h`. So the vertices are placed at
//! `t = (3 -+ sqrt(k h)) / (1 + h_max - h)`, `k = 9 / (1 + h_max)`: a disc
//! gives exactly (up to the discretisation) the sphere whose silhouette it
//! is, every vertex lies on its own pixel's ray so the mesh's silhouette is
//! the outline polygon for any shape, and the outline lies in the plane
//! `z = 3 h_max / (1 + h_max)`.
//!
//! **Regions and holes.** Holes in the silhouette are filled (a sketch's
//! silhouette, flooded from the border, has none; a given mask may), so
//! every region gives a genus-0 surface. Regions of fewer than
//! `min_region_px` pixels are dropped; of the others, [`Regions::All`]
//! inflates each separately (one closed component each), and
//! [`Regions::Largest`] keeps the largest only.

use crate::front;
use crate::outline::{outline_loops, simplify_loop, Region};
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use glam::{DVec2, DVec3};
use image::{GrayImage, Luma};
use imageproc::region_labelling::{connected_components, Connectivity};
use rdsr_formats::Mesh;
use spade::{AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation};
use std::collections::{HashMap, HashSet};

/// Which regions of a silhouette are inflated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Regions {
    /// Every region, each its own closed component.
    All,
    /// The region with the most pixels.
    Largest,
}

/// Parameters of the inflation (pixel units of the 128x128 silhouette).
#[derive(Debug, Clone, PartialEq)]
pub struct InflateConfig {
    /// Douglas-Peucker tolerance of the outline, in pixels.
    pub simplify_px: f64,
    /// Largest triangle area after refinement, in square pixels.
    pub max_triangle_area_px: f64,
    /// Smallest inner angle the refinement aims for, in degrees (spade: at most about 30).
    pub min_angle_deg: f64,
    /// Regions with fewer pixels are dropped.
    pub min_region_px: usize,
    pub regions: Regions,
}

impl Default for InflateConfig {
    /// Half a pixel of outline tolerance (the crossings of marching squares
    /// are on a half-pixel lattice), triangles of about 3 px a side,
    /// 25 degree angles (spade's refinement terminates reliably below 30).
    fn default() -> Self {
        Self {
            simplify_px: 0.5,
            max_triangle_area_px: 4.0,
            min_angle_deg: 25.0,
            min_region_px: 8,
            regions: Regions::All,
        }
    }
}

/// An inflated mesh with its vertex normals and what happened to the regions.
#[derive(Debug, Clone)]
pub struct Inflated {
    pub mesh: Mesh,
    /// Angle-weighted vertex normals (outward).
    pub normals: Vec<DVec3>,
    /// Regions inflated (closed components of the mesh).
    pub regions: usize,
    /// Regions left out (too small, or not the largest).
    pub dropped_regions: usize,
}

/// Why a silhouette could not be inflated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InflateError {
    #[error("the silhouette has no region of at least {0} pixels")]
    NoRegion(usize),
    #[error("triangulation failed: {0}")]
    Triangulation(String),
    #[error("the Poisson system could not be solved: {0}")]
    Solve(String),
}

/// The Poisson constant: `c = 4` inflates a disc of radius `r` to
/// `h = r^2 - rho^2`, the square of a hemisphere of radius `r`.
pub const POISSON_C: f64 = 4.0;

/// Inflates the silhouette `mask` (non-zero = inside), 128x128 in the front
/// camera, into a closed mesh in the front camera's frame.
pub fn inflate(mask: &GrayImage, cfg: &InflateConfig) -> Result<Inflated, InflateError> {
    let filled = fill_holes(mask);
    let labels = connected_components(&filled, Connectivity::Eight, Luma([0u8]));
    let n_labels = labels.pixels().map(|p| p[0]).max().unwrap_or(0) as usize;
    let mut sizes = vec![0usize; n_labels + 1];
    for p in labels.pixels() {
        sizes[p[0] as usize] += 1;
    }
    let mut chosen: Vec<u32> = (1..=n_labels as u32).filter(|&l| sizes[l as usize] >= cfg.min_region_px).collect();
    if chosen.is_empty() {
        return Err(InflateError::NoRegion(cfg.min_region_px));
    }
    if cfg.regions == Regions::Largest {
        let best = *chosen.iter().max_by_key(|&&l| (sizes[l as usize], std::cmp::Reverse(l))).unwrap();
        chosen = vec![best];
    }
    let dropped = n_labels - chosen.len();
    let mut mesh = Mesh::default();
    for &label in &chosen {
        let part = inflate_region(&labels, label, cfg)?;
        let base = mesh.positions.len() as u32;
        mesh.positions.extend(part.positions);
        mesh.faces.extend(part.faces.iter().map(|f| f.map(|v| v + base)));
    }
    let normals = mesh.vertex_normals();
    Ok(Inflated { mesh, normals, regions: chosen.len(), dropped_regions: dropped })
}

/// The mask with every hole (background not 4-connected to the border) filled.
pub fn fill_holes(mask: &GrayImage) -> GrayImage {
    let (w, h) = mask.dimensions();
    // Pad by one pixel so a single flood from the corner reaches all outside background.
    let mut pad = GrayImage::new(w + 2, h + 2);
    for (x, y, p) in mask.enumerate_pixels() {
        pad.put_pixel(x + 1, y + 1, Luma([if p[0] > 0 { 255 } else { 0 }]));
    }
    imageproc::drawing::flood_fill_mut(&mut pad, 0, 0, Luma([128u8]));
    GrayImage::from_fn(w, h, |x, y| Luma([if pad.get_pixel(x + 1, y + 1)[0] == 128 { 0 } else { 255 }]))
}

/// A triangulated region: vertices in pixel coordinates (u, v), CCW faces
/// (with y up), and which vertices lie on the outline.
struct Sheet {
    uv: Vec<DVec2>,
    faces: Vec<[u32; 3]>,
    on_outline: Vec<bool>,
}

fn triangulate(outline: &[DVec2], cfg: &InflateConfig) -> Result<Sheet, InflateError> {
    // spade works with y up: (u, -v).
    let pts: Vec<Point2<f64>> = outline.iter().map(|p| Point2::new(p.x, -p.y)).collect();
    let n = pts.len();
    let edges: Vec<[usize; 2]> = (0..n).map(|k| [k, (k + 1) % n]).collect();
    let mut cdt: ConstrainedDelaunayTriangulation<Point2<f64>> =
        ConstrainedDelaunayTriangulation::try_bulk_load_cdt(pts, edges, |_| {})
            .map_err(|e| InflateError::Triangulation(format!("{e:?}")))?;
    let params = RefinementParameters::<f64>::new()
        .exclude_outer_faces(true)
        .with_max_allowed_area(cfg.max_triangle_area_px)
        .with_angle_limit(AngleLimit::from_deg(cfg.min_angle_deg))
        .with_max_additional_vertices(200_000);
    cdt.refine(params);
    // Chords (inside edges joining two outline vertices) would make the
    // front and back sheets share an edge of four faces: split them.
    let polygon: Vec<DVec2> = outline.iter().map(|p| DVec2::new(p.x, -p.y)).collect();
    for _ in 0..16 {
        let on_constraint: HashSet<usize> = cdt
            .undirected_edges()
            .filter(|e| e.is_constraint_edge())
            .flat_map(|e| e.vertices().map(|v| v.fix().index()))
            .collect();
        let mut splits = Vec::new();
        for e in cdt.undirected_edges() {
            if e.is_constraint_edge() {
                continue;
            }
            let [a, b] = e.vertices();
            if !(on_constraint.contains(&a.fix().index()) && on_constraint.contains(&b.fix().index())) {
                continue;
            }
            let (pa, pb) = (a.position(), b.position());
            let mid = DVec2::new(0.5 * (pa.x + pb.x), 0.5 * (pa.y + pb.y));
            if point_in_polygon(mid, &polygon) {
                splits.push(Point2::new(mid.x, mid.y));
            }
        }
        if splits.is_empty() {
            break;
        }
        for p in splits {
            cdt.insert(p).map_err(|e| InflateError::Triangulation(format!("{e:?}")))?;
        }
    }
    let mut index: HashMap<usize, u32> = HashMap::new();
    let mut uv = Vec::new();
    let mut faces = Vec::new();
    for face in cdt.inner_faces() {
        let vs = face.vertices();
        let c = vs.iter().fold(DVec2::ZERO, |s, v| s + DVec2::new(v.position().x, v.position().y)) / 3.0;
        if !point_in_polygon(c, &polygon) {
            continue;
        }
        let mut f = [0u32; 3];
        for (k, v) in vs.iter().enumerate() {
            let id = v.fix().index();
            f[k] = *index.entry(id).or_insert_with(|| {
                let p = v.position();
                uv.push(DVec2::new(p.x, -p.y));
                (uv.len() - 1) as u32
            });
        }
        // spade lists face vertices counter-clockwise (y up); check anyway.
        let [a, b, c] = f.map(|i| {
            let p = uv[i as usize];
            DVec2::new(p.x, -p.y)
        });
        if (b - a).perp_dot(c - a) < 0.0 {
            f.swap(1, 2);
        }
        faces.push(f);
    }
    if faces.is_empty() {
        return Err(InflateError::Triangulation("no triangle inside the outline".into()));
    }
    let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
    for f in &faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            *uses.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    let mut on_outline = vec![false; uv.len()];
    for (&(a, b), &n) in &uses {
        if n == 1 {
            on_outline[a as usize] = true;
            on_outline[b as usize] = true;
        }
    }
    Ok(Sheet { uv, faces, on_outline })
}

/// Even-odd test of a point against a closed polygon.
fn point_in_polygon(p: DVec2, poly: &[DVec2]) -> bool {
    let mut inside = false;
    let n = poly.len();
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) && p.x < a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x) {
            inside = !inside;
        }
    }
    inside
}

/// Solves `K h = c M 1` on the inside vertices (`h = 0` on the outline),
/// `K` the cotangent stiffness matrix and `M` the lumped mass, in
/// normalised image coordinates `q`.
fn solve_poisson(q: &[DVec2], faces: &[[u32; 3]], on_outline: &[bool]) -> Result<Vec<f64>, InflateError> {
    let mut unknown = vec![usize::MAX; q.len()];
    let mut n = 0;
    for (v, &b) in on_outline.iter().enumerate() {
        if !b {
            unknown[v] = n;
            n += 1;
        }
    }
    let mut h = vec![0.0; q.len()];
    if n == 0 {
        return Ok(h);
    }
    let mut entries: HashMap<(usize, usize), f64> = HashMap::new();
    let mut rhs = vec![0.0; n];
    for f in faces {
        let p = f.map(|i| q[i as usize]);
        let area = 0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]);
        for k in 0..3 {
            // The angle at corner k is opposite edge (k+1, k+2).
            let (i, j) = (f[(k + 1) % 3] as usize, f[(k + 2) % 3] as usize);
            let (e1, e2) = (p[(k + 1) % 3] - p[k], p[(k + 2) % 3] - p[k]);
            let w = 0.5 * e1.dot(e2) / e1.perp_dot(e2).abs().max(1e-300);
            for (a, b) in [(i, j), (j, i)] {
                if unknown[a] != usize::MAX {
                    *entries.entry((unknown[a], unknown[a])).or_default() += w;
                    if unknown[b] != usize::MAX {
                        *entries.entry((unknown[a], unknown[b])).or_default() -= w;
                    }
                }
            }
            let v = f[k] as usize;
            if unknown[v] != usize::MAX {
                rhs[unknown[v]] += POISSON_C * area / 3.0;
            }
        }
    }
    let mut triplets: Vec<Triplet<usize, usize, f64>> =
        entries.into_iter().map(|((r, c), v)| Triplet::new(r, c, v)).collect();
    triplets.sort_by_key(|t| (t.col, t.row));
    let k = SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets)
        .map_err(|e| InflateError::Solve(format!("{e:?}")))?;
    let llt = k.sp_cholesky(faer::Side::Lower).map_err(|e| InflateError::Solve(format!("{e:?}")))?;
    let mut b = faer::Mat::<f64>::from_fn(n, 1, |r, _| rhs[r]);
    llt.solve_in_place(b.as_mut());
    for (v, &u) in unknown.iter().enumerate() {
        if u != usize::MAX {
            h[v] = b[(u, 0)].max(0.0);
        }
    }
    Ok(h)
}

fn inflate_region(
    labels: &image::ImageBuffer<Luma<u32>, Vec<u32>>,
    label: u32,
    cfg: &InflateConfig,
) -> Result<Mesh, InflateError> {
    let (w, h) = labels.dimensions();
    let inside = |i: usize, j: usize| labels.get_pixel(j as u32, i as u32)[0] == label;
    let loops = outline_loops(&Region { width: w as usize, height: h as usize, inside: &inside });
    // Holes are filled, so the region has one loop: its outline.
    let outline = loops
        .into_iter()
        .max_by(|a, b| crate::outline::signed_area_y_up(a).total_cmp(&crate::outline::signed_area_y_up(b)))
        .ok_or_else(|| InflateError::Triangulation("region without an outline".into()))?;
    let outline = simplify_loop(&outline, cfg.simplify_px);
    let sheet = triangulate(&outline, cfg)?;
    let q: Vec<DVec2> = sheet.uv.iter().map(|p| front::to_normalised(p.x, p.y)).collect();
    let hq = solve_poisson(&q, &sheet.faces, &sheet.on_outline)?;
    let h_max = hq.iter().copied().fold(0.0, f64::max);
    let k = 9.0 / (1.0 + h_max);
    let mut positions = Vec::with_capacity(2 * q.len());
    let mut back = vec![0u32; q.len()];
    for (v, (&qv, &hv)) in q.iter().zip(&hq).enumerate() {
        let d = 1.0 + h_max - hv;
        let s = (k * hv).sqrt();
        positions.push(front::on_ray(qv, (front::DISTANCE - s) / d));
        back[v] = v as u32;
    }
    for v in 0..q.len() {
        if !sheet.on_outline[v] {
            let d = 1.0 + h_max - hq[v];
            let s = (k * hq[v]).sqrt();
            back[v] = positions.len() as u32;
            positions.push(front::on_ray(q[v], (front::DISTANCE + s) / d));
        }
    }
    let mut faces = Vec::with_capacity(2 * sheet.faces.len());
    faces.extend(sheet.faces.iter().copied());
    faces.extend(sheet.faces.iter().map(|&[a, b, c]| [back[a as usize], back[c as usize], back[b as usize]]));
    Ok(Mesh::new(positions, faces))
}
