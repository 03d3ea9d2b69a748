//! Command line of `rdsr-train`.

use crate::backend::Backend;
use crate::engine::run::RunOptions;
use crate::tasks::sr::{SrConfig, SrModelConfig};
use anyhow::{anyhow, Result};
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "rdsr-train", version, about = "Trains the rdsr networks on WebDataset shards (Burn)")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// SR-Net: normal map -> sketch + silhouette. Without a subcommand, trains.
    Sr(SrCommand),
    /// The mesh generator (SD-Net, DM-Net, confidence net) through the soft
    /// renderer and the frozen SR-Net (Eq. 6-14). Trains.
    Sd(SdArgs),
    /// Fits the template icosphere to one sample's six silhouettes through the
    /// soft renderer; writes fit.obj, fit.csv and fit.png into --out.
    Fit(FitArgs),
    /// Times the mesh generator's training step at a config's sizes on
    /// synthetic inputs (random frozen SR-Net of --sr-config's widths); prints JSON.
    SdBench {
        #[arg(long)]
        config: PathBuf,
        /// The SR-Net config whose widths the frozen SR-Net has (its resolution is the SD config's).
        #[arg(long)]
        sr_config: PathBuf,
        #[arg(long, default_value_t = 12)]
        batch: usize,
        /// Timed steps (after one warm-up step).
        #[arg(long, default_value_t = 3)]
        steps: usize,
        #[arg(long, value_enum, default_value_t = Backend::Flex)]
        backend: Backend,
    },
    /// burn-collective's global orchestrator, which the nodes of a
    /// `--nodes N` run meet at; runs until Ctrl-C.
    Orchestrator {
        #[arg(long, default_value_t = 3000)]
        port: u16,
    },
    /// Writes the template icosphere as an OBJ.
    Template {
        /// Subdivision level (4: the paper's 2562 vertices).
        #[arg(long, default_value_t = 4)]
        level: u32,
        #[arg(long, default_value_t = 0.5)]
        radius: f64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Prints the mesh regularisers (Eq. 12-14) of a mesh with the template's
    /// topology as JSON (the training code's f32 tensor ops).
    Terms {
        /// An OBJ with the template's vertices (moved) and exactly its faces.
        #[arg(long)]
        obj: PathBuf,
        #[arg(long, default_value_t = 4)]
        level: u32,
        #[arg(long, default_value_t = 0.5)]
        radius: f64,
    },
}

#[derive(Args, Debug)]
pub struct SdArgs {
    /// The configuration (e.g. configs/sd-small.toml).
    #[arg(long)]
    pub config: PathBuf,
    /// The shard folder (holds manifest.json, train/ and val/): a path, an
    /// http(s):// URL or `pipe:COMMAND` with {} for the path inside it.
    #[arg(long)]
    pub shards: PathBuf,
    /// The `rdsr-train sr` run folder of the frozen SR-Net (needed by the
    /// srnet and full variants; it must have been trained at the same resolution).
    #[arg(long)]
    pub sr: Option<PathBuf>,
    /// The run folder (e.g. OUT/runs/sd).
    #[arg(long)]
    pub out: PathBuf,
    /// The ablation variant (Table 3), overriding loss.variant.
    #[arg(long, value_enum)]
    pub variant: Option<crate::losses::sd::Variant>,
    /// Train and validate on these categories only (comma-separated, e.g. fourleg).
    #[arg(long, value_delimiter = ',')]
    pub categories: Vec<String>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// `--silhouette`: the values of `rdsr_npr::render::silhouette::Silhouette`.
#[derive(clap::ValueEnum, Debug, Clone, Copy)]
pub enum SilhouetteArg {
    Antialias,
    SoftUnion,
}

impl From<SilhouetteArg> for rdsr_npr::render::silhouette::SilhouetteKind {
    fn from(a: SilhouetteArg) -> Self {
        match a {
            SilhouetteArg::Antialias => Self::Antialias,
            SilhouetteArg::SoftUnion => Self::SoftUnion,
        }
    }
}

#[derive(Args, Debug)]
pub struct FitArgs {
    /// The shard folder (holds manifest.json): a path, a URL or `pipe:COMMAND`.
    #[arg(long)]
    pub shards: PathBuf,
    /// The sample key, e.g. fourleg-0381_l0_v13.
    #[arg(long)]
    pub key: String,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 300)]
    pub steps: usize,
    /// Adam's learning rate on the vertex offsets.
    #[arg(long, default_value_t = 0.01)]
    pub lr: f64,
    /// How the silhouettes are rendered: the antialiased hard outline
    /// (unbiased in size) or SoftRas' soft union (--sigma, --eps).
    #[arg(long, value_enum, default_value_t = SilhouetteArg::Antialias)]
    pub silhouette: SilhouetteArg,
    /// Soft union sharpness sigma (NDC units squared).
    #[arg(long, default_value_t = 1e-4)]
    pub sigma: f64,
    /// Support cut of the soft silhouettes: a face counts where D >= eps.
    #[arg(long, default_value_t = 1e-4)]
    pub eps: f64,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true)]
