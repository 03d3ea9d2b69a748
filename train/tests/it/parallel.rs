//! Data-parallel training (`--devices`, `--nodes`) on the flex backend:
//! - BatchNorm is per device: the gradient of 2 replicas is the mean of the
//!   two halves' gradients, each computed alone with its own statistics;
//! - 2 replicas train like 1 with the same global batch, within a stated
//!   tolerance (the per-device BatchNorm statistics are the one difference);
//!   they are deterministic, and run.json records them;
//! - two processes on loopback (burn-collective's global level, through
//!   `rdsr-train orchestrator`) give the 2 in-process replicas' weights bit
//!   for bit.
//!
//! Alone in its process (tests/support/alone.rs): Burn's device RNG is process-wide.

use crate::common;

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor};
use common::*;
use rdsr_train::data::{Batches, EpochStream, Split, StreamOptions};
use rdsr_train::engine::parallel::{Parallel, Replicas};
use rdsr_train::engine::Task;
use rdsr_train::tasks::sr::{train, SrConfig, SrTask};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The trainable parameters only: every float but BatchNorm's running statistics.
struct Trainable(Vec<String>, Vec<f32>);
impl ModuleVisitor for Trainable {
    fn enter_module(&mut self, name: &str, _container: &str) {
        self.0.push(name.to_string());
    }
    fn exit_module(&mut self, _name: &str, _container: &str) {
        self.0.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if !self.0.last().is_some_and(|n| n.starts_with("running_")) {
            self.1.extend(param.val().into_data().convert::<f32>().try_to_vec::<f32>().unwrap());
        }
    }
}

fn trainable<M: Module>(m: &M) -> Vec<f32> {
    let mut v = Trainable(Vec::new(), Vec::new());
    m.visit(&mut v);
    v.1
}

/// max |a - b| over max |b|, over every parameter.
fn rel_diff(a: &[Vec<f32>], b: &[Vec<f32>]) -> f64 {
    let (mut d, mut s) = (0f64, 0f64);
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x.len(), y.len());
        for (p, q) in x.iter().zip(y) {
            d = d.max((p - q).abs() as f64);
            s = s.max(q.abs() as f64);
        }
    }
    d / s.max(1e-30)
}

fn config(steps: usize) -> SrConfig {
    let mut cfg = tiny_config(16, steps);
    cfg.train.checkpoint_every = 0;
    cfg.loss.perceptual_weight = 0.0;
    cfg
}

