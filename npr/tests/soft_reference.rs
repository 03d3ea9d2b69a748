//! The silhouettes (SoftRas' union and the antialiased outline) and their
//! vertex gradients against an independent dense PyTorch implementation of
//! the same formulas over every pixel-face pair (`tests/bench/soft_reference.py`, float64): values within 1e-5,
//! gradients within 1e-4 of the largest. torch lives in the benchmark venv
//! (`make .venv-bench/.done`); without it the test prints "skipped".

use rdsr_npr::render::soft::SoftConfig;
use rdsr_npr::render::soft_workload::{case, Workload};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A Python with torch: `$RDSR_TORCH_PYTHON`, else the benchmark venv.
fn torch_python() -> Option<PathBuf> {
    let mut candidates: Vec<PathBuf> = std::env::var_os("RDSR_TORCH_PYTHON").map(PathBuf::from).into_iter().collect();
    candidates.push(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.venv-bench/bin/python"));
    candidates
        .into_iter()
        .find(|py| Command::new(py).args(["-c", "import torch"]).output().map(|o| o.status.success()).unwrap_or(false))
}

#[test]
fn soft_silhouettes_match_the_dense_pytorch_reference() {
    let Some(py) = torch_python() else {
        eprintln!(
            "skipped: no Python with torch (RDSR_TORCH_PYTHON, .venv-bench); the dense reference is not compared here"
        );
        return;
    };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/bench/soft_reference.py");
    let dir = tempfile::tempdir().unwrap();
    // Two bumpy icospheres (level 2: 320 faces) in three of the six views at
    // 40x40, at a wide and at the default sharpness: every face meets several pixels.
    // The antialiased outline (the default) is checked on the same meshes.
    let cases = [SoftConfig::soft_union(1e-3, 1e-4), SoftConfig::soft_union(1e-4, 1e-4), SoftConfig::default()];
    for cfg in cases {
        let sigma = cfg.sigma;
        let w = Workload::new(2, 3, 2, 40, 7);
        let path = dir.path().join(format!("case-{sigma}-{:?}.json", cfg.silhouette));
        std::fs::write(&path, serde_json::to_vec(&case(&w, &cfg, 7, true)).unwrap()).unwrap();
        let out = Command::new(&py).arg(&script).args(["check"]).arg(&path).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        println!("{:?} sigma {sigma}: {}", cfg.silhouette, stdout.trim());
        assert!(
            out.status.success(),
            "reference disagrees ({:?}, sigma {sigma}): {stdout}{}",
            cfg.silhouette,
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains("max_abs_value_err"), "no figures from the reference: {stdout}");
    }
}
