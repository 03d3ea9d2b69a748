//! `rdsr-zoo --out DIR`: writes the example zoo as `DIR/<category>/<name>.off`.

use clap::Parser;
use std::path::PathBuf;

/// Generate the built-in example meshes (deterministic; see data/README.md).
#[derive(Parser)]
#[command(version, about)]
struct Args {
    /// Output folder; one subfolder per category is created in it.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    for path in rdsr_data::write_zoo(&args.out)? {
        println!("{}", path.display());
    }
    Ok(())
}
