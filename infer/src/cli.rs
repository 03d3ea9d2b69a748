//! Front ends of `rdsr-infer` and `rdsr-eval` (the binaries are thin
//! `main`s over these functions, which tests call directly).

use crate::inflate::{InflateConfig, Regions};
use crate::mesh_out::{write_mesh, MeshFormat};
use crate::reconstruct::{Method, Prediction, Reconstruct};
use crate::sketch_input::{prepare_file, Prepared, SketchConfig, DEFAULT_TARGET_EXTENT_PX};
use anyhow::{bail, Context, Result};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use rdsr_formats::atomic::write_json_atomic;
use rdsr_formats::measure::metrics::{compare_meshes_detailed, depth_error, CompareConfig};
use rdsr_formats::picture::Draw as _;
use rdsr_train::refine::{NoSketch, SrSketch};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of `rdsr-infer`.
#[derive(Debug, Clone, clap::Args)]
pub struct InferArgs {
    /// Drawings (PNG or JPEG, any size, dark on light or light on dark).
    #[arg(required = true)]
    pub sketches: Vec<PathBuf>,
    /// Output folder: one `<sketch stem>.<format>` per sketch.
    #[arg(long)]
    pub out: PathBuf,
    /// `sdnet` when --model is given, else `inflate` (`sphere`: the template, the floor to beat).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// `rdsr-train sd` run folder or shipped model (e.g. models/fourleg-cpu); implies --method sdnet.
    #[arg(long)]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub refinement: crate::refine::RefineArgs,
    /// Silhouette to use instead of flooding the strokes (same size as the sketch; one sketch only).
    #[arg(long)]
    pub mask: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = MeshFormat::Obj)]
    pub format: MeshFormat,
    /// Also write `<stem>.preview.png`: the input, the cleaned sketch with its
    /// silhouette, the mesh shaded from four views and SR-Net's sketch of its normal map (with --method sdnet).
    #[arg(long)]
    pub preview: bool,
    /// Object extent in pixels at 128x128 (default: the median mask extent
    /// the model's run folder records, else the example data's).
    #[arg(long)]
    pub target_extent: Option<f64>,
    /// Free stroke ends are joined to the nearest other stroke up to this many
    /// pixels away (at 128x128) before the silhouette is flooded.
    #[arg(long, default_value_t = SketchConfig::default().close_gap_px)]
    pub close_gap: f64,
    /// Inflate every region of the silhouette, or only the largest.
    #[arg(long, value_enum, default_value_t = RegionsArg::All)]
    pub regions: RegionsArg,
    /// Also write the cleaned 128x128 sketch and silhouette as `<stem>.sketch.png` and `<stem>.mask.png`.
    #[arg(long)]
    pub save_input: bool,
    /// Sketches reconstructed at once (default: all cores); the meshes do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No per-sketch lines or progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Burn backend of the learned model's networks (`wgpu`, `cuda`: builds
    /// with those features); refinement runs on the CPU.
    #[arg(long, value_enum, default_value_t = rdsr_train::backend::Backend::Flex)]
    pub backend: rdsr_train::backend::Backend,
}

/// [`Regions`] on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RegionsArg {
    All,
    Largest,
}

/// One sketch's result.
struct Done {
    out: PathBuf,
    vertices: usize,
    faces: usize,
    regions: usize,
}

/// The mesh of one sketch, with the sketch's file in the error.
fn reconstruct(sketch: &Path, rec: &dyn Reconstruct, prepared: &Prepared) -> Result<Prediction> {
    rec.reconstruct(prepared).with_context(|| format!("{}: {}", sketch.display(), rec.label()))
}

