//! `rdsr-eval`: the paper's metrics on a split of the shards, or between two meshes.

use clap::{Parser, Subcommand};
use rdsr_infer::cli::eval_run;
use rdsr_infer::cli::{compare_run, mask_extent_run, CompareArgs};
use rdsr_infer::eval::EvalArgs;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    version,
    about = "Reconstruction metrics: depth error, normal distance, Chamfer-L2, F-score, six-view IoU",
    long_about = "Reconstruction metrics: depth error, normal distance, Chamfer-L2, F-score, six-view IoU.\n\n\
        Without a subcommand: reconstruct every sample of a split of the shards (--method inflate | sphere) and \
        compare it with its ground-truth level mesh, writing samples.csv, report.md, plots and a gallery into --out.",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    eval: Option<EvalArgs>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Compare a predicted mesh with its ground truth (same frame).
    Compare(CompareArgs),
    /// Median bounding-box extent of the front masks of a set of shards.
    MaskExtent {
        #[arg(long)]
        shards: PathBuf,
        #[arg(long)]
        split: Option<String>,
    },
}

fn main() {
    let cli = Cli::parse();
    let r = match (cli.cmd, cli.eval) {
        (Some(Cmd::Compare(a)), _) => compare_run(&a),
        (Some(Cmd::MaskExtent { shards, split }), _) => mask_extent_run(&shards, split.as_deref()),
        (None, Some(a)) => eval_run(&a),
        (None, None) => Err(anyhow::anyhow!("give --shards, --method and --out (or a subcommand); see --help")),
    };
    rdsr_formats::stage::exit("rdsr-eval", r)
}
