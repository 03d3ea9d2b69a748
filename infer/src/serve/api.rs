//! The HTTP API's handlers (docs/serve.md): `POST /api/reconstruct`, the
//! kept results, progress, health and info. Every error is a JSON
//! `{"error": ..., "status": ...}` with its status; a panic in a
//! reconstruction is answered 500 and the server goes on.

use super::error;
use super::service::{Failure, Outcome, Request, Service};
use crate::mesh_out::MeshFormat;
use crate::reconstruct::Method;
use axum::body::{Body, Bytes};
use axum::extract::rejection::{PathRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use http_body_util::BodyExt as _;
use serde::Deserialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// The info header of a reconstruction's answer (JSON, ASCII).
pub const INFO_HEADER: &str = "x-rdsr-info";

pub(super) async fn health() -> Response {
    ([(header::CONTENT_TYPE, "application/json")], r#"{"status":"ok"}"#).into_response()
}

pub(super) async fn info(State(s): State<Arc<Service>>) -> Response {
    let mut v = s.info.clone();
    let l = &s.limits;
    let (admitted, working) = s.gate.load(l);
    let served: Vec<_> = s
        .methods
        .iter()
        .map(|m| {
            serde_json::json!({
                "method": m.reconstructor.method().name(),
                "refine_steps": m.refine_steps,
                "target_extent_px": m.sketch.target_extent_px,
                "sr_sketch": m.reconstructor.sr_run().is_some(),
            })
        })
        .collect();
    let extra = serde_json::json!({
        "name": "rdsr-infer serve",
        "version": env!("CARGO_PKG_VERSION"),
        "method": s.default_method.name(),
        "methods": served,
        "input": { "size_px": 128, "line_width_px": crate::sketch_input::SketchConfig::default().line_width_px },
        "limits": {
            "workers": l.workers,
            "queue": l.queue,
            "timeout_s": l.timeout.as_secs_f64(),
            "max_body_bytes": l.max_body_bytes,
            "max_refine_steps": l.max_refine_steps,
            "max_side_px": crate::sketch_input::SketchConfig::default().max_side_px,
            "max_pixels": crate::sketch_input::SketchConfig::default().max_pixels,
        },
        "load": { "admitted": admitted, "reconstructing": working },
    });
    if let (Some(o), serde_json::Value::Object(e)) = (v.as_object_mut(), extra) {
        o.extend(e);
    }
    axum::Json(v).into_response()
}

/// The query of `POST /api/reconstruct`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReconstructQuery {
    pub method: Option<String>,
    pub refine: Option<usize>,
    pub format: Option<String>,
    /// `1` or `true`: the pictures and losses in the info too.
    pub detail: Option<String>,
    /// The client's name for the request, for `GET /api/progress/{id}`.
    pub id: Option<String>,
}

/// The request a query asks for, or why not (400 / 422).
fn request(s: &Service, q: ReconstructQuery) -> Result<Request, Response> {
    let bad = |m: String| Err(error(StatusCode::UNPROCESSABLE_ENTITY, m));
    let method = match q.method.as_deref() {
        None => s.default_method,
        Some(name) => match <Method as clap::ValueEnum>::from_str(name, true) {
            Ok(m) => m,
            Err(_) => return bad(format!("unknown method {name:?} (sdnet, inflate or sphere)")),
        },
    };
    if let Err(why) = s.served(method) {
        return bad(why);
    }
    let format = format_of(q.format.as_deref()).map_err(|m| error(StatusCode::UNPROCESSABLE_ENTITY, m))?;
    if let Some(n) = q.refine.filter(|&n| n > s.limits.max_refine_steps) {
        return bad(format!("refine={n} is above this server's limit of {} steps", s.limits.max_refine_steps));
    }
    let detail = matches!(q.detail.as_deref(), Some("1" | "true"));
    if let Some(id) = &q.id {
        if id.is_empty() || id.len() > 64 || !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_') {
            return bad("id must be 1-64 characters of A-Z, a-z, 0-9, - and _".into());
        }
    }
    Ok(Request { method, refine: q.refine, format, detail, id: q.id })
}

/// The mesh format a query names (`obj` when it names none).
fn format_of(name: Option<&str>) -> Result<MeshFormat, String> {
    let name = name.unwrap_or("obj");
    <MeshFormat as clap::ValueEnum>::from_str(name, false)
        .map_err(|_| format!("unknown format {name:?} (obj, ply or glb)"))
}

/// Sets its flag when dropped: the handler's future is dropped when the
/// client goes away (a superseded request), and the work then stops at its
/// next refinement step.
/// The request's progress entry goes with it (answered, or its client gone).
struct CancelOnDrop {
    flag: Arc<AtomicBool>,
    service: Arc<Service>,
    id: Option<String>,
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.flag.store(true, Ordering::Relaxed);
        self.service.forget_progress(self.id.as_deref());
    }
}