fn infer_one(sketch: &Path, args: &InferArgs, scfg: &SketchConfig, rec: &dyn Reconstruct) -> Result<Done> {
    let prepared = prepare_file(sketch, args.mask.as_deref(), scfg)?;
    let pred = reconstruct(sketch, rec, &prepared)?;
    let stem = sketch.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sketch".into());
    let out = args.out.join(format!("{stem}.{}", args.format.extension()));
    write_mesh(&out, &pred.mesh, &pred.normals, args.format)?;
    if args.preview {
        let input =
            image::open(sketch).with_context(|| format!("{}: reading it again for the preview", sketch.display()))?;
        let footer = format!(
            "{} to {} ({}{}: {} vertices {} faces)",
            sketch.display(),
            out.display(),
            rec.method().name(),
            match rec.refine_steps() {
                0 => String::new(),
                n => format!(", refined {n} steps"),
            },
            pred.mesh.positions.len(),
            pred.mesh.faces.len()
        );
        let sketches: Vec<_> =
            std::iter::once(&pred.mesh).chain(pred.unrefined.as_ref()).map(|m| rec.sketch_of(m)).collect();
        fn panel(s: &std::result::Result<SrSketch, NoSketch>) -> crate::preview::SrPanel<'_> {
            s.as_ref().map_err(|why| why.0.as_str())
        }
        let mut rows = vec![crate::preview::MeshRow { label: "mesh", mesh: &pred.mesh, sr: panel(&sketches[0]) }];
        if let Some(before) = &pred.unrefined {
            rows[0].label = "refined";
            // With a learned model the refinement starts from the inflation; the network's mesh is its guide.
            let label = if rec.guides_refinement() { "network's mesh" } else { "before refinement" };
            rows.push(crate::preview::MeshRow { label, mesh: before, sr: panel(&sketches[1]) });
        }
        let png = crate::preview::preview(&input, &prepared, &rows, &footer).png();
        rdsr_formats::atomic::write_atomic(&args.out.join(format!("{stem}.preview.png")), &png)?;
    }
    if args.save_input {
        let png = |img: &image::GrayImage| rdsr_formats::png::encode_l8(img.as_raw(), img.width(), img.height());
        rdsr_formats::atomic::write_atomic(&args.out.join(format!("{stem}.sketch.png")), &png(&prepared.sketch))?;
        rdsr_formats::atomic::write_atomic(&args.out.join(format!("{stem}.mask.png")), &png(&prepared.mask))?;
    }
    Ok(Done { out, vertices: pred.mesh.positions.len(), faces: pred.mesh.faces.len(), regions: pred.regions })
}

impl InferArgs {
    /// The method: `--method`, else `sdnet` with `--model` and `inflate` without.
    pub fn resolved_method(&self) -> Method {
        crate::load::method_of(self.method, self.model.as_deref())
    }
}

/// `rdsr-infer`: every sketch to a mesh; a bad sketch is reported with its
/// file and the others are still done. Returns the exit code (1 when any failed).
pub fn infer_run(args: &InferArgs) -> Result<i32> {
    if args.mask.is_some() && args.sketches.len() != 1 {
        bail!("--mask goes with exactly one sketch ({} given)", args.sketches.len());
    }
    let inflation = InflateConfig {
        regions: match args.regions {
            RegionsArg::All => Regions::All,
            RegionsArg::Largest => Regions::Largest,
        },
        ..InflateConfig::default()
    };
    let rec =
        crate::refine::load(args.resolved_method(), args.model.as_deref(), &args.refinement, inflation, args.backend)?;
    // Drawings are scaled to the training masks' median extent: the model's
    // own record, else the example data's.
    let scfg = SketchConfig {
        target_extent_px: args.target_extent.or(rec.target_extent()).unwrap_or(DEFAULT_TARGET_EXTENT_PX),
        close_gap_px: args.close_gap,
        ..SketchConfig::default()
    };
    let bar = if args.sketches.len() > 1 && !args.quiet {
        let b = ProgressBar::new(args.sketches.len() as u64);
        b.set_style(ProgressStyle::with_template("{bar:40} {pos}/{len} sketches, {elapsed} ({eta} left)").unwrap());
        b
    } else {
        ProgressBar::hidden()
    };
    let total = Instant::now();
    // Sketches run side by side (a refinement keeps about one core busy);
    // each one's output depends on its own file alone.
    let run_one = |sketch: &PathBuf| {
        let t = Instant::now();
        let ok = match infer_one(sketch, args, &scfg, rec.as_ref()) {
            Ok(d) => {
                if !args.quiet {
                    let line = format!(
                        "{} -> {} ({} vertices, {} faces, {} region{}) in {:.1} ms",
                        sketch.display(),
                        d.out.display(),
                        d.vertices,
                        d.faces,
                        d.regions,
                        if d.regions == 1 { "" } else { "s" },
                        t.elapsed().as_secs_f64() * 1e3
                    );
                    // A bar that draws nowhere (no terminal) also drops its println.
                    if bar.is_hidden() {
                        println!("{line}");
                    } else {
                        bar.println(line);
                    }
                }
                true
            }
            Err(e) => {
                bar.suspend(|| eprintln!("rdsr-infer: {e:#}"));
                false
            }
        };
        bar.inc(1);
        ok
    };
    let threads = args.threads.unwrap_or(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build()?;
    let failed = pool.install(|| args.sketches.par_iter().map(run_one).filter(|ok| !ok).count());
    bar.finish_and_clear();
    let n = args.sketches.len();
    if !args.quiet || failed > 0 {
        eprintln!(
            "{} of {n} sketches done, {failed} failed, in {:.2} s ({:.1} ms per sketch)",
            n - failed,
            total.elapsed().as_secs_f64(),
            total.elapsed().as_secs_f64() * 1e3 / n.max(1) as f64
        );
    }
    Ok(if failed > 0 { 1 } else { 0 })
}

/// Arguments of `rdsr-eval compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Predicted mesh (OFF, OBJ or PLY).
    pub pred: PathBuf,
    /// Ground-truth mesh in the same frame.
    pub gt: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Points sampled on each surface.
    #[arg(long, default_value_t = 10_000)]
    pub samples: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write every sample with its closest point, normals, distance and angle (JSON).
    #[arg(long)]
    pub dump_samples: Option<PathBuf>,
    /// Write both front depth maps and masks of the front-view comparison (JSON).
    #[arg(long)]
    pub dump_depth: Option<PathBuf>,
}

