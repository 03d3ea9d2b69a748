//! Data-parallel training (`rdsr-train sr|sd --devices N`, and `--nodes`
//! for several machines): one model replica per device, each with its share
//! of the global batch (`train.batch_size` stays the global batch), their
//! gradients averaged by burn-collective's all-reduce (the local level
//! between the threads of a process, the global level over the network
//! between processes), then one Adam step that leaves every replica equal.
//!
//! BatchNorm is per device: each replica normalises with the statistics of
//! its own share, as PyTorch's DistributedDataParallel does by default. Its
//! running statistics are Burn's `RunningState`, which averages the updates
//! of the threads that made them, so they come out as the mean of the
//! replicas'. With a global batch of 2b the gradients of 2 replicas are the
//! mean of the two halves' gradients, each with its own BatchNorm
//! statistics: `train/tests/it/parallel.rs` checks exactly that.
//!
//! Why a second Burn: burn-collective's last release is 0.21 (Burn 0.22
//! moved collectives into the backends, where only CUDA implements them;
//! Flex, our CPU backend, does not). Its all-reduce runs on Burn 0.21's
//! ndarray backend here, on the gradients copied to the host: on a CPU that
//! is where they are anyway.

use super::{Task, Terms};
use crate::data::HostBatch;
use anyhow::{anyhow, bail, Result};
use burn::module::{Module, ModuleVisitor, Param, ParamId};
use burn::optim::GradientsParams;
use burn::tensor::{Device, Tensor, TensorData};
use burn_backend_collective::ops::FloatTensorOps;
use burn_collective::{CollectiveConfig, PeerId, ReduceOperation};
use serde::{Deserialize, Serialize};

/// The backend burn-collective reduces on (see the module's note).
type Collective = burn_ndarray_collective::NdArray<f32>;

/// How a run is spread (`--devices`, `--nodes`, ...), recorded in `run.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Parallel {
    /// Replicas in this process (one per device; on the CPU, one per thread).
    pub devices: usize,
    /// Processes (nodes) in all; 1 = this process alone.
    pub nodes: u32,
    /// This process's index among them.
    pub rank: u32,
    /// The global orchestrator (`ws://HOST:PORT`, `rdsr-train orchestrator`), when `nodes > 1`.
    pub orchestrator: Option<String>,
    /// This node's address for its peers (`ws://HOST:PORT`) and the port it serves on.
    pub node_address: Option<String>,
    pub data_port: Option<u16>,
}

impl Default for Parallel {
    fn default() -> Self {
        Self { devices: 1, nodes: 1, rank: 0, orchestrator: None, node_address: None, data_port: None }
    }
}

impl Parallel {
    /// Replicas over every node.
    pub fn replicas(&self) -> usize {
        self.devices * self.nodes as usize
    }

    /// Whether there is anything to spread.
    pub fn is_parallel(&self) -> bool {
        self.replicas() > 1
    }

    /// Refuses what cannot run: no replicas, a rank out of range, a global
    /// level without its addresses, a batch that the replicas cannot share.
    pub fn check(&self, batch_size: usize) -> Result<()> {
        if self.devices == 0 || self.nodes == 0 {
            bail!("--devices and --nodes must be at least 1");
        }
        if self.rank >= self.nodes {
            bail!("--node-rank {} is not below --nodes {}", self.rank, self.nodes);
        }
        if self.nodes > 1 && (self.orchestrator.is_none() || self.node_address.is_none() || self.data_port.is_none()) {
            bail!("--nodes {} needs --orchestrator, --node-address and --data-port", self.nodes);
        }
        if batch_size % self.replicas() != 0 {
            bail!(
                "train.batch_size {batch_size} does not split into {} equal shares (--devices {} x --nodes {})",
                self.replicas(),
                self.devices,
                self.nodes
            );
        }
        Ok(())
    }