pub struct SrCommand {
    #[command(subcommand)]
    pub action: Option<SrAction>,
    #[command(flatten)]
    pub train: SrTrainArgs,
}

#[derive(Args, Debug, Default)]
pub struct SrTrainArgs {
    /// The configuration (e.g. configs/sr-small.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// The shard folder (holds manifest.json, train/ and val/): a path, an
    /// http(s):// URL or `pipe:COMMAND` with {} for the path inside it.
    #[arg(long)]
    pub shards: Option<PathBuf>,
    /// The run folder (e.g. OUT/runs/sr).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// VGG16 weights (.pth or .safetensors), overriding loss.vgg_weights.
    #[arg(long)]
    pub vgg: Option<String>,
    #[command(flatten)]
    pub run: RunArgs,
}

/// How a training run is driven: the options `rdsr-train sr` and `rdsr-train sd` share.
#[derive(Args, Debug, Default)]
pub struct RunArgs {
    /// Continue the run in --out from its newest checkpoint.
    #[arg(long)]
    pub resume: bool,
    /// Skip (and count) corrupt shards and samples instead of stopping.
    #[arg(long)]
    pub skip_corrupt: bool,
    /// Override train.epochs.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Override train.steps.
    #[arg(long)]
    pub steps: Option<usize>,
    /// Stop after this many steps of this session, with a checkpoint (resume with --resume).
    #[arg(long)]
    pub stop_after: Option<usize>,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
    /// No progress bar and no per-epoch lines.
    #[arg(long)]
    pub quiet: bool,
    /// Start a new run from the weights of this run folder's newest
    /// checkpoint (fine-tuning: same [model] config, a fresh optimiser and
    /// learning-rate schedule; recorded in run.json). With --resume, a run
    /// that already has a checkpoint continues from it instead.
    #[arg(long)]
    pub init: Option<std::path::PathBuf>,
    /// Data-parallel replicas in this process, each with its share of
    /// train.batch_size (gradients averaged by burn-collective).
    #[arg(long, default_value_t = 1)]
    pub devices: usize,
    /// Processes (nodes) of a multi-node run, each with --devices replicas.
    #[arg(long, default_value_t = 1)]
    pub nodes: u32,
    /// This process's index among the --nodes (0 first).
    #[arg(long, default_value_t = 0)]
    pub node_rank: u32,
    /// The orchestrator the nodes meet at (`rdsr-train orchestrator`), e.g. ws://head:3000.
    #[arg(long)]
    pub orchestrator: Option<String>,
    /// This node's address for the others, e.g. ws://node1:3001 (its port is --data-port).
    #[arg(long)]
    pub node_address: Option<String>,
    /// The port this node serves its tensors on.
    #[arg(long)]
    pub data_port: Option<u16>,
}

