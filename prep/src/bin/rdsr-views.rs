//! `rdsr-views`: PCA viewpoint selection and the 36 front views (with
//! their six silhouette cameras) of every prepared object.

use clap::{Parser, Subcommand};
use rdsr_formats::stage::RunArgs;
use rdsr_prep::cli;
use std::path::PathBuf;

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
    Summary {
        #[arg(long, default_value = "build")]
        out: PathBuf,
        #[arg(long)]
        keep_going: bool,
    },
}

fn main() {
    let code = match run() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rdsr-views: error: {e:#}");
            2
        }
    };
    std::process::exit(code);
}

fn run() -> anyhow::Result<i32> {
    match Cli::parse().cmd {
        Cmd::Run { args } => cli::views_run(&args),
        Cmd::Summary { out, keep_going } => {
            let list = rdsr_formats::stage::ObjectList::read(&out).map_err(anyhow::Error::msg)?;
            Ok(cli::views_stage(&out).summary(&list, &[], 0.0, keep_going)?)
        }
    }
}
