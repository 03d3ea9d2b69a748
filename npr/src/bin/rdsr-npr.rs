//! `rdsr-npr`: suggestive-contour sketches. `run` draws every level and
//! front view of the prepared objects (OUT/sketches/<object>.tar, which
//! `rdsr-render` puts into the shards); `draw` draws any mesh file seen by a
//! camera JSON; `curvature` writes a mesh's per-vertex curvature.

use clap::{Parser, Subcommand};
use rdsr_formats::stage::{run_listed, summary_from_disk, RunArgs, StageDef, SummaryArgs};
use rdsr_npr::lines::config::NprConfig;
use rdsr_npr::lines::draw::DrawTimes;
use rdsr_npr::lines::sketch::Lines;
use rdsr_npr::stage::render::sketches_path;
use rdsr_npr::stage::sketch::sketch_object;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(version, about = "Line drawings (occluding and suggestive contours) of meshes")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Draw OUT/sketches/<object>.tar for the listed objects (--config: an npr.toml), then summary/sketches.json.
    Run {
        #[command(flatten)]
        args: RunArgs,
    },
    /// Rewrite summary/sketches.json from the outputs on disk.
    Summary(SummaryArgs),
    /// Draw one mesh (OFF/OBJ/PLY, its own coordinates) seen by a camera into a binary PNG (255 line on 0).
    Draw {
        /// The mesh, drawn in its own coordinates.
        mesh: PathBuf,
        /// Camera JSON: {"position":[x,y,z],"target":[x,y,z],"up":[x,y,z],"fov_y_deg":f,"width":w,"height":h}.
        #[arg(long)]
        camera: PathBuf,
        /// Output PNG (L8: 255 on lines, 0 elsewhere).
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_enum, default_value = "all")]
        lines: Lines,
        /// Also write the visible polylines as SVG.
        #[arg(long)]
        svg: Option<PathBuf>,
        /// NPR configuration (default: the built-in configs/npr.toml).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Draw this many times and report the median times of the phases (benchmarks).
        #[arg(long, default_value_t = 1)]
        repeat: usize,
    },
    /// Write the per-vertex curvature (k1, k2, directions, derivative tensor) of a mesh as JSON.
    Curvature {
        mesh: PathBuf,
        /// Output JSON: the cleaned mesh and per-vertex normals, point areas, k1 >= k2, directions, derivative tensor.
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        config: Option<PathBuf>,
    },
}

fn stage(out: &std::path::Path) -> StageDef<'_> {
    StageDef {
        name: "sketches",
        out,
        done: Box::new(move |o| sketches_path(out, &o.object).is_file()),
        stats: Box::new(|_| serde_json::json!({})),
    }
}

fn main() {
    rdsr_formats::stage::exit("rdsr-npr", run())
}

fn run() -> anyhow::Result<i32> {
    match Cli::parse().cmd {
        Cmd::Run { args } => {
            let cfg = NprConfig::load_or_default(args.config.as_deref())?;
            run_listed(&stage(&args.out), &args, |o| {
                sketch_object(o, &args.out, &cfg).map(|_| ()).map_err(|e| format!("{e:#}"))
            })
            .map_err(anyhow::Error::from)
        }
        Cmd::Summary(a) => summary_from_disk(&stage(&a.out), &a).map_err(anyhow::Error::from),
        Cmd::Draw { mesh, camera, out, lines, svg, config, repeat } => {
            let cfg = NprConfig::load_or_default(config.as_deref())?;
            let mut times = Vec::new();
            let mut last = None;
            for _ in 0..repeat.max(1) {
                let t = Instant::now();
                let (d, sk, phases) =
                    rdsr_npr::lines::draw::draw_files(&mesh, &camera, &out, svg.as_deref(), lines, &cfg)?;
                times.push((t.elapsed().as_secs_f64(), phases));
                last = Some((d, sk));
            }
            let (d, sk) = last.expect("at least one run");
            let median = |f: &dyn Fn(&(f64, DrawTimes)) -> f64| {
                let mut v: Vec<f64> = times.iter().map(f).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2] * 1e3
            };
            let r = sk.report();
            println!(
                "draw: {} -> {}: {} polylines, {} line pixels; {:.1} ms in all = read {:.1} + prepare {:.1} + draw {:.1} (+ write), medians of {}; curvature: {} degenerate faces, {} unfit faces, {} bad vertices",
                mesh.display(),
                out.display(),
                d.stats.polylines,
                d.stats.line_pixels,
                median(&|t| t.0),
                median(&|t| t.1.read_s),
                median(&|t| t.1.prepare_s),
                median(&|t| t.1.draw_s),
                times.len(),
                r.degenerate_faces,
                r.unfit_faces,
                r.bad_vertices
            );
            Ok(0)
        }
        Cmd::Curvature { mesh, out, config } => {
            let cfg = NprConfig::load_or_default(config.as_deref())?;
            let f = rdsr_npr::lines::draw::curvature_file(&mesh, &out, &cfg)?;
            println!("curvature: {} vertices -> {} (feature size {:.4})", f.k1.len(), out.display(), f.feature_size);
            Ok(0)
        }
    }
}
