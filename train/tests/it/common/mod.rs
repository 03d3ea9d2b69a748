//! Shards the tests build themselves: synthetic samples of any size with
//! the real member layout and sample JSON (formats::shard::ShardWriter),
//! and real renders of the example data (prep, views, sketches, render);
//! a tiny SR-Net config and helpers to compare trained weights and outputs.
#![allow(dead_code)]

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_formats::camera::{Camera, CameraRecord};
use rdsr_formats::hash::{json_sha256, sha256_hex};
use rdsr_formats::meta::{
    Generator, Manifest, ManifestShard, Normalisation, Pca, SampleMeta, Source, View, SCHEMA_VERSION,
};
use rdsr_formats::png::{encode_l16, encode_l8, encode_rgb8};
use rdsr_formats::shard::{read_shard, ShardWriter};
use rdsr_train::engine::config::{DataConfig, TrainConfig};
use rdsr_train::engine::run::RunOptions;
use rdsr_train::losses::sr::SrLossConfig;
use rdsr_train::nets::unet::SrNet;
use rdsr_train::nets::unet::UNetConfig;
use rdsr_train::tasks::sr::TrainOptions;
use rdsr_train::tasks::sr::{SrConfig, SrModelConfig};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub fn sample_meta(key: &str, object: &str, split: &str, size: u32, has_sketch: bool) -> SampleMeta {
    let cam = Camera {
        position: [0.0, 0.0, 3.0],
        target: [0.0; 3],
        up: [0.0, 1.0, 0.0],
        fov_y_deg: 50.0,
        width: size,
        height: size,
    };
    let rec = CameraRecord::new(cam, 0.1, 10.0);
    let ident = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    SampleMeta {
        schema_version: SCHEMA_VERSION,
        key: key.into(),
        object: object.into(),
        category: object.split('-').next().unwrap().into(),
        split: split.into(),
        level: 0,
        view: View {
            view: 0,
            viewpoint: 0,
            up: 0,
            scale_index: 1,
            object_scale: 1.0,
            model_to_world: ident,
            front: rec.clone(),
            silhouettes: vec![rec; 6],
        },
        depth: serde_json::json!({}),
        normal_encoding: "test".into(),
        level_mesh: "test".into(),
        level_sha256: "0".into(),
        normalisation: Normalisation { center: [0.0; 3], scale: 1.0 },
        pca: Pca { eigenvalues: [1.0; 3], axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] },
        source: Source { collection: "test".into(), path: "test".into(), sha256: "0".into(), format: "off".into() },
        has_sketch,
        generator: Generator::new("test"),
    }
}

/// The members of a synthetic sample: a disc whose radius depends on `seed`.
pub fn synthetic_members(
    key: &str,
    object: &str,
    split: &str,
    size: u32,
    seed: usize,
    sketch: bool,
) -> Vec<(&'static str, Vec<u8>)> {
    let s = size as usize;
    let rad = s as f64 * (0.2 + 0.05 * (seed % 5) as f64);
    let c = s as f64 / 2.0;
    let mut mask = vec![0u8; s * s];
    let mut normal = vec![0u8; 3 * s * s];
    let mut lines = vec![0u8; s * s];
    for i in 0..s {
        for j in 0..s {
            let (dx, dy) = (j as f64 + 0.5 - c, i as f64 + 0.5 - c);
            let d = (dx * dx + dy * dy).sqrt();
            if d < rad {
                mask[i * s + j] = 255;
                let (nx, ny) = (dx / rad, -dy / rad);
                let nz = (1.0 - nx * nx - ny * ny).max(0.0).sqrt();
                for (k, n) in [nx, ny, nz].iter().enumerate() {
                    normal[3 * (i * s + j) + k] = ((n + 1.0) / 2.0 * 255.0).round() as u8;
                }
                if d > rad - 1.0 {
                    lines[i * s + j] = 255;
                }
            }
        }
    }
    let mut json = serde_json::to_vec(&sample_meta(key, object, split, size, sketch)).unwrap();
    json.push(b'\n');
    let mut m = vec![
        ("depth.png", encode_l16(&vec![1u16; s * s], size, size)),
        ("json", json),
        ("mask.png", encode_l8(&mask, size, size)),
        ("normal.png", encode_rgb8(&normal, size, size)),
    ];
    for k in ["sil0.png", "sil1.png", "sil2.png", "sil3.png", "sil4.png", "sil5.png"] {
        m.push((k, encode_l8(&mask, size, size)));
    }
    if sketch {
        m.push(("sketch.png", encode_l8(&lines, size, size)));
    }
    m
}