    fn config(&self) -> Result<CollectiveConfig> {
        let mut c = CollectiveConfig::default().with_num_devices(self.devices);
        if self.nodes > 1 {
            let text = |s: &Option<String>| s.clone().unwrap_or_default();
            c = c
                .with_num_nodes(self.nodes)
                .with_global_address(text(&self.orchestrator).parse().map_err(|e: String| anyhow!(e))?)
                .with_node_address(text(&self.node_address).parse().map_err(|e: String| anyhow!(e))?)
                .with_data_service_port(self.data_port.unwrap_or_default());
        }
        Ok(c)
    }
}

/// The replicas of a session: a thread per replica (the same threads for the
/// whole run, as BatchNorm's running statistics are kept per thread until
/// averaged).
pub struct Replicas {
    pool: rayon::ThreadPool,
    parallel: Parallel,
    config: CollectiveConfig,
    /// Where the averaged gradients go (the backend's device, without autodiff).
    device: Device,
}

/// Keeps burn-communication's per-connection INFO lines off the terminal
/// (it installs its own logger only when there is none).
fn warnings_only() {
    let _ = tracing_subscriber::fmt()
        .with_max_level(tracing_subscriber::filter::LevelFilter::WARN)
        .with_writer(std::io::stderr)
        .try_init();
}

impl Replicas {
    pub fn start(parallel: &Parallel, device: Device) -> Result<Self> {
        warnings_only();
        let config = parallel.config()?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(parallel.devices)
            .thread_name(|k| format!("rdsr-replica-{k}"))
            .build()
            .map_err(|e| anyhow!("replica threads: {e}"))?;
        Ok(Self { pool, parallel: parallel.clone(), config, device })
    }

    /// The averaged gradients of `model` over the replicas' shares of
    /// `batch`, and the batch's loss terms (combined over every replica
    /// of every node).
    pub fn gradients<T: Task>(
        &self,
        task: &T,
        frozen: &T::Frozen,
        model: &T::Model,
        batch: &HostBatch,
    ) -> Result<(GradientsParams, Terms)> {
        let p = &self.parallel;
        let shares = batch.split(p.replicas());
        let first = p.rank as usize * p.devices;
        let mine = &shares[first..first + p.devices];
        let total = batch.len().max(1);
        let results = self.pool.broadcast(|ctx| -> Result<(GradientsParams, Vec<f32>)> {
            let k = ctx.index();
            let share = &mine[k];
            let replica = model.clone();
            let (mut grads, terms) = if share.is_empty() {
                (GradientsParams::new(), Terms::default())
            } else {
                let (loss, terms) = task.step(&replica, frozen, share)?;
                (GradientsParams::from_grads(loss.backward(), &replica), terms)
            };
            // Every replica's gradient counts by its share of the batch.
            let weight = (share.len() * p.replicas()) as f32 / total as f32;
            let mut flat = Flatten { grads: &grads, weight, buffer: Vec::new() };
            replica.visit(&mut flat);
            let mut buffer = flat.buffer;
            buffer.extend(terms_row(&terms, task.terms().len(), p.replicas()));
            let reduced = all_reduce(PeerId((first + k) as u32), buffer, &self.config)?;
            let mut back = Unflatten { grads: &mut grads, buffer: &reduced, at: 0, device: &self.device };
            replica.visit(&mut back);
            let at = back.at;
            Ok((grads, reduced[at..].to_vec()))
        });
        let mut it = results.into_iter();
        let (grads, row) = it.next().expect("at least one replica")?;
        for r in it {
            r?;
        }
        Ok((grads, terms_from_row(&row)))
    }
}

