mod common;
use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use rdsr_train::backend::Backend;
use rdsr_train::config::*;
use rdsr_train::trainer::{train, TrainOptions};
use rdsr_train::unet::SrNet;
struct Collect(Vec<f32>);
impl ModuleVisitor for Collect {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.0.extend(param.val().into_data().try_to_vec::<f32>().unwrap());
    }
}
#[test]
fn det() {
    let dir = tempfile::tempdir().unwrap();
    let shards = common::synthetic_shards(dir.path(), &[("cat-a", "train", 7), ("cat-b", "train", 6), ("dog-c", "train", 5), ("dog-d", "val", 5)], 32, true);
    let cfg = SrConfig {
        model: ModelConfig { resolution: 16, encoder_widths: vec![4, 8, 8, 8, 8], decoder_widths: vec![8, 8, 4, 4], batch_norm_momentum: 0.1 },
        loss: LossConfig { perceptual_weight: std::env::var("PW").map(|v| v.parse().unwrap()).unwrap_or(3.0), ..Default::default() },
        train: TrainConfig { batch_size: 4, steps: 6, learning_rate: 1e-3, seed: 5, checkpoint_every: 0, ..TrainConfig::default() },
        data: DataConfig { shuffle_buffer: 6, open_shards: 2, prefetch: 8, ..DataConfig::default() },
    };
    let mut w = Vec::new();
    for k in 0..2 {
        let out = dir.path().join(format!("r{k}"));
        let mut o = TrainOptions { config: cfg.clone(), shards: shards.clone(), out: out.clone(), resume: false, skip_corrupt: false, backend: Backend::Flex, stop_after: None, progress: false };
        if k == 1 { o.stop_after = Some(2); train(&o).unwrap(); o.resume = true; o.stop_after = None; }
        train(&o).unwrap();
        let d = rdsr_train::checkpoint::latest(&out).unwrap().unwrap();
        let m = rdsr_train::checkpoint::load_model(&d, SrNet::new(&cfg.model, &Device::flex())).unwrap();
        let mut c = Collect(Vec::new());
        m.visit(&mut c);
        w.push(c.0);
        eprintln!("{}", std::fs::read_to_string(out.join("steps.csv")).unwrap());
    }
    let diff = w[0].iter().zip(&w[1]).filter(|(a, b)| a.to_bits() != b.to_bits()).count();
    eprintln!("differing {diff} of {}", w[0].len());
    assert_eq!(diff, 0);
}
