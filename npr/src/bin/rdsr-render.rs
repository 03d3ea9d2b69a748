//! `rdsr-render`: per object, the normal maps, depth, masks and six-view
//! silhouettes of every level and front view (and the sketches when the NPR
//! stage made them), as one WebDataset shard; then the collection manifest.

use clap::{Parser, Subcommand};
use rdsr_formats::stage::{run_listed, summary_from_disk, RunArgs, StageDef, SummaryArgs};
use rdsr_npr::render::silhouette::{SilhouetteConfig, SilhouetteKind};
use rdsr_npr::render::silhouette_workload::{bench, case, Workload};
use rdsr_npr::stage::render::{render_object, shard_path};
use rdsr_prep::config::PrepConfig;
use std::path::PathBuf;

#[derive(Parser)]
#[command(version, about = "Render the shards of every prepared object (normal maps, depth, masks, silhouettes)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render OUT/shards/<split>/<object>.tar for the listed objects, then summary/render.json.
    Run {
        #[command(flatten)]
        args: RunArgs,
    },
    /// Write OUT/shards/manifest.json for the shards present.
    Manifest {
        #[arg(long, default_value = "build")]
        out: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Rewrite summary/render.json from the outputs on disk.
    Summary(SummaryArgs),
    /// Time the differentiable renderer's kernels (soft silhouettes forward
    /// and backward, the front visibility buffer) on perturbed icospheres in
    /// the six fixed views; prints one JSON line.
    SoftBench {
        #[command(flatten)]
        w: WorkloadArgs,
        /// Timed repetitions (after one warm-up).
        #[arg(long, default_value_t = 7)]
        reps: usize,
        /// Worker threads (default: rayon's, one per core).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Write a soft-silhouette case (inputs, and in f64 the silhouettes and
    /// vertex gradients of sum(G * S)) for tests/bench/soft_reference.py.
    SoftCase {
        #[command(flatten)]
        w: WorkloadArgs,
        /// Leave out the outputs (a timing case for the reference).
        #[arg(long)]
        no_outputs: bool,
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
struct WorkloadArgs {
    #[arg(long, default_value_t = 12)]
    batch: usize,
    /// Views per mesh (the first of front, back, left, right, top, bottom).
    #[arg(long, default_value_t = 6)]
    views: usize,
    /// Icosphere subdivisions: 4 = 5120 faces, 5 = 20480, 6 = 81920.
    #[arg(long, default_value_t = 4)]
    subdiv: u32,
    #[arg(long, default_value_t = 128)]
    res: u32,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Soft silhouette sharpness (NDC units squared).
    #[arg(long, default_value_t = 1e-4)]
    sigma: f64,
    /// Support cut: faces count where D >= eps.
    #[arg(long, default_value_t = 1e-4)]
    eps: f64,
    /// The antialiased hard outline instead of SoftRas' soft union (sigma and eps unused).
    #[arg(long)]
    antialias: bool,
}

impl WorkloadArgs {
    fn build(&self) -> anyhow::Result<(Workload, SilhouetteConfig)> {
        if self.batch == 0 || !(1..=6).contains(&self.views) || self.subdiv > 7 || !(1..=4096).contains(&self.res) {
            anyhow::bail!("need batch >= 1, views 1..6, subdiv <= 7, res 1..4096");
        }
        let silhouette = if self.antialias { SilhouetteKind::Antialias } else { SilhouetteKind::SoftUnion };
        let cfg = SilhouetteConfig { sigma: self.sigma, eps: self.eps, silhouette, ..SilhouetteConfig::default() };
        Ok((Workload::new(self.batch, self.views, self.subdiv, self.res, self.seed), cfg))
    }
}

fn stage(out: &std::path::Path) -> StageDef<'_> {
    StageDef {
        name: "render",
        out,
        done: Box::new(move |o| shard_path(out, o).is_file()),
        stats: Box::new(|_| serde_json::json!({})),
    }
}

fn main() {
    rdsr_formats::stage::exit("rdsr-render", run())
}

fn run() -> anyhow::Result<i32> {
    match Cli::parse().cmd {
        Cmd::Run { args } => run_listed(&stage(&args.out), &args, |o| {
            render_object(o, &args.out).map(|_| ()).map_err(|e| format!("{e:#}"))
        })
        .map_err(anyhow::Error::from),
        Cmd::Manifest { out, config } => {
            let cfg = PrepConfig::load_or_default(config.as_deref())?;
            let m = rdsr_npr::stage::manifest::write_manifest(&out, serde_json::to_value(&cfg)?)?;
            println!(
                "manifest: {} shards, samples {:?} -> {}",
                m.shards.len(),
                m.samples,
                out.join("shards/manifest.json").display()
            );
            Ok(0)
        }
        Cmd::Summary(a) => summary_from_disk(&stage(&a.out), &a).map_err(anyhow::Error::from),
        Cmd::SoftBench { w, reps, threads } => {
            let (work, cfg) = w.build()?;
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads.unwrap_or(0)).build()?;
            let report = pool.install(|| bench(&work, &cfg, reps.max(1)));
            println!("{}", serde_json::to_string(&report)?);
            Ok(0)
        }
        Cmd::SoftCase { w, no_outputs, out } => {
            let (work, cfg) = w.build()?;
            let json = case(&work, &cfg, w.seed, !no_outputs);
            rdsr_formats::atomic::write_atomic(&out, serde_json::to_string(&json)?.as_bytes())
                .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
            println!("soft case: {} meshes x {} views at {}x{} -> {}", w.batch, w.views, w.res, w.res, out.display());
            Ok(0)
        }
    }
}
