//! `rdsr-eval --shards OUT/shards --split test --method sdnet|inflate|sphere`:
//! every sample of a split reconstructed from its sketch and its mask (as
//! training sees them: the sample's own `mask.png` is the silhouette) and
//! compared with its ground-truth level mesh placed in the front frame
//! (`formats::frame::FrontFrame`). Writes `samples.csv`, `failed.csv`,
//! `report.md`, `eval.json`, a bar plot per metric and a gallery
//! ([`crate::report`], from [`crate::cli::eval_run`]); `--save-meshes` adds `meshes/<key>.obj` and the ground truth in the same frame, `meshes/<key>.gt.obj`.
//!
//! Per sample:
//! * **depth map error** and **mask IoU**: the front depth maps of both
//!   meshes from the same z-buffer ([`crate::views::depth_map`]), compared
//!   over the pixels inside both masks ([`rdsr_formats::measure::metrics::depth_error`]);
//! * **normal distance, Chamfer-L2, F-score** at 0.01 and 0.02
//!   ([`rdsr_formats::measure::metrics::compare_meshes`], `--points` per surface, seed 0);
//! * **six-view IoU**: hard silhouettes of both meshes in the frame's six
//!   cameras (raster, every face), per view and their mean;
//! * **gt_check_iou**: the smallest IoU of the ground truth's six
//!   silhouettes rendered here against the shard's `sil0..sil5` (1 up to a
//!   few edge pixels; a lower value means the frame or the mesh is off).
//!
//! Samples run in parallel (rayon) and are written in manifest order, so
//! every output file has the same bytes for any thread count; the times
//! are only in the summary line printed at the end.

use crate::inflate::InflateConfig;
use crate::mesh_out::{write_mesh, MeshFormat};
pub use crate::reconstruct::{sphere_mesh, SPHERE_LEVEL, SPHERE_RADIUS};
use crate::reconstruct::{Method, Prediction, Reconstruct};
use crate::sketch_input::Prepared;
use anyhow::{anyhow, bail, Context, Result};
use glam::DVec3;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use rdsr_formats::frame::FrontFrame;
use rdsr_formats::measure::metrics::{compare_meshes, depth_error, mask_iou, CompareConfig};
pub use rdsr_formats::measure::truth::{ground_truth, load_level_meshes, LevelMeshes};
use rdsr_formats::meta::SampleMeta;
use rdsr_formats::shard::{DecodedSample, RawSample};
use rdsr_formats::Mesh;
use rdsr_train::data::{open_shard, ShardInfo, Split};
use rdsr_train::location::{level_meshes, Location};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Arguments of the evaluation (`rdsr-eval` without a subcommand).
#[derive(Debug, Clone, clap::Args)]
pub struct EvalArgs {
    /// The shards folder (`OUT/shards`, with `manifest.json`): a path, an
    /// http(s):// URL or `pipe:COMMAND` with {} for the path inside it. The
    /// level meshes are read from its parent OUT, in the same way.
    #[arg(long)]
    pub shards: PathBuf,
    #[arg(long, default_value = "test")]
    pub split: String,
    #[arg(long, value_enum)]
    pub method: Method,
    /// `rdsr-train sd` run folder (with --method sdnet).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Steps of test-time refinement (default: 80 with --method sdnet, 0 otherwise; 0 turns it off).
    #[arg(long)]
    pub refine: Option<usize>,
    /// Refinement's learning rate, resolution and weights (TOML; see `rdsr-infer --help`).
    #[arg(long)]
    pub refine_config: Option<PathBuf>,
    /// The SR-Net run of refinement's sketch term (default: the model's own).
    #[arg(long)]
    pub sr: Option<PathBuf>,
    /// Output folder (`OUT/eval/<name>`).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write every prediction as `meshes/<sample key>.obj`, and its
    /// ground truth in the same (front) frame as `meshes/<sample key>.gt.obj`,
    /// so that outside tools can measure the pairs.
    #[arg(long)]
    pub save_meshes: bool,
    /// Only these categories (comma-separated).
    #[arg(long, value_delimiter = ',')]
    pub categories: Vec<String>,
    /// Only these smoothing levels (comma-separated, e.g. 0,2).
    #[arg(long, value_delimiter = ',')]
    pub levels: Vec<u32>,
    /// Only every N-th sample of each shard (after --levels), starting with its first.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub every: u64,
    /// At most N samples (the first N in manifest order, after the other filters).
    #[arg(long)]
    pub limit: Option<usize>,
    /// Points sampled on each surface for the mesh metrics.
    #[arg(long, default_value_t = 10_000)]
    pub points: usize,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Skip checking each shard's SHA-256 against the manifest.
    #[arg(long)]
    pub no_verify: bool,
    /// No progress bar or summary line.
    #[arg(long)]
    pub quiet: bool,
}

