//! What the tests need from outside the repository, and the one way to go
//! without it: `../shared` (the Princeton collection and its sample, or
//! `$RDSR_SHARED`) and a Python with torch (`$RDSR_TORCH_PYTHON`, else the
//! benchmark venv `.venv-bench`, else `python3`). Without them a test says
//! "skipped" and passes, unless `RDSR_REQUIRE_ALL=1`, which `.ci/run` sets
//! where `../shared` exists: then a skip is a failure, so that CI never
//! passes a check it did not run.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// `$RDSR_SHARED`, else the `shared` folder beside the repository.
pub fn shared_dir() -> PathBuf {
    std::env::var_os("RDSR_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
}

/// Whether every skip must fail instead (`RDSR_REQUIRE_ALL=1`).
pub fn require_all() -> bool {
    std::env::var("RDSR_REQUIRE_ALL").is_ok_and(|v| v == "1")
}

/// Says why the test does not run, or fails under `RDSR_REQUIRE_ALL=1`.
pub fn skip(why: &str) {
    assert!(!require_all(), "RDSR_REQUIRE_ALL=1, but this test would be skipped: {why}");
    eprintln!("skipped: {why}");
}

/// `shared_dir()/rel` when it exists; else `None`, after `skip`.
pub fn shared(rel: &str) -> Option<PathBuf> {
    let p = shared_dir().join(rel);
    if p.exists() {
        Some(p)
    } else {
        skip(&format!("{} not found (set RDSR_SHARED)", p.display()));
        None
    }
}

/// A Python that can import torch; `None`, after `skip` saying what goes untested, when there is none.
pub fn torch_python(untested: &str) -> Option<PathBuf> {
    let mut c: Vec<PathBuf> = std::env::var_os("RDSR_TORCH_PYTHON").map(PathBuf::from).into_iter().collect();
    c.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv-bench/bin/python"));
    c.push("python3".into());
    let found = c
        .into_iter()
        .find(|py| Command::new(py).args(["-c", "import torch"]).output().map(|o| o.status.success()).unwrap_or(false));
    if found.is_none() {
        skip(&format!("no Python with torch (RDSR_TORCH_PYTHON, .venv-bench); {untested}"));
    }
    found
}
