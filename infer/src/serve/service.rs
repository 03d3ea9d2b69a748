//! What the server serves: the reconstructors of each method (loaded
//! once, shared by every request), the sketch preprocessing each one
//! needs, the limits, and the recent results. [`Service::reconstruct`] is
//! one request's work, blocking; the handlers run it off the async runtime.

use super::limits::{Gate, Limits};
use super::ServeArgs;
use crate::inflate::InflateConfig;
use crate::mesh_out::{encode_mesh, MeshFormat};
use crate::reconstruct::{Method, Options, Prediction, Reconstruct};
use crate::sketch_input::{prepare_bytes, Prepared, SketchConfig, SketchError, DEFAULT_TARGET_EXTENT_PX};
use anyhow::Result;
use rdsr_train::backend::Backend;
use rdsr_train::refine::Refiner;
use serde::Serialize;
use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Instant;

/// One method as served: its reconstructor (refinable per request), the
/// preprocessing of its drawings and its default refinement steps.
pub struct Served {
    pub reconstructor: Box<dyn Reconstruct>,
    pub sketch: SketchConfig,
    pub refine_steps: usize,
}

/// The server's state.
pub struct Service {
    pub methods: Vec<Served>,
    pub default_method: Method,
    pub limits: Limits,
    pub gate: Gate,
    /// `GET /api/info`'s model, preset and refinement description.
    pub info: serde_json::Value,
    pub quiet: bool,
    /// Progress of the running requests, by the client's `id`.
    pub progress: Mutex<HashMap<String, Progress>>,
    results: Mutex<VecDeque<(u64, Arc<Outcome>)>>,
    next_id: AtomicU64,
}

/// Where a request is (`GET /api/progress/{id}`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Progress {
    /// `queued`, `reconstructing` or `refining`.
    pub state: &'static str,
    pub step: usize,
    pub steps: usize,
    /// When the request was first seen.
    #[serde(skip)]
    pub since: Instant,
}

/// What a request asks for.
#[derive(Debug, Clone)]
pub struct Request {
    pub method: Method,
    pub refine: Option<usize>,
    pub format: MeshFormat,
    /// Also the cleaned sketch, the silhouette, SR-Net's sketch of the mesh
    /// and the refinement's losses in the answer's info.
    pub detail: bool,
    /// The client's name for the request, for its progress.
    pub id: Option<String>,
}

/// Why a request failed.
#[derive(Debug)]
pub enum Failure {
    /// The drawing (422, the CLI's words).
    Sketch(SketchError),
    /// A request the server cannot do (422).
    Unprocessable(String),
    /// Stopped: the client left or the time ran out.
    Cancelled,
    /// Anything else (500).
    Internal(String),
}

/// A finished reconstruction: the mesh, its bytes in the format asked for
/// and the info the answer carries.
pub struct Outcome {
    pub prediction: Prediction,
    pub body: Vec<u8>,
    pub info: Info,
}

/// The info of an answer (`X-Rdsr-Info`, and `GET /api/result/{id}`).
#[derive(Debug, Clone, Serialize)]
pub struct Info {
    pub id: u64,
    pub method: &'static str,
    pub refine_steps: usize,
    pub format: &'static str,
    pub vertices: usize,
    pub faces: usize,
    pub regions: usize,
    pub timings_ms: Timings,
    /// Base64 PNGs and the losses, with `detail=1`: in `GET
    /// /api/result/{id}`, never in the header (it can reach tens of kB).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detail: Option<Detail>,
}

impl Info {
    /// The info of the answer's header: without the detail, in `format`.
    pub fn header(&self, format: MeshFormat) -> Info {
        Info { detail: None, format: format.extension(), ..self.clone() }
    }
}

/// Milliseconds of each part of a request.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub queued: f64,
    pub prepare: f64,
    pub reconstruct: f64,
    pub encode: f64,
    pub total: f64,
}

/// The pictures beside the input and the refinement's losses.
#[derive(Debug, Clone, Serialize)]
pub struct Detail {
    /// The cleaned 128x128 sketch and its silhouette (L8 PNG, base64).
    pub sketch_png: String,
    pub silhouette_png: String,
    /// SR-Net's sketch of the mesh's front normal map, or why there is none.
    pub sr_sketch_png: Option<String>,
    pub sr_sketch_note: Option<String>,
    /// The refinement's loss before each step and after the last.
    pub losses: Vec<f64>,
}

