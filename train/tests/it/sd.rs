//! The mesh generator (`rdsr-train sd`): block shapes and parameter counts,
//! which parameters each loss reaches (and that the frozen SR-Net, VGG16
//! and the confidence net's other paths get nothing), the SR-Net resolution
//! check, and a short run's folder.

use crate::common;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Gradients, Tensor};
use common::*;
use rdsr_train::data::{Batches, EpochStream, HostBatch, Split, StreamOptions};
use rdsr_train::engine::Task;
use rdsr_train::losses::sd::Variant;
use rdsr_train::nets::resnet::{ResNet, ResNetConfig};
use rdsr_train::nets::sdnet::{SdNet, SdNetConfig};
use rdsr_train::tasks::sd::{SdConfig, SdModel, SdTask};
use std::path::{Path, PathBuf};

fn small_config() -> SdConfig {
    let mut cfg = SdConfig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sd-small.toml")).unwrap();
    cfg.train.batch_size = 2;
    cfg.model.template_level = 2;
    cfg
}

/// Per parameter (in visiting order): its shape and the largest |gradient| (None: no gradient).
struct GradCollect<'a> {
    grads: &'a Gradients,
    out: Vec<(Vec<usize>, Option<f32>)>,
}
impl ModuleVisitor for GradCollect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let g = t.grad(self.grads).map(|g| g.abs().max().into_scalar::<f32>());
        self.out.push((t.dims().to_vec(), g));
    }
}

fn grads_of<M: Module>(m: &M, grads: &Gradients) -> Vec<(Vec<usize>, Option<f32>)> {
    let mut c = GradCollect { grads, out: Vec::new() };
    m.visit(&mut c);
    c.out
}

fn first_batch(shards: &Path, cfg: &SdConfig) -> HostBatch {
    let split = Split::open(shards, "train").unwrap();
    let mut opts = StreamOptions::new(&cfg.data, cfg.model.resolution, 1, false);
    opts.shuffle = false;
    Batches::new(EpochStream::start(&split, &opts, 0, 0), cfg.train.batch_size, cfg.model.resolution)
        .next()
        .unwrap()
        .unwrap()
}

fn setup(dir: &Path) -> (PathBuf, PathBuf) {
    let shards = synthetic_shards(dir, &[("cat-a", "train", 3), ("cat-b", "val", 2)], 128, true);
    let sr = tiny_sr_run(&shards, &dir.join("sr"), 32);
    (shards, sr)
}

#[test]
fn losses_reach_the_parameters_they_should() {
    let dir = tempfile::tempdir().unwrap();
    let (shards, sr) = setup(dir.path());
    let cfg = small_config();
    let hb = first_batch(&shards, &cfg);
    let ad = Device::flex().autodiff();
    ad.seed(3);
    let task = SdTask::new(cfg.clone(), Some(sr.clone()), dir.path().into());
    let init = task.init(&ad).unwrap();
    let (model, frozen): (SdModel, _) = (init.model, init.frozen);
    let loss = task.loss(&model, &frozen, &hb).unwrap();
    let grads = loss.total.clone().backward();
    // Every trainable parameter of SD-Net, DM-Net and the confidence net.
    for (name, g) in [
        ("sd", grads_of(&model.sd, &grads)),
        ("dm", grads_of(&model.dm, &grads)),
        ("conf", grads_of(model.conf.as_ref().unwrap(), &grads)),
    ] {
        let trainable: Vec<_> = g.iter().filter(|(_, v)| v.is_some()).collect();
        assert!(!trainable.is_empty(), "{name}");
        for (k, (shape, v)) in g.iter().enumerate() {
            // BatchNorm running statistics have no gradient (they are not trained).
            if let Some(v) = v {
                assert!(*v > 0.0, "{name} parameter {k} {shape:?}: zero gradient");
            }
        }
        println!("{name}: {} parameters with a gradient, all non-zero", trainable.len());
    }
    // The frozen networks get none.
    let (sr_net, vgg) = (frozen.sr.as_ref(), frozen.vgg.as_ref());
    for (name, g) in [("SR-Net", grads_of(sr_net.unwrap(), &grads)), ("VGG16", grads_of(vgg.unwrap(), &grads))] {
        assert!(g.iter().all(|(_, v)| v.is_none()), "{name} has a gradient");
    }
    // The confidence net learns only through Eq. 7 (conf_l2, term 2). A
    // backward consumes its graph (BatchNorm's running statistics too): a
    // fresh model (the same weights) and forward per backward.
    let fresh = |task: &SdTask| {
        ad.seed(3);
        task.init(&ad).unwrap().model
    };
    let model = fresh(&task);
    let loss = task.loss(&model, &frozen, &hb).unwrap();
    let without_eq7 = loss.total.clone() - loss.terms[2].clone().unwrap();
    let g = without_eq7.backward();
    let conf = grads_of(model.conf.as_ref().unwrap(), &g);
    assert!(conf.iter().all(|(_, v)| v.is_none_or(|v| v == 0.0)), "the confidence net gets gradient besides Eq. 7");
    let model = fresh(&task);
    let loss = task.loss(&model, &frozen, &hb).unwrap();
    let g7 = loss.terms[2].clone().unwrap().backward();
    assert!(grads_of(model.conf.as_ref().unwrap(), &g7).iter().any(|(_, v)| v.is_some_and(|v| v > 0.0)));
    // The sketch terms reach DM-Net (through the normal map).
    let model = fresh(&task);
    let loss = task.loss(&model, &frozen, &hb).unwrap();
    let gs = loss.terms[4].clone().unwrap().backward();
    assert!(grads_of(&model.dm, &gs).iter().any(|(_, v)| v.is_some_and(|v| v > 0.0)), "Eq. 9 does not reach DM-Net");
}

