//! `rdsr-eval`: the paper's metrics between predicted and ground-truth meshes.

use clap::{Parser, Subcommand};
use rdsr_infer::cli::{compare_run, mask_extent_run, CompareArgs};
use std::path::PathBuf;

#[derive(Parser)]
#[command(version, about = "Reconstruction metrics: normal distance, Chamfer-L2, F-score, depth error, IoU")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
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
    let r = match Cli::parse().cmd {
        Cmd::Compare(a) => compare_run(&a),
        Cmd::MaskExtent { shards, split } => mask_extent_run(&shards, split.as_deref()),
    };
    rdsr_formats::stage::exit("rdsr-eval", r)
}