pub(super) async fn reconstruct(
    State(s): State<Arc<Service>>,
    query: Result<Query<ReconstructQuery>, QueryRejection>,
    headers: HeaderMap,
    body: Body,
) -> Response {
    let t0 = Instant::now();
    let query = match query {
        Ok(Query(q)) => q,
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("bad query: {}", e.body_text())),
    };
    let body = match read_body(&headers, body, s.limits.max_body_bytes).await {
        Ok(b) => b,
        Err(answer) => return answer,
    };
    let request = match request(&s, query) {
        Ok(r) => r,
        Err(answer) => return answer,
    };
    if body.is_empty() {
        return error(StatusCode::UNPROCESSABLE_ENTITY, "the request body is empty: send a PNG or JPEG drawing".into());
    }
    let Some(place) = s.gate.admit() else {
        let mut r = error(
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "busy: {} reconstructions running and {} waiting; try again shortly",
                s.limits.workers, s.limits.queue
            ),
        );
        r.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from_static("1"));
        return r;
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let _guard = CancelOnDrop { flag: cancel.clone(), service: s.clone(), id: request.id.clone() };
    s.set_progress(request.id.as_deref(), "queued", 0, 0);
    let answer = run(&s, place, body, &request, t0, cancel).await;
    if !s.quiet {
        let status = answer.status();
        eprintln!(
            "rdsr-infer serve: POST /api/reconstruct method={} format={} {} in {:.0} ms",
            request.method.name(),
            request.format.extension(),
            status.as_u16(),
            t0.elapsed().as_secs_f64() * 1e3
        );
    }
    answer
}

/// How much of an over-limit body is read and dropped before the 413 goes
/// out, at most: so much data, or so long.
const DRAIN_BYTES: usize = 64_000_000;
const DRAIN_TIME: std::time::Duration = std::time::Duration::from_secs(5);

/// The request body, at most `limit` bytes. Above it the answer is 413, and
/// every client must be able to read it:
/// * with `Expect: 100-continue` and a `Content-Length` above the limit, at
///   once, before the body is asked for (hyper sends `100 Continue` only
///   then), so the client sends none of it;
/// * otherwise after the rest of the body has been read and dropped, up to
///   [`DRAIN_BYTES`] or [`DRAIN_TIME`] (nginx's lingering close): a client
///   that writes its whole body before reading (Python's `urllib` and
///   `requests`) would otherwise get "broken pipe" from a connection closed
///   under it, and never see the status.
async fn read_body(headers: &HeaderMap, mut body: Body, limit: usize) -> Result<Bytes, Response> {
    let too_large = || {
        let mut r = error(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("the request body is above this server's limit of {limit} bytes"),
        );
        r.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
        r
    };
    let declared = headers.get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    let expects = headers.get(header::EXPECT).is_some_and(|v| v.as_bytes().eq_ignore_ascii_case(b"100-continue"));
    if expects && declared.is_some_and(|n| n > limit as u64) {
        return Err(too_large());
    }
    let mut kept: Vec<u8> = Vec::new();
    while let Some(frame) = body.frame().await {
        let frame = frame.map_err(|e| error(StatusCode::BAD_REQUEST, format!("reading the request body: {e}")))?;
        let Ok(data) = frame.into_data() else { continue };
        kept.extend_from_slice(&data);
        if kept.len() > limit {
            drain(body, kept.len()).await;
            return Err(too_large());
        }
    }
    Ok(Bytes::from(kept))
}

/// Reads and drops the rest of a body of which `seen` bytes came, up to
/// [`DRAIN_BYTES`] in all or for [`DRAIN_TIME`].
async fn drain(mut body: Body, mut seen: usize) {
    let deadline = tokio::time::Instant::now() + DRAIN_TIME;
    while seen <= DRAIN_BYTES {
        match tokio::time::timeout_at(deadline, body.frame()).await {
            Ok(Some(Ok(frame))) => seen += frame.data_ref().map_or(0, |d| d.len()),
            _ => return,
        }
    }
}

