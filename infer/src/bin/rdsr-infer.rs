//! `rdsr-infer`: turn drawings into meshes in the front camera's frame;
//! `rdsr-infer serve`: the same on a drawing page and an HTTP API.

use clap::Parser;
use rdsr_infer::cli::{infer_run, InferArgs};
use rdsr_infer::serve::{serve_run, ServeArgs};

#[derive(Parser)]
#[command(
    version,
    about = "Sketch -> mesh: PNG/JPEG drawings to OBJ/PLY/glb meshes (--method inflate needs no model)",
    after_help = "`rdsr-infer serve --help`: a page to draw in, with the mesh beside it, and an HTTP API"
)]
struct Cli {
    #[command(flatten)]
    args: InferArgs,
}

/// `rdsr-infer serve`.
#[derive(Parser)]
#[command(
    name = "rdsr-infer serve",
    bin_name = "rdsr-infer serve",
    version,
    about = "A page to draw in, with the mesh beside it, and the HTTP API under it (POST /api/reconstruct); \
             on 127.0.0.1:8080 unless --addr says"
)]
struct Serve {
    #[command(flatten)]
    args: ServeArgs,
}

fn main() {
    // `serve` as the first argument selects the server; anything else is a
    // drawing (a clap subcommand beside the drawings' positional arguments
    // would make them optional for clap's derive). `./serve` names a file.
    let mut argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if argv.get(1).is_some_and(|a| a == "serve") {
        argv.remove(1);
        let s = Serve::parse_from(argv);
        rdsr_formats::stage::exit("rdsr-infer serve", serve_run(&s.args))
    } else {
        rdsr_formats::stage::exit("rdsr-infer", infer_run(&Cli::parse_from(argv).args))
    }
}