/// Writes `shards/<split>/<object>.tar` for each `(object, split, samples)`
/// and the manifest; returns the shard folder.
pub fn synthetic_shards(root: &Path, objects: &[(&str, &str, usize)], size: u32, sketch: bool) -> PathBuf {
    let dir = root.join("shards");
    let mut shards = Vec::new();
    for (o, split, n) in objects {
        let mut w = ShardWriter::new();
        for v in 0..*n {
            let key = format!("{o}_l0_v{v:02}");
            w.add_sample(&key, &synthetic_members(&key, o, split, size, v, sketch));
        }
        let bytes = w.finish();
        let rel = format!("{split}/{o}.tar");
        std::fs::create_dir_all(dir.join(split)).unwrap();
        std::fs::write(dir.join(&rel), &bytes).unwrap();
        shards.push((rel, o.to_string(), split.to_string(), *n, bytes, sketch));
    }
    write_manifest(&dir, shards);
    dir
}

/// Writes `dir/manifest.json` for `(path, object, split, samples, bytes, has_sketches)`.
pub fn write_manifest(dir: &Path, shards: Vec<(String, String, String, usize, Vec<u8>, bool)>) {
    let mut samples = BTreeMap::new();
    let shards = shards
        .into_iter()
        .map(|(path, object, split, n, bytes, sk)| {
            *samples.entry(split.clone()).or_insert(0) += n;
            ManifestShard {
                path,
                category: object.split('-').next().unwrap().into(),
                object,
                split,
                samples: n,
                bytes: bytes.len() as u64,
                sha256: sha256_hex(&bytes),
                has_sketches: sk,
            }
        })
        .collect();
    let config = serde_json::json!({"test": true});
    let m = Manifest {
        schema_version: SCHEMA_VERSION,
        generator: Generator::new("test"),
        config_sha256: json_sha256(&config),
        config,
        samples,
        shards,
    };
    std::fs::write(dir.join("manifest.json"), serde_json::to_vec_pretty(&m).unwrap()).unwrap();
}

#[path = "../../../../tests/support/render_example.rs"]
mod render_example;
#[allow(unused_imports)] // not every test file renders
pub use render_example::render_example;

/// Re-packs `keys` of a rendered shard into a train shard (and the same into
/// val); every sample keeps its sketch from the NPR stage.
pub fn repack(rendered: &Path, keys: &[String], root: &Path) -> PathBuf {
    let samples = read_shard(rendered).unwrap();
    let dir = root.join("shards");
    let mut shards = Vec::new();
    for split in ["train", "val"] {
        let mut w = ShardWriter::new();
        for s in samples.iter().filter(|s| keys.contains(&s.key)) {
            assert!(s.members.iter().any(|(e, _)| e == "sketch.png"), "{} has no sketch", s.key);
            let members: Vec<(&str, Vec<u8>)> = s
                .members
                .iter()
                .map(|(e, b)| (rdsr_formats::shard::MEMBERS.iter().find(|m| *m == e).copied().unwrap(), b.clone()))
                .collect();
            w.add_sample(&s.key, &members);
        }
        let bytes = w.finish();
        let rel = format!("{split}/example.tar");
        std::fs::create_dir_all(dir.join(split)).unwrap();
        std::fs::write(dir.join(&rel), &bytes).unwrap();
        shards.push((rel, "blob-example".to_string(), split.to_string(), keys.len(), bytes, true));
    }
    write_manifest(&dir, shards);
    dir
}