fn run(cfg: &SrConfig, shards: &Path, out: &Path, devices: usize) -> Vec<f32> {
    let mut o = options(cfg.clone(), shards, out);
    o.run.parallel = Parallel { devices, ..Parallel::default() };
    let t = Instant::now();
    let s = train(&o).unwrap();
    eprintln!("{devices} replica(s): {} steps in {:.2} s", s.steps, t.elapsed().as_secs_f64());
    weights(&load_latest(out, cfg))
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Kills the child when dropped (the orchestrator runs until killed).
struct Killed(Child);
impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn data_parallel_replicas_local_and_over_loopback() {
    if crate::alone::rerun_alone(module_path!(), "data_parallel_replicas_local_and_over_loopback") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shards = synthetic_shards(dir.path(), &OBJECTS, 32, true);

    // 1. Per-device BatchNorm: 2 replicas' gradient = the mean of the halves' alone.
    let cfg = config(4);
    let task = SrTask::new(cfg.clone());
    let device = Device::flex().autodiff();
    device.seed(cfg.train.seed);
    let init = task.init(&device).unwrap();
    let w0 = weights(&init.model);
    let split = Split::open(&shards, "train").unwrap();
    let opts = StreamOptions::new(&cfg.data, 16, cfg.train.seed, false);
    let mut batch = Batches::new(EpochStream::start(&split, &opts, 0, 0), 4, 16).next().unwrap().unwrap();
    // Halves with clearly different statistics: the second half's normal
    // maps dimmed to a quarter. Per-device BatchNorm then normalises each
    // half by its own mean and variance, the whole batch by their mixture,
    // and the gradients differ by far more than any CPU's rounding.
    let per = 3 * 16 * 16;
    batch.normal[2 * per..].iter_mut().for_each(|v| *v *= 0.25);
    let replicas = Replicas::start(&Parallel { devices: 2, ..Parallel::default() }, Device::flex()).unwrap();
    let (g2, terms2) = replicas.gradients(&task, &init.frozen, &init.model, &batch).unwrap();
    drop(replicas);
    let parallel = grads_of(&init.model, &g2);
    let halves: Vec<Vec<Vec<f32>>> = batch
        .split(2)
        .iter()
        .map(|h| {
            let (loss, _) = task.step(&init.model, &init.frozen, h).unwrap();
            grads_of(&init.model, &GradientsParams::from_grads(loss.backward(), &init.model))
        })
        .collect();
    let mean: Vec<Vec<f32>> =
        halves[0].iter().zip(&halves[1]).map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x + y) / 2.0).collect()).collect();
    let (loss, terms1) = task.step(&init.model, &init.frozen, &batch).unwrap();
    let whole = grads_of(&init.model, &GradientsParams::from_grads(loss.backward(), &init.model));
    let (d_halves, d_whole) = (rel_l2(&parallel, &mean), rel_l2(&parallel, &whole));
    eprintln!("2 replicas vs the halves' mean: {d_halves:.2e}; vs the whole batch on one: {d_whole:.2e} (relative L2)");
    // Rounding alone gives about 1e-6 (the order of the sums differs); the
    // replicas compute exactly the halves, so they agree far closer than that.
    assert!(d_halves < 1e-5, "the replicas' gradient is not the mean of the halves': {d_halves:.2e}");
    // The effect itself: per-half statistics give another gradient, by a
    // sizeable fraction of it, 10^4 times rounding's 1e-6.
    assert!(d_whole > 1e-2, "BatchNorm made no difference: {d_whole:.2e}");
    // The loss terms of the batch: the same samples, so close to the whole batch's.
    assert_eq!(terms2.0.len(), terms1.0.len());
    assert_eq!(terms2.0[0].1, 4);

    // 2. Training: 2 replicas against 1 with the same global batch of 4.
    let cfg = config(6);
    let one = run(&cfg, &shards, &dir.path().join("one"), 1);
    let two = run(&cfg, &shards, &dir.path().join("two"), 2);
    let again = run(&cfg, &shards, &dir.path().join("two-again"), 2);
    assert!(two.iter().zip(&again).all(|(a, b)| a.to_bits() == b.to_bits()), "2 replicas are not deterministic");
    // How far 2 replicas end from 1, against how far training moved the weights.
    let norm = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| ((x - y) as f64).powi(2)).sum::<f64>().sqrt();
    let d = norm(&two, &one) / norm(&one, &w0);
    eprintln!(
        "weights after 6 steps, 2 replicas vs 1: |w2 - w1| / |w1 - w0| = {d:.2e} (max |w2 - w1| / max |w1| = {:.2e})",
        rel_diff(&[two.clone()], &[one.clone()])
    );
    // Stated tolerance: 10% of the distance trained. Adam steps by about lr
    // whatever a gradient's size, and the biases of the convolutions before
    // a BatchNorm have no true gradient (the normalisation removes them):
    // they move by the sign of float noise, which per-device statistics
    // change. The networks' outputs, which those biases do not reach, agree
    // far closer.
    assert!(d < 0.1, "2 replicas drift from 1 by {d:.2e} of the distance trained");
    let (m1, m2) = (load_latest(&dir.path().join("one"), &cfg), load_latest(&dir.path().join("two"), &cfg));
    let (o1, o2) = (outputs(&m1, 16), outputs(&m2, 16));
    let od = rel_diff(&[o2], &[o1]);
    eprintln!("outputs after 6 steps, 2 replicas vs 1: max |diff| / max |out| = {od:.2e}");
    assert!(od < 1e-2, "the outputs of 2 replicas differ from 1's by {od:.2e}");
    let info: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("two/run.json")).unwrap()).unwrap();
    assert_eq!(info["parallel"]["devices"], 2);
    // A batch that does not split is refused.
    let mut o = options(config(2), &shards, &dir.path().join("odd"));
    o.run.parallel = Parallel { devices: 3, ..Parallel::default() };
    let e = train(&o).unwrap_err().to_string();
    assert!(e.contains("does not split into 3 equal shares"), "{e}");

    // 3. Two processes, one replica each, over loopback: burn-collective's global level.
    let bin = env!("CARGO_BIN_EXE_rdsr-train");
    let config_path = dir.path().join("tiny.toml");
    std::fs::write(&config_path, toml::to_string(&cfg).unwrap()).unwrap();
    let port = free_port();
    let _orchestrator = Killed(Command::new(bin).args(["orchestrator", "--port", &port.to_string()]).spawn().unwrap());
    let t = Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(t.elapsed() < Duration::from_secs(30), "the orchestrator did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    let outs: Vec<PathBuf> = (0..2).map(|r| dir.path().join(format!("node{r}"))).collect();
    let t = Instant::now();
    let nodes: Vec<Killed> = (0..2)
        .map(|r| {
            let data = free_port();
            Killed(
                Command::new(bin)
                    .args(["sr", "--config"])
                    .arg(&config_path)
                    .arg("--shards")
                    .arg(&shards)
                    .arg("--out")
                    .arg(&outs[r])
                    .args(["--quiet", "--nodes", "2", "--node-rank", &r.to_string()])
                    .args(["--orchestrator", &format!("ws://127.0.0.1:{port}")])
                    .args(["--node-address", &format!("ws://127.0.0.1:{data}"), "--data-port", &data.to_string()])
                    .spawn()
                    .unwrap(),
            )
        })
        .collect();
    for mut n in nodes {
        loop {
            if let Some(status) = n.0.try_wait().unwrap() {
                assert!(status.success(), "a node failed: {status}");
                break;
            }
            assert!(t.elapsed() < Duration::from_secs(300), "the nodes did not finish");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    eprintln!("2 nodes: {:.2} s", t.elapsed().as_secs_f64());
    // The trainable weights are the same bits everywhere; BatchNorm's running
    // statistics are each node's own (averaged over a process's replicas only).
    let w: Vec<Vec<f32>> = outs.iter().map(|o| trainable(&load_latest(o, &cfg))).collect();
    let local = trainable(&load_latest(&dir.path().join("two"), &cfg));
    let same = |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(w[0].len() < two.len(), "no running statistics were left out");
    assert!(same(&w[0], &w[1]), "the two nodes' weights differ");
    assert!(same(&w[0], &local), "2 nodes differ from 2 replicas in one process");
}
