//! `rdsr-infer serve`: a drawing page and an HTTP API over the same
//! sketch-to-mesh path as `rdsr-infer` ([`crate::reconstruct`]). The
//! model is loaded once and shared; reconstructions run on tokio's
//! blocking pool behind a bounded queue ([`limits`]); the page and its
//! three.js viewer are compiled into the binary ([`page`]); the API's
//! handlers are in [`api`], and their routes and error answer here.
//! docs/serve.md documents the API.

pub mod api;
pub mod limits;
pub mod page;
pub mod service;

pub use limits::Limits;
pub use service::{Served, Service};

use anyhow::{Context as _, Result};
use axum::extract::DefaultBodyLimit;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// The routes over `service`.
pub fn router(service: Arc<Service>) -> Router {
    let limit = service.limits.max_body_bytes;
    Router::new()
        .route("/", get(page::index))
        .route("/static/{*path}", get(page::asset))
        .route("/api/health", get(api::health))
        .route("/api/info", get(api::info))
        .route("/api/reconstruct", post(api::reconstruct))
        .route("/api/progress/{id}", get(api::progress))
        .route("/api/result/{id}", get(api::result_info))
        .route("/api/result/{id}/mesh", get(api::result_mesh))
        .fallback(|| async { error(StatusCode::NOT_FOUND, "no such page or endpoint".into()) })
        .method_not_allowed_fallback(|| async {
            error(StatusCode::METHOD_NOT_ALLOWED, "this endpoint does not take that method (see docs/serve.md)".into())
        })
        .layer(DefaultBodyLimit::max(limit))
        .with_state(service)
}

/// A JSON error answer.
pub fn error(status: StatusCode, message: String) -> Response {
    let body = serde_json::json!({ "error": message, "status": status.as_u16() });
    (status, [(header::CONTENT_TYPE, "application/json")], body.to_string()).into_response()
}

/// Arguments of `rdsr-infer serve`.
#[derive(Debug, Clone, clap::Args)]
pub struct ServeArgs {
    /// `rdsr-train sd` run folder or shipped model (e.g. models/fourleg-cpu); implies --method sdnet.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// The default method of a request (`sdnet` when --model is given, else
    /// `inflate`); a request may ask for another with `?method=`.
    #[arg(long, value_enum)]
    pub method: Option<crate::reconstruct::Method>,
    /// Address to listen on. Only loopback unless another address is given
    /// explicitly (then the page and API are open to that network: a warning says so).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    #[command(flatten)]
    pub refinement: crate::refine::RefineArgs,
    /// Reconstructions at once (default: all cores; a refinement keeps about one busy).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Requests that may wait for a worker; more are answered 503 with Retry-After.
    #[arg(long, default_value_t = Limits::default().queue)]
    pub queue: usize,
    /// Seconds a request may take, queueing included (then 504).
    #[arg(long, default_value_t = Limits::default().timeout.as_secs_f64())]
    pub timeout: f64,
    /// Largest request body, MB (then 413).
    #[arg(long, default_value_t = Limits::default().max_body_bytes as f64 / 1e6)]
    pub max_body_mb: f64,
    /// No line per request.
    #[arg(long)]
    pub quiet: bool,
}

/// `rdsr-infer serve`: loads the service, binds, prints the address
/// (`listening on http://ADDR/`) and serves until Ctrl-C.
pub fn serve_run(args: &ServeArgs) -> Result<i32> {
    if !args.addr.ip().is_loopback() {
        eprintln!(
            "rdsr-infer serve: warning: listening on {}, not loopback: anyone who can reach it can use the \
             page and the API (there is no authentication)",
            args.addr
        );
    }
    let service = Arc::new(Service::load(args)?);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    runtime.block_on(async {
        let listener =
            tokio::net::TcpListener::bind(args.addr).await.with_context(|| format!("binding {}", args.addr))?;
        let addr = listener.local_addr()?;
        println!("rdsr-infer serve: listening on http://{addr}/ ({})", service.describe());
        let shutdown = async {
            let _ = tokio::signal::ctrl_c().await;
            eprintln!("rdsr-infer serve: stopping");
        };
        serve(listener, service, shutdown).await
    })?;
    Ok(0)
}

/// Serves `service` on `listener` until `shutdown` completes (requests in
/// flight are finished first).
pub async fn serve(
    listener: tokio::net::TcpListener,
    service: Arc<Service>,
    shutdown: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<()> {
    axum::serve(listener, router(service)).with_graceful_shutdown(shutdown).await.context("serving")
}