/// A tiny SR-Net that trains in a second: the checkpoint and resume tests.
pub fn tiny_config(resolution: usize, steps: usize) -> SrConfig {
    SrConfig {
        model: SrModelConfig {
            resolution,
            unet: UNetConfig {
                encoder_widths: vec![4, 8, 8, 8, 8],
                decoder_widths: vec![8, 8, 4, 4],
                batch_norm_momentum: 0.1,
            },
        },
        loss: SrLossConfig::default(),
        train: TrainConfig {
            batch_size: 4,
            steps,
            learning_rate: 1e-3,
            seed: 5,
            checkpoint_every: 4,
            keep_checkpoints: 10,
            val_max_samples: 0,
            ..TrainConfig::default()
        },
        data: DataConfig { shuffle_buffer: 6, open_shards: 2, prefetch: 8, ..DataConfig::default() },
    }
}

pub fn options(cfg: SrConfig, shards: &Path, out: &Path) -> TrainOptions {
    TrainOptions { config: cfg, run: RunOptions::new(shards, out) }
}

/// Collects every float parameter and running statistic, in visiting order.
pub struct Collect(pub Vec<f32>);
impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.extend(param.val().into_data().try_to_vec::<f32>().unwrap());
    }
}

pub fn weights<M: Module>(m: &M) -> Vec<f32> {
    let mut c = Collect(Vec::new());
    m.visit(&mut c);
    c.0
}

pub fn input(r: usize, device: &Device) -> Tensor<4> {
    let v: Vec<f32> = (0..2 * 3 * r * r).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
    Tensor::from_data(TensorData::new(v, [2, 3, r, r]), device)
}

pub fn outputs(m: &SrNet, r: usize) -> Vec<f32> {
    let device = m.head.weight.device();
    m.forward(input(r, &device)).into_data().try_to_vec::<f32>().unwrap()
}

pub fn load_latest(run: &Path, cfg: &SrConfig) -> SrNet {
    let dir = rdsr_train::engine::checkpoint::latest(run).unwrap().unwrap();
    rdsr_train::engine::checkpoint::load_model(&dir, SrNet::new(&cfg.model, &Device::flex())).unwrap()
}

/// A tiny SR-Net run at `resolution` (`steps` steps on `shards`, L1 terms
/// only) in `out`: the frozen SR-Net of the SD tests.
pub fn tiny_sr_run(shards: &Path, out: &Path, resolution: usize) -> PathBuf {
    tiny_sr_run_steps(shards, out, resolution, 2)
}

pub fn tiny_sr_run_steps(shards: &Path, out: &Path, resolution: usize, steps: usize) -> PathBuf {
    let mut cfg = tiny_config(resolution, steps);
    cfg.train.checkpoint_every = 0;
    cfg.loss.perceptual_weight = 0.0;
    rdsr_train::tasks::sr::train(&options(cfg, shards, out)).unwrap();
    out.to_path_buf()
}

pub const OBJECTS: [(&str, &str, usize); 4] =
    [("cat-a", "train", 7), ("cat-b", "train", 6), ("dog-c", "train", 5), ("dog-d", "val", 5)];

/// Each float parameter's gradient, in visiting order (absent: empty).
pub struct Grads<'a>(&'a GradientsParams, Vec<Vec<f32>>);
impl ModuleVisitor for Grads<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let g = self.0.get::<D>(param.id).map(|t| t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap());
        self.1.push(g.unwrap_or_default());
    }
}

pub fn grads_of<M: Module>(m: &M, g: &GradientsParams) -> Vec<Vec<f32>> {
    let mut v = Grads(g, Vec::new());
    m.visit(&mut v);
    v.1
}

/// |a - b| / |b|, the Euclidean norms over every parameter.
pub fn rel_l2(a: &[Vec<f32>], b: &[Vec<f32>]) -> f64 {
    let (mut d, mut s) = (0f64, 0f64);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(y) {
            d += ((p - q) as f64).powi(2);
            s += (*q as f64).powi(2);
        }
    }
    (d / s.max(1e-300)).sqrt()
}
