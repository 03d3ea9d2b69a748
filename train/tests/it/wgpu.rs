//! Training on a GPU backend: 3 SR-Net steps and 2 mesh-generator steps of
//! the small presets (`configs/sr-small.toml`, `configs/sd-small.toml`) on
//! Burn's wgpu backend, on whatever Vulkan driver the machine has (Mesa's
//! software lavapipe, `mesa-vulkan-drivers`, where there is no GPU),
//! against the same steps on flex: every step's loss within 1e-4
//! (relative). Both runs draw their weights on the host (the same seed gives
//! the same weights on every backend), so only the arithmetic differs.
//! Built with the `wgpu` feature only (`make test-wgpu`); without a Vulkan
//! adapter it says so and skips, or fails under `RDSR_REQUIRE_ALL=1`. Alone
//! in its process (tests/support/alone.rs): Burn's device RNG is
//! process-wide.

use crate::common;

use burn::nn::conv::Conv2dConfig;
use burn::nn::{BatchNormConfig, PaddingConfig2d};
use burn::optim::GradientsParams;
use burn::tensor::activation::relu;
use burn::tensor::module::max_pool2d;
use burn::tensor::ops::MaxPoolOptions;
use burn::tensor::{Device, Tensor, TensorData};
use common::{grads_of, rel_l2};
use rdsr_train::backend::Backend;
use rdsr_train::data::{Batches, EpochStream, Split, StreamOptions};
use rdsr_train::engine::run::RunOptions;
use rdsr_train::engine::{draw_device, on_device, Task};
use rdsr_train::tasks::sd::{self, SdConfig, SdOptions};
use rdsr_train::tasks::sr::{self, SrConfig, SrTask};
use std::path::{Path, PathBuf};

const SR_STEPS: usize = 3;
const SD_STEPS: usize = 2;
const TOLERANCE: f64 = 1e-4;

