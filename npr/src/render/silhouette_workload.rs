//! Standard workloads of the soft renderer, for `rdsr-render soft-bench`
//! (timings) and `rdsr-render soft-case` (a case file the independent
//! PyTorch reference, `tests/bench/soft_reference.py`, checks): a batch of
//! perturbed icospheres seen by the fixed six cameras of the front frame.

use super::camera::PixelCamera;
use super::silhouette::{self, MeshBatch, SilhouetteConfig};
use super::zbuffer;
use rdsr_formats::frame::frame_cameras;
use rdsr_formats::rng::SplitMix64;
use serde::Serialize;
use std::time::Instant;

/// A batch of `batch` icospheres of `subdiv` levels (4: 2562 vertices,
/// 5120 faces), radius about 0.6 with a seeded bumpy perturbation (as a
/// predicted mesh), and the first `views` of the six cameras at `res`.
pub struct Workload {
    pub vertices: Vec<f64>,
    pub faces: Vec<[u32; 3]>,
    pub batch: usize,
    pub cameras: Vec<PixelCamera>,
}

impl Workload {
    pub fn new(batch: usize, views: usize, subdiv: u32, res: u32, seed: u64) -> Self {
        let sphere = rdsr_data::icosphere::icosphere(subdiv);
        // A fixed generator, so workloads never change.
        let mut rng = SplitMix64::new(seed);
        let mut vertices = Vec::with_capacity(batch * sphere.positions.len() * 3);
        for _ in 0..batch {
            let phase = [rng.next_f64(), rng.next_f64(), rng.next_f64()].map(|v| v * std::f64::consts::TAU);
            for p in &sphere.positions {
                let bump = (3.0 * p.x + phase[0]).sin() * (2.0 * p.y + phase[1]).cos() + (4.0 * p.z + phase[2]).sin();
                let r = 0.6 * (1.0 + 0.08 * bump);
                vertices.extend([p.x * r, p.y * r, p.z * r]);
            }
        }
        let cameras = frame_cameras(res).iter().take(views).map(PixelCamera::from_camera).collect();
        Self { vertices, faces: sphere.faces, batch, cameras }
    }

    fn vertices_f32(&self) -> Vec<f32> {
        self.vertices.iter().map(|&v| v as f32).collect()
    }
}

/// Per-repetition timings (ms) of the f32 kernels on the current rayon pool.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub forward_ms: Vec<f64>,
    pub backward_ms: Vec<f64>,
    pub total_ms: Vec<f64>,
    /// Z-buffer, barycentrics and their backward of the front view (the
    /// kernel part of the normal map; the normals are tensor ops in train/).
    pub normal_ms: Vec<f64>,
    pub faces: usize,
    pub vertices: usize,
    pub batch: usize,
    pub views: usize,
    pub resolution: u32,
    /// Pixel-face pairs inside the support per batch.
    pub pairs: usize,
    pub threads: usize,
    pub sigma: f64,
    pub eps: f64,
}

/// Times forward and backward of the soft silhouettes (upstream gradient
/// `S - 0.5`) and the front visibility buffer, `reps` times after a warm-up.
pub fn bench(w: &Workload, cfg: &SilhouetteConfig, reps: usize) -> BenchReport {
    let verts = w.vertices_f32();
    let mesh = MeshBatch { vertices: &verts[..], batch: w.batch, faces: &w.faces };
    let mut r = BenchReport {
        forward_ms: vec![],
        backward_ms: vec![],
        total_ms: vec![],
        normal_ms: vec![],
        faces: w.faces.len(),
        vertices: verts.len() / 3 / w.batch,
        batch: w.batch,
        views: w.cameras.len(),
        resolution: w.cameras[0].width as u32,
        pairs: 0,
        threads: rayon::current_num_threads(),
        sigma: cfg.sigma,
        eps: cfg.eps,
    };
    for rep in 0..=reps {
        let t0 = Instant::now();
        let state = silhouette::forward(mesh, &w.cameras, cfg).expect("workload is valid");
        let t1 = Instant::now();
        let g: Vec<f32> = state.silhouettes.iter().map(|s| s - 0.5).collect();
        let grad = silhouette::backward(&state, &w.cameras, cfg, &g).expect("workload is valid");
        let t2 = Instant::now();
        let frags = zbuffer::rasterize(mesh, &w.cameras[0], cfg.near).expect("workload is valid");
        let bary = zbuffer::barycentrics(mesh, &w.cameras[0], &frags.face).expect("workload is valid");
        let gb = zbuffer::bary_backward(mesh, &w.cameras[0], &frags.face, &bary).expect("workload is valid");
        let t3 = Instant::now();
        std::hint::black_box((&grad, &gb));
        r.pairs = state.pairs;
        if rep > 0 {
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            r.forward_ms.push(ms(t0, t1));
            r.backward_ms.push(ms(t1, t2));
            r.total_ms.push(ms(t0, t2));
            r.normal_ms.push(ms(t2, t3));
        }
    }
    r
}

/// The workload with the f64 silhouettes and vertex gradients of
/// `sum(G * S)` for a seeded `G` in [-1, 1], in the JSON layout
/// `soft_reference.py check` reads (`outputs: false`: inputs only).
pub fn case(w: &Workload, cfg: &SilhouetteConfig, seed: u64, outputs: bool) -> serde_json::Value {
    let mesh = MeshBatch { vertices: &w.vertices[..], batch: w.batch, faces: &w.faces };
    let nv = w.vertices.len() / 3 / w.batch;
    let (k, res) = (w.cameras.len(), w.cameras[0].width);
    let nest = |v: &[f64]| -> Vec<Vec<[f64; 3]>> {
        v.chunks(nv * 3).map(|m| m.chunks(3).map(|p| [p[0], p[1], p[2]]).collect()).collect()
    };
    let images = |v: &[f64]| -> Vec<Vec<Vec<Vec<f64>>>> {
        v.chunks(k * res * res)
            .map(|b| b.chunks(res * res).map(|i| i.chunks(res).map(|r| r.to_vec()).collect()).collect())
            .collect()
    };
    let cameras: Vec<serde_json::Value> = w
        .cameras
        .iter()
        .map(|c| {
            serde_json::json!({"rotation": c.rotation, "translation": c.translation, "fx": c.fx, "fy": c.fy,
                "cx": c.cx, "cy": c.cy, "width": c.width, "height": c.height})
        })
        .collect();
    let mut out = serde_json::json!({
        "sigma": cfg.sigma, "eps": cfg.eps, "near": cfg.near, "silhouette": cfg.silhouette,
        "faces": w.faces, "vertices": nest(&w.vertices), "cameras": cameras,
    });
    if outputs {
        let state = silhouette::forward(mesh, &w.cameras, cfg).expect("workload is valid");
        let mut rng = SplitMix64::new(seed ^ 0x5EED);
        let g: Vec<f64> = (0..state.silhouettes.len()).map(|_| 2.0 * rng.next_f64() - 1.0).collect();
        let grad = silhouette::backward(&state, &w.cameras, cfg, &g).expect("workload is valid");
        out["grad_output"] = serde_json::json!(images(&g));
        out["silhouettes"] = serde_json::json!(images(&state.silhouettes));
        out["grad_vertices"] = serde_json::json!(nest(&grad));
    }
    out
}