impl Service {
    /// The service of `rdsr-infer serve`'s arguments: the model's method
    /// (refined as `--refine`, `--refine-config` and `--sr` say) and the
    /// inflation, which needs no model; the sphere too.
    pub fn load(args: &ServeArgs) -> Result<Self> {
        let default_method = crate::load::method_of(args.method, args.model.as_deref());
        crate::load::check(default_method, args.model.as_deref())?;
        let inflation = InflateConfig::default();
        let mut methods = Vec::new();
        let mut info = serde_json::Map::new();
        // The networks on the CPU: the server's workers share the cores.
        let backend = Backend::Flex;
        let model = match &args.model {
            Some(m) => Some(crate::load::load(Method::Sdnet, Some(m), inflation.clone(), backend)?),
            None => None,
        };
        let sr = args.refinement.sr.clone().or_else(|| model.as_ref().and_then(|m| m.sr_run()));
        // One refiner (one SR-Net in memory) for every method: only the
        // default steps differ between them, and each request passes its own.
        let refiner = Arc::new(Refiner::new(crate::refine::config(default_method, &args.refinement)?, sr.as_deref())?);
        let kinds = model.into_iter().chain([Method::Inflate, Method::Sphere].map(|m| {
            crate::load::load(m, None, inflation.clone(), backend).expect("the inflation and the sphere need no model")
        }));
        for rec in kinds {
            let refine_steps = crate::refine::config(rec.method(), &args.refinement)?.steps;
            let sketch = SketchConfig {
                target_extent_px: rec.target_extent().unwrap_or(DEFAULT_TARGET_EXTENT_PX),
                ..SketchConfig::default()
            };
            let reconstructor = crate::refine::refinable(rec, refiner.clone(), inflation.clone());
            methods.push(Served { reconstructor, sketch, refine_steps });
        }
        info.insert("model".into(), serde_json::json!(args.model.as_ref().map(|p| p.display().to_string())));
        if let Some(m) = &args.model {
            info.insert("preset".into(), preset(m));
        }
        info.insert("sr".into(), serde_json::json!(sr.as_ref().map(|p| p.display().to_string())));
        let limits = Limits {
            workers: args.workers.unwrap_or(Limits::default().workers).max(1),
            queue: args.queue,
            timeout: std::time::Duration::from_secs_f64(args.timeout.max(0.001)),
            max_body_bytes: (args.max_body_mb * 1e6) as usize,
            ..Limits::default()
        };
        Ok(Self::new(methods, default_method, limits, serde_json::Value::Object(info), args.quiet))
    }

    /// A service of any reconstructors (the first of a method serves it).
    pub fn new(
        methods: Vec<Served>,
        default_method: Method,
        limits: Limits,
        info: serde_json::Value,
        quiet: bool,
    ) -> Self {
        Self {
            gate: Gate::new(&limits),
            methods,
            default_method,
            limits,
            info,
            quiet,
            progress: Mutex::new(HashMap::new()),
            results: Mutex::new(VecDeque::new()),
            next_id: AtomicU64::new(1),
        }
    }

    /// One line on what is served.
    pub fn describe(&self) -> String {
        let model = self.info.get("model").and_then(|m| m.as_str()).map(|m| format!(", model {m}")).unwrap_or_default();
        format!("method {}{model}, {} workers", self.default_method.name(), self.limits.workers)
    }