#[test]
fn every_variant_has_its_terms() {
    let dir = tempfile::tempdir().unwrap();
    let (shards, sr) = setup(dir.path());
    let names = rdsr_train::losses::sd::TERMS;
    for (v, want) in [
        (Variant::Baseline, vec!["iou"]),
        (Variant::Conf, vec!["conf_l2", "conf_iou"]),
        (Variant::Srnet, vec!["iou", "sketch_l1", "perceptual"]),
        (Variant::Nd, vec!["iou", "maps"]),
        (Variant::Full, vec!["conf_l2", "conf_iou", "sketch_l1", "perceptual"]),
    ] {
        let mut cfg = small_config();
        cfg.loss.variant = v;
        let hb = first_batch(&shards, &cfg);
        let ad = Device::flex().autodiff();
        let task = SdTask::new(cfg, Some(sr.clone()), dir.path().into());
        let init = task.init(&ad).unwrap();
        assert_eq!(init.model.conf.is_some(), v.uses_confidence());
        let loss = task.loss(&init.model, &init.frozen, &hb).unwrap();
        let have: Vec<&str> = names.iter().zip(&loss.terms).filter(|(_, t)| t.is_some()).map(|(n, _)| *n).collect();
        let mut expect = vec!["loss"];
        expect.extend(want);
        expect.extend(["laplacian", "edge", "normal_consistency"]);
        let mut e = expect.clone();
        e.sort_by_key(|n| names.iter().position(|m| m == n));
        assert_eq!(have, e, "{v:?}");
        // The total is the weighted sum of the terms.
        let w = |n: &str| match n {
            "sketch_l1" => 10.0,
            "perceptual" => 0.1,
            "laplacian" => 5.0,
            "edge" => 0.2,
            "normal_consistency" => 0.3,
            _ => 1.0,
        };
        let val = |t: &Tensor<1>| t.clone().into_scalar::<f32>() as f64;
        let sum: f64 =
            names.iter().zip(&loss.terms).skip(1).filter_map(|(n, t)| t.as_ref().map(|t| w(n) * val(t))).sum();
        let total = val(&loss.total);
        assert!((sum - total).abs() < 1e-4 * total.abs().max(1.0), "{v:?}: {sum} vs {total}");
    }
}