impl RunArgs {
    /// Applies --epochs and --steps to the config's schedule.
    pub fn schedule(&self, t: &mut crate::engine::config::TrainConfig) {
        if let Some(e) = self.epochs {
            t.epochs = e;
            t.steps = 0;
        }
        if let Some(s) = self.steps {
            t.steps = s;
        }
    }

    /// The run of `shards` into `out` these options ask for.
    pub fn options(&self, shards: &std::path::Path, out: &std::path::Path) -> RunOptions {
        RunOptions {
            resume: self.resume,
            skip_corrupt: self.skip_corrupt,
            backend: self.backend,
            stop_after: self.stop_after,
            progress: !self.quiet,
            init: self.init.clone(),
            parallel: crate::engine::parallel::Parallel {
                devices: self.devices,
                nodes: self.nodes,
                rank: self.node_rank,
                orchestrator: self.orchestrator.clone(),
                node_address: self.node_address.clone(),
                data_port: self.data_port,
            },
            ..RunOptions::new(shards, out)
        }
    }
}

#[derive(Subcommand, Debug)]
pub enum SrAction {
    /// Renders a sketch from a normal map with a run's newest checkpoint.
    Predict {
        #[arg(long)]
        run: PathBuf,
        /// RGB normal map ((n + 1) / 2, background black), any size.
        #[arg(long)]
        normal: PathBuf,
        /// Output sketch PNG (L8, 255 = line).
        #[arg(long)]
        out: PathBuf,
        /// Also write the predicted silhouette here.
        #[arg(long)]
        silhouette: Option<PathBuf>,
        /// Threshold at 0.5 instead of writing probabilities.
        #[arg(long)]
        binary: bool,
        #[arg(long, value_enum, default_value_t = Backend::Flex)]
        backend: Backend,
    },
    /// Times a training step, inference and the data pipeline; prints JSON.
    Bench {
        /// A config whose model to time (default: the paper's widths at 128x128).
        #[arg(long)]
        config: Option<PathBuf>,
        #[arg(long, default_value_t = 16)]
        batch: usize,
        /// Timed training steps with the L1 terms (after one warm-up step).
        #[arg(long, default_value_t = 3)]
        steps: usize,
        /// Timed steps with the whole loss (VGG16 perceptual term).
        #[arg(long, default_value_t = 2)]
        perceptual_steps: usize,
        #[arg(long, default_value_t = 10)]
        inference_runs: usize,
        /// Shards whose train split times the data pipeline alone.
        #[arg(long)]
        shards: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = Backend::Flex)]
        backend: Backend,
    },
}

/// Runs the command line; returns the exit code.
pub fn main_with(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Sd(a) => train_sd(a)?,
        Command::SdBench { config, sr_config, batch, steps, backend } => {
            let cfg = crate::tasks::sd::SdConfig::read(&config)?;
            let sr = SrConfig::read(&sr_config)?.model;
            println!("{}", serde_json::to_string_pretty(&crate::bench::sd_run(&cfg, &sr, batch, steps, backend)?)?);
        }
        Command::Orchestrator { port } => crate::engine::parallel::orchestrator(port)?,
        Command::Template { level, radius, out } => template(level, radius, &out)?,
        Command::Terms { obj, level, radius } => {
            let report = crate::mesh_terms::terms_of_file(&obj, level, radius)?;
            println!("{}", serde_json::to_string(&report)?);
        }
        Command::Fit(a) => fit(a)?,
        Command::Sr(SrCommand { action: Some(action), .. }) => sr_action(action)?,
        Command::Sr(SrCommand { action: None, train: a }) => train_sr(a)?,
    }
    Ok(0)
}