/// `rdsr-eval compare`: the metrics of one predicted mesh against its
/// ground truth, and the front-view depth error and mask IoU (both meshes
/// rasterised at the front camera by [`crate::views`]).
pub fn compare_run(a: &CompareArgs) -> Result<i32> {
    let pred = rdsr_formats::io::read_mesh(&a.pred)?;
    let gt = rdsr_formats::io::read_mesh(&a.gt)?;
    for (m, p) in [(&pred, &a.pred), (&gt, &a.gt)] {
        if m.faces.is_empty() || m.area() <= 0.0 {
            bail!("{}: the mesh has no surface to sample", p.display());
        }
    }
    let cfg = CompareConfig { samples: a.samples, seed: a.seed, ..CompareConfig::default() };
    let (metrics, matches) = compare_meshes_detailed(&pred, &gt, &cfg);
    let dp = crate::views::front_depth(&pred);
    let dg = crate::views::front_depth(&gt);
    let depth = depth_error(&dp, &dg);
    if let Some(path) = &a.dump_samples {
        write_json_atomic(path, &matches)?;
    }
    if let Some(path) = &a.dump_depth {
        let map = |d: &rdsr_formats::measure::metrics::DepthMap| serde_json::json!({"width": d.width, "height": d.height, "depth": d.depth, "mask": d.mask});
        write_json_atomic(path, &serde_json::json!({"pred": map(&dp), "gt": map(&dg)}))?;
    }
    if a.json {
        let v = serde_json::json!({"pred": a.pred, "gt": a.gt, "metrics": metrics, "front": depth});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("prediction   {}", a.pred.display());
        println!("ground truth {}", a.gt.display());
        println!("samples      {} per surface (seed {})", metrics.samples, metrics.seed);
        println!(
            "normal distance  {:.3} deg (pred->gt {:.3}, gt->pred {:.3})",
            metrics.normal_distance_deg, metrics.pred_to_gt.mean_angle_deg, metrics.gt_to_pred.mean_angle_deg
        );
        println!(
            "Chamfer-L2       {:.6e} (pred->gt {:.6e} + gt->pred {:.6e})",
            metrics.chamfer_l2, metrics.pred_to_gt.mean_squared_distance, metrics.gt_to_pred.mean_squared_distance
        );
        for f in &metrics.fscore {
            println!("F-score @{:<6}  {:.4} (precision {:.4}, recall {:.4})", f.tau, f.f, f.precision, f.recall);
        }
        println!(
            "front depth error {:.6} over {} pixels, mask IoU {:.4}",
            depth.mean_abs, depth.pixels, depth.mask_iou
        );
    }
    Ok(0)
}

/// `rdsr-eval mask-extent`: median front-mask extent of a set of shards.
pub fn mask_extent_run(shards: &Path, split: Option<&str>) -> Result<i32> {
    let (m, n) = rdsr_formats::measure::mask_extent::shards_median_extent(shards, split)?;
    println!("median mask extent {m} px over {n} samples");
    Ok(0)
}

/// `rdsr-eval --shards ...`: evaluates, writes every output and prints the
/// failures and a one-line summary. Exit code 1 when any sample failed.
pub fn eval_run(args: &crate::eval::EvalArgs) -> Result<i32> {
    let run = || -> Result<i32> {
        let outcome = crate::eval::evaluate(args)?;
        let t = Instant::now();
        crate::report::write_outputs(args, &outcome)?;
        for f in &outcome.failed {
            eprintln!("rdsr-eval: {}: {}", f.key, f.error);
        }
        if !args.quiet || !outcome.failed.is_empty() {
            let n = outcome.results.len();
            eprintln!(
                "rdsr-eval: {} on {} ({}): {n} of {} samples evaluated, {} failed, in {:.1} s ({:.1} ms per sample, outputs {:.1} s) -> {}",
                args.method.name(),
                args.shards.display(),
                args.split,
                outcome.attempted,
                outcome.failed.len(),
                outcome.seconds,
                outcome.seconds * 1e3 / outcome.attempted.max(1) as f64,
                t.elapsed().as_secs_f64(),
                args.out.join("report.md").display()
            );
        }
        Ok(if outcome.failed.is_empty() { 0 } else { 1 })
    };
    match args.threads {
        Some(n) => rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build()?.install(run),
        None => run(),
    }
}