/// The mean of `values` over every replica, by burn-collective. Each
/// all-reduce is a registration of its own: with burn-collective 0.21 the
/// second all-reduce of one registration never completes at the global
/// level (both nodes wait on their peer's download, whatever the strategy;
/// reproduced with 3-float tensors), while a registration a step works and
/// costs a few milliseconds on loopback.
fn all_reduce(peer: PeerId, values: Vec<f32>, config: &CollectiveConfig) -> Result<Vec<f32>> {
    burn_collective::register::<Collective>(peer, Default::default(), config.clone())
        .map_err(|e| anyhow!("burn-collective register: {e:?}"))?;
    let n = values.len();
    let device = Default::default();
    let t = Collective::float_from_data(burn_backend_collective::TensorData::new(values, [n]), &device);
    let r = burn_collective::all_reduce::<Collective>(peer, t, ReduceOperation::Mean)
        .map_err(|e| anyhow!("burn-collective all-reduce: {e:?}"))?;
    let data = futures::executor::block_on(Collective::float_into_data(r))
        .map_err(|e| anyhow!("burn-collective all-reduce result: {e:?}"))?;
    burn_collective::finish_collective::<Collective>(peer).map_err(|e| anyhow!("burn-collective finish: {e:?}"))?;
    data.to_vec::<f32>().map_err(|e| anyhow!("burn-collective all-reduce result: {e:?}"))
}

/// A replica's loss terms as numbers to average: for each term its
/// (mean x count) and its count, scaled so that the mean over replicas is
/// the sum.
fn terms_row(terms: &Terms, n_terms: usize, replicas: usize) -> Vec<f32> {
    let r = replicas as f32;
    (0..n_terms)
        .flat_map(|i| {
            let (mean, count) = terms.0.get(i).copied().unwrap_or((0.0, 0));
            [(mean * count as f64) as f32 * r, count as f32 * r]
        })
        .collect()
}

fn terms_from_row(row: &[f32]) -> Terms {
    Terms(
        row.chunks(2)
            .map(|c| {
                let count = c[1].round() as usize;
                let mean = if count > 0 { c[0] as f64 / c[1] as f64 } else { 0.0 };
                (mean, count)
            })
            .collect(),
    )
}

/// Every float parameter's gradient (zeros where this replica has none),
/// scaled by the replica's weight, then a presence flag a parameter.
struct Flatten<'a> {
    grads: &'a GradientsParams,
    weight: f32,
    buffer: Vec<f32>,
}

impl ModuleVisitor for Flatten<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let n = param.shape().num_elements();
        match self.grads.get::<D>(param.id) {
            Some(g) => {
                let v = g.into_data().convert::<f32>().try_to_vec::<f32>().expect("f32 gradient");
                self.buffer.extend(v.into_iter().map(|x| x * self.weight));
                self.buffer.push(self.weight);
            }
            None => {
                self.buffer.extend(std::iter::repeat_n(0.0, n));
                self.buffer.push(0.0);
            }
        }
    }
}

/// Puts the averaged gradients back (on each gradient's device), leaving
/// out the parameters that no replica had a gradient for, as one replica
/// alone would.
struct Unflatten<'a> {
    grads: &'a mut GradientsParams,
    buffer: &'a [f32],
    at: usize,
    device: &'a Device,
}

impl ModuleVisitor for Unflatten<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let shape = param.shape();
        let n = shape.num_elements();
        let values = &self.buffer[self.at..self.at + n];
        let present = self.buffer[self.at + n] > 0.0;
        self.at += n + 1;
        let id: ParamId = param.id;
        self.grads.remove::<D>(id);
        if present {
            self.grads.register::<D>(id, Tensor::from_data(TensorData::new(values.to_vec(), shape), self.device));
        }
    }
}

/// `rdsr-train orchestrator --port P`: burn-collective's global
/// orchestrator, which the nodes of a multi-node run meet at (until Ctrl-C).
pub fn orchestrator(port: u16) -> Result<()> {
    warnings_only();
    let rt = tokio::runtime::Runtime::new().map_err(|e| anyhow!("tokio: {e}"))?;
    eprintln!("rdsr-train orchestrator: listening on port {port} (ws://HOST:{port}); Ctrl-C stops it");
    rt.block_on(burn_collective::start_global_orchestrator(port));
    Ok(())
}
