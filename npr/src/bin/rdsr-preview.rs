//! `rdsr-preview`: a contact-sheet PNG of shard samples to look at before
//! training: per sample one row with the normal map, depth, mask, six
//! silhouettes and sketch, labelled. The drawing is
//! `rdsr_npr::stage::preview::contact_sheet`; this is argument handling.

use anyhow::{bail, Result};
use clap::Parser;
use rdsr_npr::stage::preview::{
    contact_sheet, encode_sheet, is_shard_path, load_samples, object_shard, read_manifest, SheetLayout, SheetOptions,
};
use std::path::PathBuf;

/// Largest sheet drawn, in RGB bytes held in memory: 2 GiB, about 3,000
/// rows of 128-pixel samples at scale 1.
const MAX_SHEET_BYTES: usize = 2 << 30;

#[derive(Parser)]
#[command(
    version,
    about = "Write a contact sheet PNG of shard samples (normal, depth, mask, six silhouettes, sketch per row)",
    after_help = "Examples:\n  rdsr-preview fourleg-dachshund --out sheet.png\n  rdsr-preview build/shards/train/vase-urn.tar --levels 0,1,2 --samples 9 --scale 2 --out urn.png\n  rdsr-preview --all --out-dir build --out all.png"
)]
struct Cli {
    /// Shard .tar paths or object ids (looked up in OUT/shards/manifest.json).
    #[arg(value_name = "SHARD_OR_OBJECT", required_unless_present = "all", conflicts_with = "all")]
    inputs: Vec<String>,
    /// One row per object of the manifest (its first selected sample; see --samples).
    #[arg(long)]
    all: bool,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// The output folder of the stages (holds shards/manifest.json).
    #[arg(long, value_name = "OUT", default_value = "build")]
    out_dir: PathBuf,
    /// Samples per shard, shared out over --levels, views spread (default 6; 1 with --all).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=1000))]
    samples: Option<u32>,
    /// Levels to show, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0,2")]
    levels: Vec<u32>,
    /// Pixel scale of the tiles and text.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=2))]
    scale: u32,
}

fn main() {
    if let Err(e) = run() {
        eprintln!("rdsr-preview: error: {e:#}");
        std::process::exit(2);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    let n = cli.samples.unwrap_or(if cli.all { 1 } else { 6 }) as usize;
    let mut manifest = None;
    let mut shards: Vec<PathBuf> = Vec::new();
    if cli.all {
        let m = read_manifest(&cli.out_dir)?;
        if m.shards.is_empty() {
            bail!("{}: the manifest lists no shards", rdsr_npr::stage::preview::manifest_path(&cli.out_dir).display());
        }
        shards.extend(m.shards.iter().map(|s| cli.out_dir.join("shards").join(&s.path)));
    }
    for arg in &cli.inputs {
        if is_shard_path(arg) {
            shards.push(PathBuf::from(arg));
        } else {
            if manifest.is_none() {
                manifest = Some(read_manifest(&cli.out_dir)?);
            }
            shards.push(object_shard(manifest.as_ref().expect("just read"), &cli.out_dir, arg)?);
        }
    }
    let mut samples = Vec::new();
    for shard in &shards {
        samples.extend(load_samples(shard, &cli.levels, n)?);
    }
    let opts = SheetOptions { scale: cli.scale as usize };
    let layout = SheetLayout::for_samples(&samples, &opts);
    if layout.width * layout.height * 3 > MAX_SHEET_BYTES {
        bail!(
            "the sheet of {} samples would be {}x{} pixels; ask for fewer (--samples, fewer objects) or --scale 1",
            samples.len(),
            layout.width,
            layout.height
        );
    }
    let (w, h, rgb) = contact_sheet(&samples, &opts);
    let png = encode_sheet(w, h, &rgb);
    rdsr_formats::atomic::write_atomic(&cli.out, &png)?;
    println!(
        "rdsr-preview: wrote {} ({w}x{h}, {} samples from {} shard{})",
        cli.out.display(),
        samples.len(),
        shards.len(),
        if shards.len() == 1 { "" } else { "s" }
    );
    Ok(())
}