    /// The served methods' names.
    pub fn method_names(&self) -> Vec<&'static str> {
        self.methods.iter().map(|m| m.reconstructor.method().name()).collect()
    }

    /// The served method `m`, or why it is not served (a 422's words).
    pub fn served(&self, m: Method) -> Result<&Served, String> {
        self.methods.iter().find(|s| s.reconstructor.method() == m).ok_or_else(|| {
            format!(
                "method {} is not served here (served: {}; --method sdnet needs the server started with --model RUN)",
                m.name(),
                self.method_names().join(", ")
            )
        })
    }

    /// Sets the progress of the request named `id`. Entries older than
    /// twice the timeout go (those of clients that left before their answer).
    pub fn set_progress(&self, id: Option<&str>, state: &'static str, step: usize, steps: usize) {
        if let Some(id) = id {
            let mut map = self.progress.lock().unwrap_or_else(PoisonError::into_inner);
            let now = Instant::now();
            let keep = 2 * self.limits.timeout;
            map.retain(|_, p| now.duration_since(p.since) < keep);
            let since = map.get(id).map_or(now, |p| p.since);
            map.insert(id.to_string(), Progress { state, step, steps, since });
        }
    }

    /// Forgets the progress of the request named `id` (answered).
    pub fn forget_progress(&self, id: Option<&str>) {
        if let Some(id) = id {
            self.progress.lock().unwrap_or_else(PoisonError::into_inner).remove(id);
        }
    }

    /// A kept result.
    pub fn result(&self, id: u64) -> Option<Arc<Outcome>> {
        let kept = self.results.lock().unwrap_or_else(PoisonError::into_inner);
        kept.iter().find(|(k, _)| *k == id).map(|(_, o)| o.clone())
    }

    /// One request's work, blocking: the drawing in `bytes` prepared as
    /// `rdsr-infer` prepares a file, reconstructed and encoded. `cancelled`
    /// is polled between refinement steps.
    pub fn reconstruct(
        &self,
        bytes: &[u8],
        request: &Request,
        cancelled: &(dyn Fn() -> bool + Sync),
        queued_ms: f64,
    ) -> Result<Arc<Outcome>, Failure> {
        let t0 = Instant::now();
        let served = self.served(request.method).map_err(Failure::Unprocessable)?;
        let id = request.id.as_deref();
        if cancelled() {
            return Err(Failure::Cancelled);
        }
        self.set_progress(id, "reconstructing", 0, 0);
        let prepared = prepare_bytes(bytes, "the request body", None, &served.sketch).map_err(Failure::Sketch)?;
        let t_prepare = t0.elapsed().as_secs_f64() * 1e3;
        let steps = request.refine.unwrap_or(served.refine_steps);
        // A cancelled request writes no progress (its entry is gone with its handler).
        let progress = |step: usize, total: usize| {
            if cancelled() {
                return false;
            }
            self.set_progress(id, "refining", step, total);
            true
        };
        let options = Options { refine_steps: Some(steps), progress: Some(&progress) };
        let prediction = served.reconstructor.reconstruct_with(&prepared, &options).map_err(|e| {
            match e.chain().any(|c| c.downcast_ref::<rdsr_train::refine::Cancelled>().is_some()) {
                true => Failure::Cancelled,
                false => Failure::Internal(format!("{e:#}")),
            }
        })?;
        let t_rec = t0.elapsed().as_secs_f64() * 1e3;
        let mut body = Vec::new();
        encode_mesh(&prediction.mesh, &prediction.normals, request.format, &mut body)
            .map_err(|e| Failure::Internal(format!("encoding the mesh: {e}")))?;
        let detail = request.detail.then(|| detail(served, &prepared, &prediction));
        let id_num = self.next_id.fetch_add(1, Ordering::Relaxed);
        let t_end = t0.elapsed().as_secs_f64() * 1e3;
        let info = Info {
            id: id_num,
            method: request.method.name(),
            refine_steps: if prediction.unrefined.is_some() { steps } else { 0 },
            format: request.format.extension(),
            vertices: prediction.mesh.positions.len(),
            faces: prediction.mesh.faces.len(),
            regions: prediction.regions,
            timings_ms: Timings {
                queued: queued_ms,
                prepare: t_prepare,
                reconstruct: t_rec - t_prepare,
                encode: t_end - t_rec,
                total: queued_ms + t_end,
            },
            detail,
        };
        let outcome = Arc::new(Outcome { prediction, body, info });
        let mut kept = self.results.lock().unwrap_or_else(PoisonError::into_inner);
        kept.push_back((id_num, outcome.clone()));
        while kept.len() > self.limits.results_kept {
            kept.pop_front();
        }
        Ok(outcome)
    }
}

/// The detail of an answer: the pictures beside the input.
fn detail(served: &Served, prepared: &Prepared, p: &Prediction) -> Detail {
    use base64::Engine as _;
    let b64 = |png: Vec<u8>| base64::engine::general_purpose::STANDARD.encode(png);
    let l8 = |img: &image::GrayImage| b64(rdsr_formats::png::encode_l8(img.as_raw(), img.width(), img.height()));
    let (sr_sketch_png, sr_sketch_note) = match served.reconstructor.sketch_of(&p.mesh) {
        Ok(s) => {
            let px: Vec<u8> = s.values.iter().map(|&x| (x.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
            let r = s.resolution as u32;
            (Some(b64(rdsr_formats::png::encode_l8(&px, r, r))), None)
        }
        Err(why) => (None, Some(why.0)),
    };
    Detail {
        sketch_png: l8(&prepared.sketch),
        silhouette_png: l8(&prepared.mask),
        sr_sketch_png,
        sr_sketch_note,
        losses: p.refine_losses.clone(),
    }
}

/// The model's preset as its run folder records it (`config.toml`'s model
/// section), for `GET /api/info`; null when it cannot be read.
fn preset(model: &std::path::Path) -> serde_json::Value {
    let read = || -> Option<serde_json::Value> {
        let text = std::fs::read_to_string(model.join("config.toml")).ok()?;
        let v: toml::Value = toml::from_str(&text).ok()?;
        serde_json::to_value(v.get("model")?).ok()
    };
    read().unwrap_or(serde_json::Value::Null)
}