/// Waits for a worker and runs the request on the blocking pool, within
/// the request's time.
async fn run(
    s: &Arc<Service>,
    place: super::limits::Place,
    body: Bytes,
    request: &Request,
    t0: Instant,
    cancel: Arc<AtomicBool>,
) -> Response {
    let timeout = s.limits.timeout;
    let timed_out = || {
        error(
            StatusCode::GATEWAY_TIMEOUT,
            format!("the reconstruction took longer than this server's limit of {:.0} s", timeout.as_secs_f64()),
        )
    };
    let Ok(place) = tokio::time::timeout(timeout, s.gate.work(place)).await else {
        return timed_out();
    };
    let queued_ms = t0.elapsed().as_secs_f64() * 1e3;
    let (service, req, flag) = (s.clone(), request.clone(), cancel.clone());
    let work = tokio::task::spawn_blocking(move || {
        let _place = place;
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            service.reconstruct(&body, &req, &|| flag.load(Ordering::Relaxed), queued_ms)
        }))
    });
    let left = timeout.saturating_sub(t0.elapsed());
    match tokio::time::timeout(left, work).await {
        Err(_) => {
            cancel.store(true, Ordering::Relaxed);
            timed_out()
        }
        Ok(Err(join)) => error(StatusCode::INTERNAL_SERVER_ERROR, format!("the reconstruction stopped: {join}")),
        Ok(Ok(Err(panic))) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into());
            error(StatusCode::INTERNAL_SERVER_ERROR, format!("internal error in the reconstruction: {what}"))
        }
        Ok(Ok(Ok(Err(failure)))) => match failure {
            Failure::Sketch(e) => error(StatusCode::UNPROCESSABLE_ENTITY, e.to_string()),
            Failure::Unprocessable(m) => error(StatusCode::UNPROCESSABLE_ENTITY, m),
            Failure::Cancelled => timed_out(),
            Failure::Internal(m) => error(StatusCode::INTERNAL_SERVER_ERROR, m),
        },
        Ok(Ok(Ok(Ok(outcome)))) => mesh_answer(&outcome, request.format, &outcome.body),
    }
}

/// A mesh answer: the bytes, their media type and the info header.
fn mesh_answer(outcome: &Outcome, format: MeshFormat, body: &[u8]) -> Response {
    let mut headers = HeaderMap::new();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(format.media_type()));
    let name = format!("attachment; filename=\"rdsr-{}.{}\"", outcome.info.id, format.extension());
    if let Ok(v) = HeaderValue::from_str(&name) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    let json = ascii_json(&serde_json::to_string(&outcome.info.header(format)).unwrap_or_default());
    if let Ok(v) = HeaderValue::from_str(&json) {
        headers.insert(INFO_HEADER, v);
    }
    (StatusCode::OK, headers, body.to_vec()).into_response()
}

/// JSON text with every non-ASCII character escaped (`\uXXXX`), so that it
/// is a valid header value.
fn ascii_json(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        if c.is_ascii() {
            out.push(c);
        } else {
            let mut units = [0u16; 2];
            for u in c.encode_utf16(&mut units) {
                out.push_str(&format!("\\u{u:04x}"));
            }
        }
    }
    out
}

/// The id of a path, or its JSON error.
fn path_id(p: Result<Path<String>, PathRejection>) -> Result<String, Response> {
    p.map(|Path(id)| id).map_err(|e| error(StatusCode::BAD_REQUEST, format!("bad path: {}", e.body_text())))
}

pub(super) async fn progress(State(s): State<Arc<Service>>, id: Result<Path<String>, PathRejection>) -> Response {
    let id = match path_id(id) {
        Ok(id) => id,
        Err(r) => return r,
    };
    let p = s.progress.lock().unwrap_or_else(std::sync::PoisonError::into_inner).get(&id).cloned();
    match p {
        Some(p) => axum::Json(p).into_response(),
        None => error(StatusCode::NOT_FOUND, format!("no request {id:?} is running")),
    }
}

fn kept(s: &Service, id: &str) -> Result<Arc<Outcome>, Response> {
    id.parse::<u64>().ok().and_then(|n| s.result(n)).ok_or_else(|| {
        error(StatusCode::NOT_FOUND, format!("no result {id:?} (the server keeps the last {})", s.limits.results_kept))
    })
}

pub(super) async fn result_info(State(s): State<Arc<Service>>, id: Result<Path<String>, PathRejection>) -> Response {
    let id = match path_id(id) {
        Ok(id) => id,
        Err(r) => return r,
    };
    match kept(&s, &id) {
        Ok(o) => axum::Json(&o.info).into_response(),
        Err(r) => r,
    }
}

/// The query of `GET /api/result/{id}/mesh`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshQuery {
    pub format: Option<String>,
}

pub(super) async fn result_mesh(
    State(s): State<Arc<Service>>,
    id: Result<Path<String>, PathRejection>,
    query: Result<Query<MeshQuery>, QueryRejection>,
) -> Response {
    let id = match path_id(id) {
        Ok(id) => id,
        Err(r) => return r,
    };
    let o = match kept(&s, &id) {
        Ok(o) => o,
        Err(r) => return r,
    };
    let format = match query.map(|q| format_of(q.format.as_deref())) {
        Ok(Ok(f)) => f,
        Ok(Err(m)) => return error(StatusCode::UNPROCESSABLE_ENTITY, m),
        Err(e) => return error(StatusCode::BAD_REQUEST, format!("bad query: {}", e.body_text())),
    };
    let mut body = Vec::new();
    let p = &o.prediction;
    if let Err(e) = crate::mesh_out::encode_mesh(&p.mesh, &p.normals, format, &mut body) {
        return error(StatusCode::INTERNAL_SERVER_ERROR, format!("encoding the mesh: {e}"));
    }
    mesh_answer(&o, format, &body)
}