impl EvalArgs {
    /// The refinement options.
    pub fn refinement(&self) -> crate::refine::RefineArgs {
        crate::refine::RefineArgs {
            refine: self.refine,
            refine_config: self.refine_config.clone(),
            sr: self.sr.clone(),
        }
    }

    /// Arguments with the defaults of the command line.
    pub fn new(shards: &Path, split: &str, method: Method, out: &Path) -> Self {
        Self {
            shards: shards.into(),
            split: split.into(),
            method,
            model: None,
            refine: None,
            refine_config: None,
            sr: None,
            out: out.into(),
            save_meshes: false,
            categories: Vec::new(),
            levels: Vec::new(),
            every: 1,
            limit: None,
            points: 10_000,
            threads: None,
            no_verify: false,
            quiet: true,
        }
    }
}

/// The six-view order of the IoU columns (`formats::frame::VIEW_NAMES`).
pub use rdsr_formats::frame::VIEW_NAMES;

/// One evaluated sample: its identity and every metric.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SampleResult {
    pub key: String,
    pub object: String,
    pub category: String,
    pub level: u32,
    pub view: usize,
    /// Mean absolute front depth difference after both maps are shifted to
    /// mean 0 over the pixels in both masks; NaN when they do not overlap.
    pub depth_error: f64,
    /// Pixels in both front masks.
    pub depth_pixels: usize,
    /// IoU of the two front masks (the z-buffer's).
    pub mask_iou: f64,
    pub normal_distance_deg: f64,
    pub chamfer_l2: f64,
    pub fscore_01: f64,
    pub fscore_02: f64,
    /// Silhouette IoU in the six frame cameras ([`VIEW_NAMES`] order).
    pub iou: [f64; 6],
    pub iou_mean: f64,
    /// Smallest IoU of the rendered ground-truth silhouettes against the shard's.
    pub gt_check_iou: f64,
    pub pred_vertices: usize,
    pub pred_faces: usize,
}

/// A sample (or a whole shard) that could not be evaluated.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Failed {
    /// The sample key, or the shard's path when the shard could not be read.
    pub key: String,
    pub error: String,
}

/// Everything an evaluation produced, in manifest order.
#[derive(Debug, Clone)]
pub struct EvalOutcome {
    pub results: Vec<SampleResult>,
    pub failed: Vec<Failed>,
    /// Samples attempted (results + failed samples; unreadable shards count once).
    pub attempted: usize,
    /// The best, median and worst samples by normal distance, for the gallery.
    pub gallery: Vec<GalleryRow>,
    pub seconds: f64,
    /// The test-time refinement steps the reconstructor ran (0: none).
    pub refine_steps: usize,
    /// What that refinement did, in words ([`Reconstruct::refinement`]).
    pub refinement: String,
}

/// One row of the gallery.
#[derive(Debug, Clone)]
pub struct GalleryRow {
    /// "best", "median" or "worst".
    pub role: &'static str,
    pub result: SampleResult,
    /// The input sketch (255 on lines), or the mask when the sample has none; row-major.
    pub sketch: Vec<u8>,
    pub mask: Vec<u8>,
    pub width: usize,
    pub height: usize,
    pub pred: Mesh,
    pub gt: Mesh,
}

