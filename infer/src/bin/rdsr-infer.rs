//! `rdsr-infer`: turn drawings into meshes in the front camera's frame.

use clap::Parser;
use rdsr_infer::cli::{infer_run, InferArgs};

#[derive(Parser)]
#[command(version, about = "Sketch -> mesh: PNG/JPEG drawings to OBJ/PLY meshes (--method inflate needs no model)")]
struct Cli {
    #[command(flatten)]
    args: InferArgs,
}

fn main() {
    rdsr_formats::stage::exit("rdsr-infer", infer_run(&Cli::parse().args))
}
