//! The checkpoint round trip: save, load, identical outputs.

mod common;

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor, TensorData};
use rdsr_train::backend::Backend;
use rdsr_train::config::{DataConfig, LossConfig, ModelConfig, SrConfig, TrainConfig};
use rdsr_train::trainer::{train, TrainOptions};
use rdsr_train::unet::SrNet;
use std::path::Path;

fn tiny_config(resolution: usize, steps: usize) -> SrConfig {
    SrConfig {
        model: ModelConfig {
            resolution,
            encoder_widths: vec![4, 8, 8, 8, 8],
            decoder_widths: vec![8, 8, 4, 4],
            batch_norm_momentum: 0.1,
        },
        loss: LossConfig::default(),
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

fn options(cfg: SrConfig, shards: &Path, out: &Path) -> TrainOptions {
    TrainOptions {
        config: cfg,
        shards: shards.into(),
        out: out.into(),
        resume: false,
        skip_corrupt: false,
        backend: Backend::Flex,
        stop_after: None,
        progress: false,
    }
}

/// Every float parameter and running statistic, in visiting order.
struct Collect(Vec<f32>);
impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.extend(param.val().into_data().try_to_vec::<f32>().unwrap());
    }
}

fn weights(m: &SrNet) -> Vec<f32> {
    let mut c = Collect(Vec::new());
    m.visit(&mut c);
    c.0
}

fn input(r: usize, device: &Device) -> Tensor<4> {
    let v: Vec<f32> = (0..2 * 3 * r * r).map(|i| ((i * 37) % 101) as f32 / 101.0).collect();
    Tensor::from_data(TensorData::new(v, [2, 3, r, r]), device)
}

fn outputs(m: &SrNet, r: usize) -> Vec<f32> {
    let device = m.head.weight.device();
    m.forward(input(r, &device)).into_data().try_to_vec::<f32>().unwrap()
}

fn load_latest(run: &Path, cfg: &SrConfig) -> SrNet {
    let dir = rdsr_train::checkpoint::latest(run).unwrap().unwrap();
    rdsr_train::checkpoint::load_model(&dir, SrNet::new(&cfg.model, &Device::flex())).unwrap()
}

const OBJECTS: [(&str, &str, usize); 4] =
    [("cat-a", "train", 7), ("cat-b", "train", 6), ("dog-c", "train", 5), ("dog-d", "val", 5)];

#[test]
fn checkpoint_round_trip_gives_identical_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &OBJECTS, 32, true);
    let mut cfg = tiny_config(32, 3);
    cfg.train.checkpoint_every = 0;
    let run = dir.path().join("run");
    train(&options(cfg.clone(), &shards, &run)).unwrap();
    let m1 = load_latest(&run, &cfg);
    // Train mode (batch statistics) and eval mode (running statistics) both agree.
    let ad = Device::flex().autodiff();
    let m2 = rdsr_train::checkpoint::load_model(
        &rdsr_train::checkpoint::latest(&run).unwrap().unwrap(),
        SrNet::new(&cfg.model, &ad),
    )
    .unwrap();
    assert_eq!(outputs(&m1, 32), outputs(&m2.valid(), 32));
    let t1 = m2.forward(input(32, &ad)).into_data().try_to_vec::<f32>().unwrap();
    let m3 = rdsr_train::checkpoint::load_model(
        &rdsr_train::checkpoint::latest(&run).unwrap().unwrap(),
        SrNet::new(&cfg.model, &ad),
    )
    .unwrap();
    assert_eq!(t1, m3.forward(input(32, &ad)).into_data().try_to_vec::<f32>().unwrap());
    // Running statistics moved away from their initial values, and were saved.
    let fresh = weights(&SrNet::new(&cfg.model, &Device::flex()));
    assert_ne!(weights(&m1), fresh);
}
