//! `rdsr-prep`: list a mesh collection, split it, and prepare every object
//! (normalised level 0 and two bilateral-filtered levels, plus metadata).

use clap::{Parser, Subcommand};
use rdsr_formats::stage::{summary_from_disk, RunArgs, SummaryArgs};
use rdsr_prep::cli;
use rdsr_prep::config::PrepConfig;
use std::path::PathBuf;

#[derive(Parser)]
#[command(version, about = "Prepare a mesh collection: normalise, split, smooth (3 levels per object)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// List the collection and assign splits (OUT/objects.json, split.json, objects.mk).
    List {
        /// Princeton zip, Princeton folder, folder of category folders, or folder with categories.tsv.
        #[arg(long)]
        collection: PathBuf,
        #[arg(long, default_value = "build")]
        out: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Prepare objects (all, or those selected) and write summary/prep.json.
    Run {
        #[arg(long)]
        collection: PathBuf,
        #[command(flatten)]
        args: RunArgs,
    },
    /// Smooth one mesh file with a level's parameters (no normalisation);
    /// prints the filter's time in seconds. For trying parameters and for benchmarks.
    Smooth {
        mesh: PathBuf,
        #[arg(long)]
        out: PathBuf,
        /// 1 or 2.
        #[arg(long, default_value_t = 1)]
        level: u32,
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run the filter this many times and report the median time.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
    },
    /// Rewrite summary/prep.json from the outputs on disk.
    Summary(SummaryArgs),
}

fn main() {
    rdsr_formats::stage::exit("rdsr-prep", run())
}

fn run() -> anyhow::Result<i32> {
    match Cli::parse().cmd {
        Cmd::List { collection, out, config } => {
            let cfg = PrepConfig::load_or_default(config.as_deref())?;
            let l = cli::list(&collection, &out, &cfg)?;
            println!(
                "listed {} objects ({} rejected) -> {}",
                l.objects.len(),
                l.rejected.len(),
                out.join("objects.json").display()
            );
            Ok(0)
        }
        Cmd::Run { collection, args } => cli::prep_run(&collection, &args),
        Cmd::Smooth { mesh, out, level, config, repeat } => {
            let cfg = PrepConfig::load_or_default(config.as_deref())?;
            let secs = cli::smooth_file(&mesh, &out, level, &cfg, repeat)?;
            println!("{secs:.6}");
            Ok(0)
        }
        Cmd::Summary(a) => summary_from_disk(&cli::prep_stage(&a.out), &a).map_err(anyhow::Error::from),
    }
}