/// The prediction for a sample, from its sketch and its mask as training
/// sees them (the sample's own `mask.png` is the silhouette).
pub fn predict(rec: &dyn Reconstruct, sample: &DecodedSample) -> Result<Prediction> {
    let image = |v: &[u8], what: &str| {
        image::GrayImage::from_raw(sample.width, sample.height, v.to_vec())
            .ok_or_else(|| anyhow!("{what} has the wrong number of pixels"))
    };
    let mask = image(&sample.mask, "mask.png")?;
    // A method that reads only the silhouette gets a blank sketch.
    let sketch = match &sample.sketch {
        Some(s) if rec.needs_sketch() => image(s, "sketch.png")?,
        None if rec.needs_sketch() => bail!("the sample has no sketch.png"),
        _ => image::GrayImage::new(sample.width, sample.height),
    };
    let prepared = Prepared::from_dataset(sketch, mask);
    if !rec.builds_in_front_camera() {
        return rec.reconstruct(&prepared);
    }
    // The inflation's front camera is the dataset's.
    let cam = &sample.meta.view.front.camera;
    let front = crate::front::camera();
    let frame = FrontFrame::of_view(&sample.meta.view);
    let same = cam.width == front.width
        && cam.height == front.height
        && (cam.fov_y_deg - front.fov_y_deg).abs() < 1e-9
        && (frame.distance - crate::front::DISTANCE).abs() < 1e-9;
    if !same {
        bail!(
            "the inflation works in the dataset's front camera ({}x{}, {} deg, distance {}); this sample's is {}x{}, {} deg, distance {}",
            front.width, front.height, front.fov_y_deg, crate::front::DISTANCE,
            cam.width, cam.height, cam.fov_y_deg, frame.distance
        );
    }
    rec.reconstruct(&prepared).context("inflating mask.png")
}

/// Evaluates one sample: its result, the prediction with its vertex normals, and the ground truth.
pub fn evaluate_sample(
    sample: &DecodedSample,
    meshes: &LevelMeshes,
    rec: &dyn Reconstruct,
    points: usize,
) -> Result<(SampleResult, Mesh, Vec<DVec3>, Mesh)> {
    let gt = ground_truth(&sample.meta, meshes)?;
    let Prediction { mesh: pred, normals, .. } = predict(rec, sample)?;
    if pred.faces.is_empty() || pred.area() <= 0.0 {
        bail!("the prediction has no surface");
    }
    let frame = FrontFrame::of_view(&sample.meta.view);
    let cams = frame.cameras();
    let cfg = CompareConfig { samples: points, seed: 0, thresholds: vec![0.01, 0.02] };
    let m = compare_meshes(&pred, &gt, &cfg);
    let depth = depth_error(&crate::views::depth_map(&pred, &cams[0]), &crate::views::depth_map(&gt, &cams[0]));
    let sp = crate::views::silhouettes(&pred, &cams);
    let sg = crate::views::silhouettes(&gt, &cams);
    let iou: [f64; 6] = std::array::from_fn(|k| mask_iou(&sp[k], &sg[k]));
    let gt_check_iou = (0..6)
        .map(|k| {
            let shard: Vec<bool> = sample.silhouettes[k].iter().map(|&v| v != 0).collect();
            mask_iou(&sg[k], &shard)
        })
        .fold(1.0, f64::min);
    let r = SampleResult {
        key: sample.key.clone(),
        object: sample.meta.object.clone(),
        category: sample.meta.category.clone(),
        level: sample.meta.level,
        view: sample.meta.view.view,
        depth_error: depth.mean_abs,
        depth_pixels: depth.pixels,
        mask_iou: depth.mask_iou,
        normal_distance_deg: m.normal_distance_deg,
        chamfer_l2: m.chamfer_l2,
        fscore_01: m.fscore[0].f,
        fscore_02: m.fscore[1].f,
        iou,
        iou_mean: iou.iter().sum::<f64>() / 6.0,
        gt_check_iou,
        pred_vertices: pred.positions.len(),
        pred_faces: pred.faces.len(),
    };
    Ok((r, pred, normals, gt))
}