/// Whether wgpu finds an adapter and runs a kernel on it (a missing driver
/// panics inside Burn, which is caught here).
fn wgpu_runs() -> Result<(), String> {
    std::panic::catch_unwind(|| {
        let d = Backend::Wgpu.device();
        let t = Tensor::<1>::from_floats([1.0, 2.0, 3.0], &d);
        t.sum().into_scalar::<f32>()
    })
    .map_err(|e| {
        e.downcast_ref::<String>()
            .cloned()
            .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
    .and_then(|s| if s == 6.0 { Ok(()) } else { Err(format!("1 + 2 + 3 gave {s}")) })
}

/// The loss column of a run's `steps.csv`.
fn losses(run: &Path) -> Vec<f64> {
    std::fs::read_to_string(run.join("steps.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect()
}

/// Every step's loss of the two runs, printed; the steps whose relative
/// difference is over [`TOLERANCE`], as messages.
fn compare_losses(what: &str, flex: &Path, wgpu: &Path, steps: usize) -> Vec<String> {
    let (a, b) = (losses(flex), losses(wgpu));
    assert_eq!((a.len(), b.len()), (steps, steps), "{what}: steps.csv rows");
    let mut bad = Vec::new();
    for (i, (a, b)) in a.iter().zip(&b).enumerate() {
        let rel = (a - b).abs() / a.abs().max(1e-12);
        eprintln!("{what} step {}: flex {a:.7}, wgpu {b:.7} (relative {rel:.1e})", i + 1);
        if rel > TOLERANCE {
            bad.push(format!("{what} step {}: flex {a}, wgpu {b}: relative {rel:.2e} > {TOLERANCE:e}", i + 1));
        }
    }
    bad
}

/// SR-Net's loss and gradients of one batch from the run's initial
/// weights on `backend`: the loss, and every parameter's gradient.
fn sr_gradients(cfg: &SrConfig, shards: &Path, backend: Backend) -> (f64, Vec<Vec<f32>>) {
    let task = SrTask::new(cfg.clone());
    let ad = backend.device().autodiff();
    draw_device(&ad).seed(cfg.train.seed);
    let init = task.init(&ad).unwrap();
    let split = Split::open(shards, "train").unwrap();
    let r = cfg.model.resolution;
    let opts = StreamOptions::new(&cfg.data, r, cfg.train.seed, false);
    let batch = Batches::new(EpochStream::start(&split, &opts, 0, 0), cfg.train.batch_size, r).next().unwrap().unwrap();
    let (loss, terms) = task.step(&init.model, &init.frozen, &batch).unwrap();
    (terms.total(), grads_of(&init.model, &GradientsParams::from_grads(loss.backward(), &init.model)))
}

/// The share of gradient entries whose sign differs: Adam's first update is
/// `lr * g / (|g| + eps)`, about `lr * sign(g)`, so each of them moves its
/// weight by `2 lr` between the backends, however small `g` is.
fn sign_flips(a: &[Vec<f32>], b: &[Vec<f32>]) -> (usize, usize) {
    let pairs = a.iter().flatten().zip(b.iter().flatten());
    let n = a.iter().map(Vec::len).sum();
    (pairs.filter(|(x, y)| (x.signum() != y.signum()) && (**x != 0.0 || **y != 0.0)).count(), n)
}

fn preset(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs").join(name)
}

/// A deterministic input of `shape` in [0, 1) on `device`.
fn ramp(shape: [usize; 4], device: &Device) -> Tensor<4> {
    let n: usize = shape.iter().product();
    let v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1000) as f32 / 1000.0).collect();
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// `sum(w * y)` for fixed weights `w` in [-0.5, 0.5): a scalar whose
/// gradient reaches every entry of `y` with a different weight.
fn weighted_sum(y: Tensor<4>) -> Tensor<1> {
    let dims = y.dims();
    let m: usize = dims.iter().product();
    let w: Vec<f32> = (0..m).map(|i| ((i * 104729) % 997) as f32 / 997.0 - 0.5).collect();
    let w = Tensor::<4>::from_data(TensorData::new(w, dims), &y.device());
    (y * w).sum()
}

/// Values and the gradient of [`weighted_sum`]`(f(x))` with respect to `x` on `device`.
fn value_and_gradient(f: impl Fn(Tensor<4>) -> Tensor<4>, shape: [usize; 4], device: &Device) -> (Vec<f32>, Vec<f32>) {
    let x = ramp(shape, device).require_grad();
    let y = f(x.clone());
    let g = weighted_sum(y.clone()).backward();
    let gx = x.grad(&g).unwrap();
    (y.into_data().try_to_vec::<f32>().unwrap(), gx.into_data().try_to_vec::<f32>().unwrap())
}

fn worst(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter().zip(b).map(|(a, b)| (a - b).abs() / (1.0 + b.abs())).fold(0.0, f32::max)
}

/// The U-Nets' up-sampling on wgpu (its separable form) against flex's
/// `interpolate`, forward and backward, within 1e-5.
#[test]
fn upsample2_on_wgpu_matches_flex() {
    if let Err(why) = wgpu_runs() {
        crate::skip::skip(&format!("wgpu finds no usable adapter ({why})"));
        return;
    }
    use rdsr_train::nets::unet::upsample2;
    let shape = [2, 3, 8, 6];
    let (y_flex, g_flex) = value_and_gradient(upsample2, shape, &Backend::Flex.device().autodiff());
    let (y_wgpu, g_wgpu) = value_and_gradient(upsample2, shape, &Backend::Wgpu.device().autodiff());
    let (dy, dg) = (worst(&y_wgpu, &y_flex), worst(&g_wgpu, &g_flex));
    eprintln!("upsample2 wgpu vs flex: forward {dy:.1e}, backward {dg:.1e}");
    assert!(dy <= 1e-5 && dg <= 1e-5, "upsample2 on wgpu: forward {dy:e}, backward {dg:e}");
}

#[test]
fn small_presets_train_on_wgpu_like_on_flex() {
    if crate::alone::rerun_alone(module_path!(), "small_presets_train_on_wgpu_like_on_flex") {
        return;
    }
    if let Err(why) = wgpu_runs() {
        crate::skip::skip(&format!(
            "wgpu finds no usable adapter ({why}); install a Vulkan driver (Debian: mesa-vulkan-drivers)"
        ));
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rendered = common::render_example(&dir.path().join("render"), "blob", "lumpy");
    let keys: Vec<String> = [0, 5, 10, 14, 19, 23, 28, 33].iter().map(|v| format!("blob-lumpy_l0_v{v:02}")).collect();
    let shards = common::repack(&rendered, &keys, dir.path());
    std::os::unix::fs::symlink(dir.path().join("render/prep"), dir.path().join("prep")).unwrap();

    // SR-Net: the small preset, validation (and a checkpoint) at the end only.
    let mut cfg = SrConfig::read(&preset("sr-small.toml")).unwrap();
    cfg.train.steps = SR_STEPS;
    cfg.train.checkpoint_every = 0;
    cfg.train.validate_every = 1000;
    cfg.train.val_max_samples = 8;
    // One batch's loss and gradients (the forward and the backward alone).
    let (loss_flex, g_flex) = sr_gradients(&cfg, &shards, Backend::Flex);
    let (loss_wgpu, g_wgpu) = sr_gradients(&cfg, &shards, Backend::Wgpu);
    let d_loss = (loss_flex - loss_wgpu).abs() / loss_flex.abs();
    let d_grad = rel_l2(&g_wgpu, &g_flex);
    let (flips, entries) = sign_flips(&g_wgpu, &g_flex);
    eprintln!(
        "SR-Net, one batch: loss flex {loss_flex:.7}, wgpu {loss_wgpu:.7} (relative {d_loss:.1e}); gradients \
         relative L2 {d_grad:.2e}, {flips} of {entries} entries with another sign"
    );
    let mut bad = Vec::new();
    if d_loss > 1e-6 {
        bad.push(format!("SR-Net one batch: loss relative {d_loss:.2e} > 1e-6"));
    }
    if d_grad > TOLERANCE {
        bad.push(format!("SR-Net one batch: gradients relative L2 {d_grad:.2e} > {TOLERANCE:e}"));
    }

    let sr_run = |backend: Backend| {
        let out = dir.path().join(format!("sr-{}", backend.name()));
        let mut run = RunOptions::new(&shards, &out);
        run.backend = backend;
        sr::train(&sr::TrainOptions { config: cfg.clone(), run }).unwrap();
        out
    };
    let (sr_flex, sr_wgpu) = (sr_run(Backend::Flex), sr_run(Backend::Wgpu));
    bad.extend(compare_losses("SR-Net", &sr_flex, &sr_wgpu, SR_STEPS));

    // The mesh generator on flex's SR-Net (frozen), both backends.
    let mut cfg = SdConfig::read(&preset("sd-small.toml")).unwrap();
    cfg.train.steps = SD_STEPS;
    cfg.train.batch_size = 4;
    cfg.train.checkpoint_every = 0;
    cfg.train.validate_every = 1000;
    cfg.train.val_max_samples = 4;
    let sd_run = |backend: Backend| {
        let out = dir.path().join(format!("sd-{}", backend.name()));
        let mut run = RunOptions::new(&shards, &out);
        run.backend = backend;
        sd::train(&SdOptions { config: cfg.clone(), sr_run: Some(sr_flex.clone()), run }).unwrap();
        out
    };
    let (sd_flex, sd_wgpu) = (sd_run(Backend::Flex), sd_run(Backend::Wgpu));
    bad.extend(compare_losses("mesh generator", &sd_flex, &sd_wgpu, SD_STEPS));
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The ops under the U-Nets, one at a time on wgpu against flex: max-pool
/// (also with ties), conv, BatchNorm and ReLU, forward and the input's
/// gradient, within 1e-6; then conv + BatchNorm's weight gradients, within
/// 1e-4 (relative L2; BatchNorm's backward subtracts means, and its
/// cancellation leaves about 1e-5). Narrows down the training test's gap.
#[test]
fn single_ops_on_wgpu_match_flex() {
    if let Err(why) = wgpu_runs() {
        crate::skip::skip(&format!("wgpu finds no usable adapter ({why})"));
        return;
    }
    let shape = [2, 4, 8, 8];
    for name in ["max-pool", "max-pool with ties", "conv", "BatchNorm", "ReLU"] {
        let run = |d: &Device| {
            let host = draw_device(d);
            host.seed(3);
            let conv = on_device(
                Conv2dConfig::new([4, 5], [3, 3]).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1)).init(&host),
                d,
            );
            let bn = on_device(BatchNormConfig::new(4).init(&host), d);
            let pool = |x: Tensor<4>| max_pool2d(x, MaxPoolOptions::new([2, 2]));
            value_and_gradient(
                |x| match name {
                    "max-pool" => pool(x),
                    // Quarters only: windows with equal values.
                    "max-pool with ties" => pool((x * 4.0).round() / 4.0),
                    "conv" => conv.forward(x),
                    "BatchNorm" => bn.forward(x),
                    _ => relu(x - 0.5),
                },
                shape,
                d,
            )
        };
        let (a, ga) = run(&Backend::Flex.device().autodiff());
        let (b, gb) = run(&Backend::Wgpu.device().autodiff());
        let (f, g) = (worst(&b, &a), worst(&gb, &ga));
        eprintln!("{name}: forward {f:.1e}, input gradient {g:.1e}");
        assert!(f <= 1e-6 && g <= 1e-6, "{name} on wgpu: forward {f:e}, input gradient {g:e}");
    }
    weight_gradients_on_wgpu_match_flex();
}

/// Conv (with and without bias) + BatchNorm: the conv weight's and
/// BatchNorm's scale's gradients on wgpu against flex.
fn weight_gradients_on_wgpu_match_flex() {
    let shape = [8, 8, 16, 16];
    for bias in [false, true] {
        let run = |d: &Device| {
            let host = draw_device(d);
            host.seed(3);
            let conv =
                Conv2dConfig::new([8, 16], [3, 3]).with_bias(bias).with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1));
            let conv = on_device(conv.init(&host), d);
            let bn = on_device(BatchNormConfig::new(16).init(&host), d);
            let g = weighted_sum(bn.forward(conv.forward(ramp(shape, d)))).backward();
            let gw = conv.weight.val().grad(&g).unwrap().into_data().try_to_vec::<f32>().unwrap();
            let gb = bn.gamma.val().grad(&g).unwrap().into_data().try_to_vec::<f32>().unwrap();
            (vec![gw], vec![gb])
        };
        let (a, ga) = run(&Backend::Flex.device().autodiff());
        let (b, gb) = run(&Backend::Wgpu.device().autodiff());
        let (dw, dg) = (rel_l2(&b, &a), rel_l2(&gb, &ga));
        eprintln!("conv (bias {bias}) + BatchNorm: weight gradient {dw:.1e}, scale gradient {dg:.1e} (relative L2)");
        assert!(dw <= 1e-4 && dg <= 1e-4, "conv + BatchNorm on wgpu: weight gradient {dw:e}, scale {dg:e}");
    }
}
