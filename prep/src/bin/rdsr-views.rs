//! `rdsr-views`: PCA viewpoint selection and the 36 front views (with
//! their six silhouette cameras) of every prepared object.

use clap::{Parser, Subcommand};
use rdsr_formats::stage::{summary_from_disk, RunArgs, SummaryArgs};
use rdsr_prep::cli;

#[derive(Parser)]
#[command(version, about = "Choose the 36 PCA front views of every prepared object")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Compute OUT/views/<object>.json for the listed objects and write summary/views.json.
    Run {
        #[command(flatten)]
        args: RunArgs,
    },
    /// Rewrite summary/views.json from the outputs on disk.
    Summary(SummaryArgs),
}

fn main() {
    rdsr_formats::stage::exit("rdsr-views", run())
}

fn run() -> anyhow::Result<i32> {
    match Cli::parse().cmd {
        Cmd::Run { args } => cli::views_run(&args),
        Cmd::Summary(a) => summary_from_disk(&cli::views_stage(&a.out), &a).map_err(anyhow::Error::from),
    }
}
