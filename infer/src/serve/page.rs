//! The page, compiled into the binary: `infer/web/` (HTML, CSS, JS) and
//! three.js vendored from npm under `infer/web/vendor/three`
//! (`scripts/web/update-three.sh`). Nothing is fetched at run time.

use axum::extract::Path;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};

/// `(path under /static/, media type, bytes)` of every asset.
pub const ASSETS: &[(&str, &str, &[u8])] = &[
    ("app.js", JS, include_bytes!("../../web/app.js")),
    ("style.css", "text/css; charset=utf-8", include_bytes!("../../web/style.css")),
    ("three/build/three.module.js", JS, include_bytes!("../../web/vendor/three/build/three.module.js")),
    ("three/build/three.core.js", JS, include_bytes!("../../web/vendor/three/build/three.core.js")),
    (
        "three/examples/jsm/controls/OrbitControls.js",
        JS,
        include_bytes!("../../web/vendor/three/examples/jsm/controls/OrbitControls.js"),
    ),
    (
        "three/examples/jsm/loaders/GLTFLoader.js",
        JS,
        include_bytes!("../../web/vendor/three/examples/jsm/loaders/GLTFLoader.js"),
    ),
    (
        "three/examples/jsm/utils/BufferGeometryUtils.js",
        JS,
        include_bytes!("../../web/vendor/three/examples/jsm/utils/BufferGeometryUtils.js"),
    ),
    (
        "three/examples/jsm/utils/SkeletonUtils.js",
        JS,
        include_bytes!("../../web/vendor/three/examples/jsm/utils/SkeletonUtils.js"),
    ),
    ("three/LICENSE", "text/plain; charset=utf-8", include_bytes!("../../web/vendor/three/LICENSE")),
];

const JS: &str = "text/javascript; charset=utf-8";

/// The page.
pub const INDEX: &str = include_str!("../../web/index.html");

pub async fn index() -> Response {
    ([(header::CONTENT_TYPE, "text/html; charset=utf-8")], INDEX).into_response()
}

pub async fn asset(Path(path): Path<String>) -> Response {
    match ASSETS.iter().find(|(p, _, _)| *p == path) {
        Some((_, media, bytes)) => ([(header::CONTENT_TYPE, *media)], *bytes).into_response(),
        None => super::error(StatusCode::NOT_FOUND, format!("no asset {path:?}")),
    }
}
