//! `--shards http://...` and `--shards 'pipe:...'`: an SR run of a few
//! steps on the example data's shards served over loopback gives the same
//! weights, bit for bit, as the run from the folder, also when the server
//! cuts a body midway or is briefly unavailable (retried); a 404, a wrong
//! hash and a server that is not there are errors naming the URL. Alone in
//! its process (tests/support/alone.rs): Burn's device RNG is process-wide.

use crate::common;

use crate::http_server;

use common::*;
use http_server::{Fault, FileServer};
use rdsr_train::data::{open_shard, Split};
use rdsr_train::location::Location;
use rdsr_train::tasks::sr::train;
use std::path::{Path, PathBuf};

fn run_weights(shards: &Path, out: &Path) -> Vec<f32> {
    let mut cfg = tiny_config(16, 5);
    cfg.train.checkpoint_every = 0;
    cfg.loss.perceptual_weight = 0.0;
    train(&options(cfg.clone(), shards, out)).unwrap();
    weights(&load_latest(out, &cfg))
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn shards_from_a_url_or_a_pipe_train_like_the_folder() {
    if crate::alone::rerun_alone(module_path!(), "shards_from_a_url_or_a_pipe_train_like_the_folder") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rendered = render_example(&dir.path().join("render"), "blob", "lumpy");
    let keys: Vec<String> = (0..10).map(|v| format!("blob-lumpy_l0_v{:02}", v * 3)).collect();
    let shards = repack(&rendered, &keys, dir.path());
    let local = run_weights(&shards, &dir.path().join("run-dir"));
    assert!(!local.is_empty());

    // Over HTTP, with the manifest unavailable once and the train shard cut midway twice.
    let server = FileServer::start(dir.path().into());
    server.fault("shards/manifest.json", Fault::Unavailable, 1);
    server.fault("shards/train/example.tar", Fault::CutMidway, 2);
    let url = PathBuf::from(format!("{}/shards/", server.base));
    let remote = run_weights(&url, &dir.path().join("run-http"));
    assert!(same_bits(&local, &remote), "the weights from the URL differ from the folder's");
    assert!(server.hits("shards/manifest.json") >= 2, "the 503 was not retried");
    // Two cut bodies, then one whole one for each epoch that reads it.
    assert!(server.hits("shards/train/example.tar") >= 3, "{}", server.hits("shards/train/example.tar"));

    // From a pipe (webdataset's `pipe:`), here `cat`.
    let pipe = PathBuf::from(format!("pipe:cat {}/{{}}", shards.display()));
    let piped = run_weights(&pipe, &dir.path().join("run-pipe"));
    assert!(same_bits(&local, &piped), "the weights from the pipe differ from the folder's");

    // The same samples in the same order, split by split.
    let a = Split::open(&shards, "train").unwrap();
    let b = Split::open(&url, "train").unwrap();
    assert_eq!(a.manifest_sha256, b.manifest_sha256);
    let sa = open_shard(&a.shards[0], true).unwrap();
    let sb = open_shard(&b.shards[0], true).unwrap();
    assert_eq!(sa, sb);
    assert!(b.shards[0].path.display().to_string().starts_with("http://127.0.0.1:"));

    // A wrong hash is named with its URL (and --skip-corrupt goes on without it).
    server.fault("shards/val/example.tar", Fault::Corrupt, usize::MAX);
    let val = Split::open(&url, "val").unwrap();
    let e = open_shard(&val.shards[0], true).unwrap_err().to_string();
    assert!(e.contains(&format!("{}/shards/val/example.tar", server.base)) && e.contains("does not match"), "{e}");

    // A 404 is final (not retried) and named.
    let e = Split::open(&PathBuf::from(format!("{}/nothing/", server.base)), "train").unwrap_err().to_string();
    assert!(e.contains(&format!("{}/nothing/manifest.json", server.base)) && e.contains("404"), "{e}");
    assert_eq!(server.hits("nothing/manifest.json"), 1);
    // A missing shard stops the run with its URL.
    std::fs::remove_file(shards.join("train/example.tar")).unwrap();
    let mut cfg = tiny_config(16, 2);
    cfg.train.checkpoint_every = 0;
    let e = format!("{:#}", train(&options(cfg, &url, &dir.path().join("run-404"))).unwrap_err());
    assert!(e.contains(&format!("{}/shards/train/example.tar", server.base)) && e.contains("404"), "{e}");

    // A server that is not there: tried, then named.
    let gone = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        format!("http://{}/shards", l.local_addr().unwrap())
    };
    let t = std::time::Instant::now();
    let e = Location::parse(&gone).unwrap().join("manifest.json").read_all().unwrap_err().to_string();
    assert!(e.contains(&format!("{gone}/manifest.json")) && e.contains("unreachable after 5 tries"), "{e}");
    assert!(t.elapsed().as_secs_f64() >= 2.5, "no backoff between the tries");
}
