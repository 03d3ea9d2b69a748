//! The silhouettes (SoftRas' union and the antialiased outline) and their
//! vertex gradients against an independent dense PyTorch implementation of
//! the same formulas over every pixel-face pair (`tests/bench/soft_reference.py`, float64): values within 1e-5,
//! gradients within 1e-4 of the largest. torch lives in the benchmark venv
//! (`make .venv-bench/.done`); without it the test prints "skipped"
//! (a failure under `RDSR_REQUIRE_ALL=1`).

use crate::skip;
use rdsr_npr::render::silhouette::SilhouetteConfig;
use rdsr_npr::render::silhouette_workload::{case, Workload};
use std::path::Path;
use std::process::Command;

#[test]
fn soft_silhouettes_match_the_dense_pytorch_reference() {
    let Some(py) = skip::torch_python("the dense reference is not compared here") else { return };
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/bench/soft_reference.py");
    let dir = tempfile::tempdir().unwrap();
    // Two bumpy icospheres (level 2: 320 faces) in three of the six views at
    // 40x40, at a wide and at the default sharpness: every face meets several pixels.
    // The antialiased outline (the default) is checked on the same meshes.
    let cases = [
        SilhouetteConfig::soft_union(1e-3, 1e-4),
        SilhouetteConfig::soft_union(1e-4, 1e-4),
        SilhouetteConfig::default(),
    ];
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