/// Where `--shards` points: a folder, a URL or a `pipe:` command.
fn shards_root(args: &EvalArgs) -> Result<Location> {
    Ok(Location::of_path(&args.shards)?)
}

/// The shards of `split` ([`Split::open`]) and `categories` (each must
/// have one), in manifest order.
fn selected_shards(args: &EvalArgs) -> Result<Vec<ShardInfo>> {
    let split = Split::open(&args.shards, &args.split)?;
    if split.shards.is_empty() {
        bail!("{}: no shard of split '{}'", shards_root(args)?.join("manifest.json").name().display(), args.split);
    }
    for c in &args.categories {
        if !split.shards.iter().any(|s| &s.category == c) {
            let mut have: Vec<&str> = split.shards.iter().map(|s| s.category.as_str()).collect();
            have.dedup();
            bail!("no shard of category '{c}' in split '{}' (it has: {})", args.split, have.join(", "));
        }
    }
    Ok(split.only_categories(&args.categories).shards)
}

/// A selected sample: its raw members and shard, and its metadata when it parses.
struct Item {
    shard: std::sync::Arc<PathBuf>,
    raw: RawSample,
}

impl Item {
    fn decode(&self) -> std::result::Result<DecodedSample, Failed> {
        self.raw.decode(&self.shard).map_err(|e| Failed { key: self.raw.key.clone(), error: e.to_string() })
    }
}

/// The level of a sample from its JSON, when it parses.
fn sample_meta(raw: &RawSample) -> Option<SampleMeta> {
    serde_json::from_slice(raw.get("json")?).ok()
}

/// Reads the selected shards in manifest order (samples kept encoded until
/// they are evaluated), applying --levels, --every and --limit.
fn read_samples(args: &EvalArgs, shards: &[ShardInfo]) -> Vec<std::result::Result<Item, Failed>> {
    let raw: Vec<(PathBuf, std::result::Result<Vec<RawSample>, String>)> = shards
        .par_iter()
        .map(|info| {
            // The error without the shard's path, which is the failure's key.
            let what = |e: rdsr_formats::shard::ShardError| match e.key {
                Some(k) => format!("sample {k}: {}", e.what),
                None => e.what,
            };
            let r = open_shard(info, !args.no_verify).map_err(what);
            (info.path.clone(), r)
        })
        .collect();
    let mut out = Vec::new();
    for (path, r) in raw {
        match r {
            Err(e) => out.push(Err(Failed { key: path.display().to_string(), error: e })),
            Ok(samples) => {
                let shard = std::sync::Arc::new(path);
                let mut k = 0u64;
                for raw in samples {
                    // A sample whose JSON does not parse is kept: decoding it reports why.
                    let level = sample_meta(&raw).map(|m| m.level);
                    if !args.levels.is_empty() && level.is_some_and(|l| !args.levels.contains(&l)) {
                        continue;
                    }
                    if k % args.every == 0 {
                        out.push(Ok(Item { shard: shard.clone(), raw }));
                    }
                    k += 1;
                }
            }
        }
    }
    if let Some(n) = args.limit {
        out.truncate(n);
    }
    out
}

