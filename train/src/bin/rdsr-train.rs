//! `rdsr-train sr ...`: see `rdsr_train::cli`.

use clap::Parser;

fn main() {
    let cli = rdsr_train::cli::Cli::parse();
    match rdsr_train::cli::main_with(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("rdsr-train: {e:#}");
            std::process::exit(1);
        }
    }
}