#[test]
fn the_relative_depth_term_joins_any_variant_and_reaches_sd_net() {
    let dir = tempfile::tempdir().unwrap();
    let (shards, sr) = setup(dir.path());
    let mut cfg = small_config();
    cfg.loss.variant = Variant::Baseline;
    cfg.loss.relative_depth_weight = 3.0;
    let hb = first_batch(&shards, &cfg);
    let ad = Device::flex().autodiff();
    let task = SdTask::new(cfg, Some(sr), dir.path().into());
    let init = task.init(&ad).unwrap();
    let loss = task.loss(&init.model, &init.frozen, &hb).unwrap();
    let names = rdsr_train::losses::sd::TERMS;
    let have: Vec<&str> = names.iter().zip(&loss.terms).filter(|(_, t)| t.is_some()).map(|(n, _)| *n).collect();
    assert_eq!(have, ["loss", "iou", "laplacian", "edge", "normal_consistency", "relative_depth"]);
    let val = |i: usize| loss.terms[i].clone().unwrap().into_scalar::<f32>() as f64;
    assert!(val(10) > 0.0, "the template's depth is not the truth's");
    let sum = val(1) + 5.0 * val(7) + 0.2 * val(8) + 0.3 * val(9) + 3.0 * val(10);
    let total = loss.total.clone().into_scalar::<f32>() as f64;
    assert!((sum - total).abs() < 1e-4 * total.max(1.0), "{sum} vs {total}");
    let g = loss.terms[10].clone().unwrap().backward();
    assert!(grads_of(&init.model.sd, &g).iter().any(|(_, v)| v.is_some_and(|v| v > 0.0)), "no gradient to SD-Net");
}

#[test]
fn sr_net_of_another_resolution_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shards = synthetic_shards(dir.path(), &[("cat-a", "train", 2)], 128, true);
    let sr = tiny_sr_run(&shards, &dir.path().join("sr16"), 16);
    let ad = Device::flex().autodiff();
    let task = SdTask::new(small_config(), Some(sr), dir.path().into());
    let err = task.init(&ad).err().expect("refused").to_string();
    assert!(err.contains("SR-Net was trained at 16x16") && err.contains("renders at 32x32"), "{err}");
    // The variants with SR-Net need one.
    let task = SdTask::new(small_config(), None, dir.path().into());
    assert!(task.init(&ad).err().unwrap().to_string().contains("--sr"));
}

#[test]
fn block_shapes_and_paper_parameter_counts() {
    let device = Device::flex();
    let cfg = small_config();
    let ctx = rdsr_train::tasks::sd::Context::new(&cfg, &device).unwrap();
    let model = SdModel::new(&cfg, &device);
    let sketch = Tensor::<4>::zeros([2, 1, 32, 32], &device);
    let p = ctx.predict(&model, sketch.clone(), sketch.clone().add_scalar(1.0));
    assert_eq!(p.coarse.dims(), [2, 162, 3]);
    assert_eq!(p.verts.dims(), [2, 162, 3]);
    assert_eq!(p.displacement.dims(), [2, 1, 32, 32]);
    assert_eq!(p.confidence.unwrap().dims(), [2, 6, 32, 32]);
    // At the start the mesh is near the template sphere (radius 0.5): the
    // last layers start small.
    let r: Vec<f32> = p.verts.powi_scalar(2).sum_dim(2).sqrt().into_data().try_to_vec().unwrap();
    let worst = r.iter().map(|&x| (x - 0.5).abs()).fold(0.0, f32::max);
    println!("initial mesh: largest distance from the template sphere {worst:.3}");
    assert!(worst < 0.25, "{worst}");
    // Paper sizes: the ResNet-50 trunk has torchvision's 23.5 M parameters.
    let paper = SdConfig::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/sd-paper.toml")).unwrap();
    let trunk = ResNet::new(&ResNetConfig::paper(), &device);
    assert_eq!(trunk.num_trainable_params(), 23_508_032);
    let sd = SdNet::new(&SdNetConfig::paper(), &device);
    let graph = sd.num_params() - trunk.num_params();
    // Three graph convolutions (W0 with bias, W1 without) and the xyz head.
    let want = (2051 * 2048 * 2 + 2048) + 2 * (2048 * 2048 * 2 + 2048) + 2048 * 3 + 3;
    assert_eq!(graph, want);
    let full = SdModel::new(&paper, &device);
    let dm = full.dm.num_params();
    let conf = full.conf.as_ref().unwrap().num_params();
    println!(
        "paper size: ResNet-50 trunk {:.2} M, graph convolutions + head {:.2} M, DM-Net {:.2} M, confidence net {:.2} M",
        trunk.num_trainable_params() as f64 / 1e6,
        graph as f64 / 1e6,
        dm as f64 / 1e6,
        conf as f64 / 1e6
    );
}