/// The best, median and worst results by normal distance (ties by key), without repeats.
pub fn gallery_picks(results: &[SampleResult]) -> Vec<(&'static str, usize)> {
    let mut order: Vec<usize> = (0..results.len()).collect();
    order.sort_by(|&a, &b| {
        results[a]
            .normal_distance_deg
            .total_cmp(&results[b].normal_distance_deg)
            .then_with(|| results[a].key.cmp(&results[b].key))
    });
    let Some(&last) = order.last() else { return Vec::new() };
    let mut picks: Vec<(&'static str, usize)> =
        vec![("best", order[0]), ("median", order[(order.len() - 1) / 2]), ("worst", last)];
    let mut seen = Vec::new();
    picks.retain(|(_, i)| {
        let new = !seen.contains(i);
        seen.push(*i);
        new
    });
    picks
}

/// Runs the evaluation and returns what it found (writes only `--save-meshes`' meshes).
pub fn evaluate(args: &EvalArgs) -> Result<EvalOutcome> {
    let backend = rdsr_train::backend::Backend::Flex;
    let rec =
        crate::refine::load(args.method, args.model.as_deref(), &args.refinement(), InflateConfig::default(), backend)?;
    if args.points == 0 {
        bail!("--points must be at least 1");
    }
    let start = Instant::now();
    let shards = selected_shards(args)?;
    let items = read_samples(args, &shards);
    if items.is_empty() {
        bail!("no sample selected (split '{}', levels {:?}, limit {:?})", args.split, args.levels, args.limit);
    }
    let root = shards_root(args)?.parent();
    let wanted: BTreeMap<String, String> = items
        .iter()
        .filter_map(|i| i.as_ref().ok())
        .filter_map(|i| sample_meta(&i.raw))
        .map(|m| (m.level_mesh, m.level_sha256))
        .collect();
    let meshes = level_meshes(&root, &wanted);
    let bar = if args.quiet {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(Some(items.len() as u64), ProgressDrawTarget::stderr());
        b.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} samples, {elapsed} ({eta} left) {msg}").unwrap(),
        );
        b.set_message(args.method.name());
        b
    };
    let meshes_dir = args.out.join("meshes");
    let per: Vec<std::result::Result<SampleResult, Failed>> = items
        .par_iter()
        .map(|item| {
            let r = match item {
                Err(f) => Err(f.clone()),
                Ok(item) => item.decode().and_then(|s| {
                    evaluate_sample(&s, &meshes, rec.as_ref(), args.points)
                        .and_then(|(r, pred, normals, gt)| {
                            if args.save_meshes {
                                let path = meshes_dir.join(format!("{}.obj", s.key));
                                write_mesh(&path, &pred, &normals, MeshFormat::Obj)?;
                                let path = meshes_dir.join(format!("{}.gt.obj", s.key));
                                write_mesh(&path, &gt, &gt.vertex_normals(), MeshFormat::Obj)?;
                            }
                            Ok(r)
                        })
                        .map_err(|e| Failed { key: s.key.clone(), error: format!("{e:#}") })
                }),
            };
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    let attempted = per.len();
    // Which item each result came from, for the gallery.
    let mut from = Vec::new();
    let (mut results, mut failed) = (Vec::new(), Vec::new());
    for (k, r) in per.into_iter().enumerate() {
        match r {
            Ok(r) => {
                results.push(r);
                from.push(k);
            }
            Err(f) => failed.push(f),
        }
    }
    let gallery = gallery_picks(&results)
        .into_par_iter()
        .map(|(role, i)| -> Result<GalleryRow> {
            let Ok(item) = &items[from[i]] else { unreachable!("results come from decodable items") };
            let s = item.decode().map_err(|f| anyhow!("{}: {}", f.key, f.error))?;
            let (result, pred, _, gt) = evaluate_sample(&s, &meshes, rec.as_ref(), args.points)?;
            Ok(GalleryRow {
                role,
                result,
                sketch: s.sketch.clone().unwrap_or_else(|| s.mask.clone()),
                mask: s.mask.clone(),
                width: s.width as usize,
                height: s.height as usize,
                pred,
                gt,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let (refine_steps, seconds) = (rec.refine_steps(), start.elapsed().as_secs_f64());
    let refinement = rec.refinement();
    Ok(EvalOutcome { results, failed, attempted, gallery, seconds, refine_steps, refinement })
}
