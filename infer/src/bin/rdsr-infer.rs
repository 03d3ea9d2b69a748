//! `rdsr-infer`: turn drawings into meshes in the front camera's frame;
//! `rdsr-infer serve`: the same on a drawing page and an HTTP API.

use clap::{CommandFactory as _, Parser, Subcommand};
use rdsr_infer::cli::{infer_run, InferArgs};
use rdsr_infer::serve::{serve_run, ServeArgs};

#[derive(Parser)]
#[command(
    version,
    about = "Sketch -> mesh: PNG/JPEG drawings to OBJ/PLY/glb meshes (--method inflate needs no model); \
             `rdsr-infer serve` opens a drawing page",
    args_conflicts_with_subcommands = true,
    subcommand_negates_reqs = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// None only with a subcommand (clap then fills no field of it).
    #[command(flatten)]
    args: Option<InferArgs>,
}

#[derive(Subcommand)]
enum Command {
    /// A page to draw in, with the mesh beside it, and the HTTP API under
    /// it (POST /api/reconstruct); on 127.0.0.1:8080 unless --addr says.
    Serve(ServeArgs),
}

fn main() {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Serve(args)) => rdsr_formats::stage::exit("rdsr-infer serve", serve_run(&args)),
        None => match cli.args {
            Some(args) => rdsr_formats::stage::exit("rdsr-infer", infer_run(&args)),
            None => Cli::command().print_help().map_or((), |_| std::process::exit(2)),
        },
    }
}