/// `rdsr-train sd`: the mesh generator, with the variant and schedule of the command line.
fn train_sd(a: SdArgs) -> Result<()> {
    let mut config = crate::tasks::sd::SdConfig::read(&a.config)?;
    if let Some(v) = a.variant {
        config.loss.variant = v;
    }
    a.run.schedule(&mut config.train);
    config.validate().map_err(|e| anyhow!("{}: {e}", a.config.display()))?;
    let o = crate::tasks::sd::SdOptions {
        config,
        sr_run: a.sr,
        run: RunOptions { categories: a.categories, ..a.run.options(&a.shards, &a.out) },
    };
    println!("{}", crate::tasks::sd::train(&o)?.line());
    Ok(())
}

/// `rdsr-train template`: the template icosphere as an OBJ file.
fn template(level: u32, radius: f64, out: &std::path::Path) -> Result<()> {
    let t = crate::template::Template::icosphere(level, radius);
    let mesh = rdsr_formats::Mesh::new(
        t.positions.iter().map(|p| glam::DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect(),
        t.faces.clone(),
    );
    let mut obj = Vec::new();
    rdsr_formats::obj::write_obj(&mesh, &mut obj)?;
    rdsr_formats::atomic::write_atomic(out, &obj).map_err(|e| anyhow!("{}: {e}", out.display()))?;
    Ok(())
}

/// `rdsr-train fit`: the template fitted to one sample's six silhouettes, with a summary line.
fn fit(a: FitArgs) -> Result<()> {
    let mut o = crate::fit::FitOptions::new(a.shards, a.key, a.out);
    o.steps = a.steps;
    o.learning_rate = a.lr;
    o.soft.silhouette = a.silhouette.into();
    o.soft.sigma = a.sigma;
    o.soft.eps = a.eps;
    o.backend = a.backend;
    o.quiet = a.quiet;
    let s = crate::fit::fit(&o)?;
    println!(
        "fit {}: {} steps, six-view IoU of the hard silhouettes {:.3} -> {:.3}, {:.1}% of the target's pixels, loss {:.4}, {:.1} ms per step (median) -> {}",
        o.key,
        s.steps,
        s.first_iou,
        s.final_iou,
        100.0 * s.pixel_ratio,
        s.final_loss,
        s.median_step_ms,
        o.out.display()
    );
    Ok(())
}

/// `rdsr-train sr predict` and `rdsr-train sr bench`.
fn sr_action(action: SrAction) -> Result<()> {
    match action {
        SrAction::Predict { run, normal, out, silhouette, binary, backend } => {
            crate::tasks::sr::infer::predict(&run, &normal, &out, silhouette.as_deref(), binary, backend)?;
        }
        SrAction::Bench { config, batch, steps, perceptual_steps, inference_runs, shards, backend } => {
            let model = match config {
                Some(c) => SrConfig::read(&c)?.model,
                None => SrModelConfig::paper(),
            };
            let o =
                crate::bench::BenchOptions { model, batch, steps, perceptual_steps, inference_runs, shards, backend };
            println!("{}", serde_json::to_string_pretty(&crate::bench::run(&o)?)?);
        }
    }
    Ok(())
}

/// `rdsr-train sr`: trains SR-Net, with the weights and schedule of the command line.
fn train_sr(a: SrTrainArgs) -> Result<()> {
    let need = |v: Option<PathBuf>, name: &str| v.ok_or_else(|| anyhow!("rdsr-train sr needs --{name}"));
    let config_path = need(a.config, "config")?;
    let mut config = SrConfig::read(&config_path)?;
    if let Some(v) = a.vgg {
        config.loss.vgg_weights = v;
    }
    a.run.schedule(&mut config.train);
    config.validate().map_err(|e| anyhow!("{}: {e}", config_path.display()))?;
    let o =
        crate::tasks::sr::TrainOptions { config, run: a.run.options(&need(a.shards, "shards")?, &need(a.out, "out")?) };
    println!("{}", crate::tasks::sr::train(&o)?.line());
    Ok(())
}
