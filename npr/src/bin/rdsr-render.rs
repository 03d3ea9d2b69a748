//! `rdsr-render`: per object, the normal maps, depth, masks and six-view
//! silhouettes of every level and front view (and the sketches when the NPR
//! stage made them), as one WebDataset shard; then the collection manifest.

use clap::{Parser, Subcommand};
use rdsr_formats::stage::{run_listed, summary_from_disk, RunArgs, StageDef, SummaryArgs};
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
        .map_err(anyhow::Error::msg),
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
        Cmd::Summary(a) => summary_from_disk(&stage(&a.out), &a).map_err(anyhow::Error::msg),
    }
}
