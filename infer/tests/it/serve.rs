//! `rdsr-infer serve` on an ephemeral loopback port, as a client sees it:
//! a good drawing gives a closed mesh in every format, byte for byte what
//! `rdsr-infer` writes for the same file; every bad request gets its status
//! and words and the server goes on; a full queue answers 503 and every
//! admitted request is answered; a panic is a 500; a timeout, and a client
//! that goes away, stop the refinement and free its worker.

use crate::common;

use common::*;
use image::{GrayImage, Luma};
use rdsr_infer::reconstruct::{Method, Prediction, Reconstruct};
use rdsr_infer::serve::{Limits, ServeArgs, Served, Service};
use rdsr_infer::sketch_input::{Prepared, SketchConfig};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A server on its own runtime thread, stopped when dropped.
struct Running {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.stop.take().unwrap().send(());
        self.thread.take().unwrap().join().unwrap();
    }
}

fn start(service: Service) -> Running {
    let (tx, rx) = std::sync::mpsc::channel();
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let thread = std::thread::spawn(move || {
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
        rt.block_on(async move {
            let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
            tx.send(listener.local_addr().unwrap()).unwrap();
            let shutdown = async move {
                let _ = stopped.await;
            };
            rdsr_infer::serve::serve(listener, Arc::new(service), shutdown).await.unwrap();
        });
    });
    Running { addr: rx.recv().unwrap(), stop: Some(stop), thread: Some(thread) }
}

fn args(model: Option<&str>) -> ServeArgs {
    ServeArgs {
        model: model.map(Into::into),
        method: None,
        addr: "127.0.0.1:0".parse().unwrap(),
        refinement: Default::default(),
        workers: Some(2),
        queue: 4,
        timeout: 60.0,
        max_body_mb: 8.0,
        quiet: true,
    }
}

/// An answer: status, headers and body.
struct Answer {
    status: u16,
    headers: ureq::http::HeaderMap,
    body: Vec<u8>,
}

impl Answer {
    fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&self.body)))
    }
    fn error(&self) -> String {
        self.json()["error"].as_str().unwrap().to_string()
    }
    fn info(&self) -> serde_json::Value {
        serde_json::from_str(self.headers.get("x-rdsr-info").unwrap().to_str().unwrap()).unwrap()
    }
}

fn agent() -> ureq::Agent {
    ureq::Agent::config_builder()
        .http_status_as_error(false)
        .timeout_global(Some(Duration::from_secs(120)))
        .build()
        .into()
}

fn post(s: &Running, query: &str, body: &[u8]) -> Answer {
    let r = agent().post(&format!("http://{}/api/reconstruct?{query}", s.addr)).send(body);
    answer(r)
}

fn get(s: &Running, path: &str) -> Answer {
    answer(agent().get(&format!("http://{}{path}", s.addr)).call())
}

fn answer(r: Result<ureq::http::Response<ureq::Body>, ureq::Error>) -> Answer {
    let mut r = r.unwrap();
    let status = r.status().as_u16();
    let headers = r.headers().clone();
    let body = r.body_mut().with_config().limit(64 << 20).read_to_vec().unwrap();
    Answer { status, headers, body }
}

fn png(img: &GrayImage) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// A test drawing as a user draws one: dark strokes on white, 256x256.
fn drawing(name: &str) -> Vec<u8> {
    let s = load_l8(name);
    png(&GrayImage::from_fn(s.width() * 2, s.height() * 2, |x, y| Luma([255 - s.get_pixel(x / 2, y / 2)[0]])))
}

/// What `rdsr-infer` writes for the same drawing file and arguments.
fn cli_mesh(drawing: &[u8], format: &str, extra: &[&str]) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("drawing.png");
    std::fs::write(&input, drawing).unwrap();
    let r = std::process::Command::new(env!("CARGO_BIN_EXE_rdsr-infer"))
        .arg(&input)
        .args(["--quiet", "--format", format, "--out"])
        .arg(dir.path())
        .args(extra)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    std::fs::read(dir.path().join(format!("drawing.{format}"))).unwrap()
}

fn glb_positions(bytes: &[u8]) -> Vec<[f32; 3]> {
    let glb = gltf::binary::Glb::from_slice(bytes).unwrap();
    let doc = gltf::Gltf::from_slice(bytes).unwrap();
    let bin = glb.bin.unwrap();
    let prim = doc.meshes().next().unwrap().primitives().next().unwrap();
    prim.reader(|_| Some(&bin)).read_positions().unwrap().collect()
}

#[test]
fn good_drawings_give_the_cli_meshes_in_every_format() {
    let s = start(Service::load(&args(None)).unwrap());
    let sketch = drawing("blob-lumpy_l0_v12.sketch.png");
    let obj = post(&s, "format=obj", &sketch);
    assert_eq!(obj.status, 200, "{}", String::from_utf8_lossy(&obj.body));
    assert_eq!(obj.headers.get("content-type").unwrap(), "model/obj");
    let info = obj.info();
    assert_eq!(info["method"], "inflate");
    assert_eq!(info["refine_steps"], 0);
    assert_eq!(obj.body, cli_mesh(&sketch, "obj", &[]), "the server's OBJ is rdsr-infer's");
    let mesh = rdsr_formats::obj::parse_obj(&obj.body, "answer.obj").unwrap();
    assert_eq!(info["vertices"].as_u64().unwrap() as usize, mesh.positions.len());
    assert_closed_genus0(&mesh, rdsr_formats::topology::topology(&mesh).components);
    let ply = post(&s, "format=ply", &sketch);
    assert_eq!(ply.status, 200);
    assert_eq!(ply.body, cli_mesh(&sketch, "ply", &[]), "the server's PLY is rdsr-infer's");
    let glb = post(&s, "format=glb&detail=1", &sketch);
    assert_eq!(glb.status, 200);
    assert_eq!(glb.headers.get("content-type").unwrap(), "model/gltf-binary");
    assert_eq!(glb.body, cli_mesh(&sketch, "glb", &[]), "the server's glb is rdsr-infer's");
    let from_obj: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.as_vec3().to_array()).collect();
    assert_eq!(glb_positions(&glb.body), from_obj);
    // The detail: not in the header; the kept result has the cleaned
    // sketch and silhouette as 128x128 PNGs.
    assert!(glb.info().get("detail").is_none());
    let id = glb.info()["id"].as_u64().unwrap();
    let kept = get(&s, &format!("/api/result/{id}")).json();
    let detail = &kept["detail"];
    use base64::Engine as _;
    let sil = base64::engine::general_purpose::STANDARD.decode(detail["silhouette_png"].as_str().unwrap()).unwrap();
    assert_eq!(image::load_from_memory(&sil).unwrap().width(), 128);
    assert!(detail["sr_sketch_note"].as_str().unwrap().contains("model"), "{detail}");
    // A kept result: the same mesh in another format, and its info.
    let again = get(&s, &format!("/api/result/{id}/mesh?format=obj"));
    assert_eq!((again.status, &again.body), (200, &obj.body));
    assert_eq!(again.info()["format"], "obj");
    assert_eq!(get(&s, &format!("/api/result/{id}")).json()["faces"], info["faces"]);
    // Refinement on request, without a model (silhouette and regularisers).
    let refined = post(&s, "refine=5", &sketch);
    assert_eq!(refined.status, 200);
    assert_eq!(refined.info()["refine_steps"], 5);
    assert_eq!(refined.body, cli_mesh(&sketch, "obj", &["--refine", "5"]));
    // The page and its assets, health and info.
    let page = get(&s, "/");
    assert!(page.status == 200 && String::from_utf8_lossy(&page.body).contains("/static/app.js"));
    for asset in ["/static/app.js", "/static/three/build/three.module.js", "/static/three/build/three.core.js"] {
        assert_eq!(get(&s, asset).status, 200, "{asset}");
    }
    assert_eq!(get(&s, "/api/health").json()["status"], "ok");
    let i = get(&s, "/api/info").json();
    assert_eq!(i["method"], "inflate");
    assert_eq!(i["version"], env!("CARGO_PKG_VERSION"));
    assert!(i["model"].is_null());
}

#[test]
fn the_shipped_model_serves_what_rdsr_infer_makes() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/fourleg-cpu");
    let s = start(Service::load(&args(Some(model))).unwrap());
    let sketch = drawing("fourleg-dachshund_l0_v00.sketch.png");
    let a = post(&s, "detail=1", &sketch);
    assert_eq!(a.status, 200, "{}", String::from_utf8_lossy(&a.body));
    let info = a.info();
    assert_eq!(info["method"], "sdnet");
    assert_eq!(info["refine_steps"], rdsr_train::refine::DEFAULT_STEPS);
    assert_eq!(a.body, cli_mesh(&sketch, "obj", &["--model", model]), "the server's mesh is rdsr-infer's");
    let kept = get(&s, &format!("/api/result/{}", info["id"])).json();
    let detail = &kept["detail"];
    assert!(detail["sr_sketch_png"].is_string(), "{detail}");
    assert_eq!(detail["losses"].as_array().unwrap().len(), rdsr_train::refine::DEFAULT_STEPS + 1);
    // The inflation is served beside the model.
    let inflated = post(&s, "method=inflate", &sketch);
    assert_eq!(inflated.status, 200);
    assert_eq!(inflated.info()["method"], "inflate");
    let i = get(&s, "/api/info").json();
    assert_eq!(i["preset"]["resolution"], 32);
    assert!(i["sr"].as_str().unwrap().ends_with("sr"), "{i}");
}

#[test]
fn bad_requests_get_their_status_and_words_and_the_server_goes_on() {
    let mut a = args(None);
    a.max_body_mb = 0.2;
    let s = start(Service::load(&a).unwrap());
    let good = drawing("blob-lumpy_l0_v12.sketch.png");
    let full = png(&GrayImage::from_pixel(64, 64, Luma([255])));
    let mut line = GrayImage::from_pixel(64, 64, Luma([255]));
    for x in 8..56 {
        line.put_pixel(x, 32, Luma([0]));
    }
    let truncated = &good[..good.len() / 2];
    let huge = png(&GrayImage::from_pixel(9000, 1, Luma([255])));
    let cases: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        ("", vec![0u8; 300_000], 413, "above this server's limit of 200000 bytes"),
        ("", b"not an image".to_vec(), 422, "the request body: not a PNG or JPEG image"),
        ("", truncated.to_vec(), 422, "the request body: truncated image"),
        ("", full, 422, "empty or uniform image"),
        ("", png(&line), 422, "the strokes enclose nothing"),
        ("", huge, 422, "above the size limit"),
        ("", vec![], 422, "the request body is empty"),
        ("method=sdnet", good.clone(), 422, "--method sdnet needs the server started with --model"),
        ("method=cubes", good.clone(), 422, "unknown method \"cubes\""),
        ("format=stl", good.clone(), 422, "unknown format \"stl\""),
        ("refine=100000", good.clone(), 422, "above this server's limit of 1000 steps"),
        ("refine=-3", good.clone(), 400, "bad query"),
        ("colour=red", good.clone(), 400, "bad query"),
        ("id=a%20b", good.clone(), 422, "id must be"),
    ];
    for (query, body, status, words) in cases {
        let r = post(&s, query, &body);
        assert_eq!(r.status, status, "{query}: {}", String::from_utf8_lossy(&r.body));
        assert!(r.error().contains(words), "{query}: {:?} lacks {words:?}", r.error());
        assert_eq!(r.json()["status"], status);
        assert_eq!(post(&s, "", &good).status, 200, "a good request after {query} / {words}");
    }
    let r = get(&s, "/api/nothing");
    assert_eq!((r.status, r.json()["status"].as_u64()), (404, Some(404)));
    let r = get(&s, "/api/reconstruct");
    assert_eq!((r.status, r.json()["status"].as_u64()), (405, Some(405)));
    let r = get(&s, "/api/progress/%FF");
    assert_eq!((r.status, r.json()["status"].as_u64()), (400, Some(400)));
    assert_eq!(get(&s, "/api/result/999999").status, 404);
    assert_eq!(get(&s, "/api/progress/none").status, 404);
}

/// Opens when the test says (or after a minute): the held reconstructions go on.
#[derive(Clone, Default)]
struct Gate(Arc<(std::sync::Mutex<bool>, std::sync::Condvar)>);

impl Gate {
    fn open(&self) {
        *self.0 .0.lock().unwrap() = true;
        self.0 .1.notify_all();
    }
    fn wait(&self) {
        let (lock, cv) = &*self.0;
        let _open = cv.wait_timeout_while(lock.lock().unwrap(), Duration::from_secs(60), |open| !*open).unwrap();
    }
}

/// A reconstructor that waits for its gate, then inflates (or panics).
struct Slow {
    gate: Gate,
    panics: bool,
}

impl Reconstruct for Slow {
    fn method(&self) -> Method {
        Method::Sphere
    }
    fn label(&self) -> &'static str {
        "slow sphere"
    }
    fn reconstruct(&self, input: &Prepared) -> anyhow::Result<Prediction> {
        if self.panics {
            panic!("a bug in a reconstructor");
        }
        self.gate.wait();
        rdsr_infer::reconstruct::Inflation(Default::default()).reconstruct(input)
    }
}

fn slow_service(gate: Gate, panics: bool, limits: Limits) -> Service {
    let inflate = rdsr_infer::load::load(Method::Inflate, None, Default::default(), Default::default()).unwrap();
    let served =
        |r: Box<dyn Reconstruct>| Served { reconstructor: r, sketch: SketchConfig::default(), refine_steps: 0 };
    let refiner = Arc::new(rdsr_train::refine::Refiner::new(Default::default(), None).unwrap());
    let inflate = rdsr_infer::refine::refinable(inflate, refiner, Default::default());
    Service::new(
        vec![served(Box::new(Slow { gate, panics })), served(inflate)],
        Method::Sphere,
        limits,
        serde_json::json!({}),
        true,
    )
}

#[test]
fn a_full_queue_answers_503_and_every_admitted_request_is_answered() {
    let limits = Limits { workers: 1, queue: 1, ..Limits::default() };
    let gate = Gate::default();
    let s = start(slow_service(gate.clone(), false, limits));
    let good = drawing("blob-lumpy_l0_v12.sketch.png");
    // The held reconstruction keeps its worker and the queue's place until
    // four of the six have been turned away; then the gate opens.
    let done = std::sync::atomic::AtomicUsize::new(0);
    let answers: Vec<Answer> = std::thread::scope(|scope| {
        let hs: Vec<_> = (0..6)
            .map(|_| {
                scope.spawn(|| {
                    let a = post(&s, "", &good);
                    done.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    a
                })
            })
            .collect();
        let t = Instant::now();
        while done.load(std::sync::atomic::Ordering::SeqCst) < 4 && t.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        gate.open();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let ok = answers.iter().filter(|a| a.status == 200).count();
    let busy: Vec<_> = answers.iter().filter(|a| a.status == 503).collect();
    assert_eq!(ok + busy.len(), 6, "statuses: {:?}", answers.iter().map(|a| a.status).collect::<Vec<_>>());
    assert_eq!(ok, 2, "one working and one waiting are answered");
    for b in &busy {
        assert_eq!(b.headers.get("retry-after").unwrap(), "1");
        assert!(b.error().contains("busy"), "{}", b.error());
    }
    for a in answers.iter().filter(|a| a.status == 200) {
        assert!(rdsr_formats::obj::parse_obj(&a.body, "a.obj").unwrap().positions.len() > 100);
    }
    assert_eq!(post(&s, "", &good).status, 200);
}

#[test]
fn a_panic_is_a_500_and_the_server_goes_on() {
    let s = start(slow_service(Gate::default(), true, Limits { workers: 1, ..Limits::default() }));
    let good = drawing("blob-lumpy_l0_v12.sketch.png");
    for _ in 0..2 {
        let r = post(&s, "", &good);
        assert_eq!(r.status, 500);
        assert!(r.error().contains("a bug in a reconstructor"), "{}", r.error());
        assert_eq!(post(&s, "method=inflate", &good).status, 200);
    }
}

#[test]
fn a_timeout_stops_the_refinement_and_frees_its_worker() {
    let limits = Limits { workers: 1, queue: 0, timeout: Duration::from_secs(5), ..Limits::default() };
    let s = start(slow_service(Gate::default(), false, limits));
    let good = drawing("blob-lumpy_l0_v12.sketch.png");
    // 1000 steps take far longer than 5 s; the progress is visible meanwhile.
    let t = Instant::now();
    let (r, seen) = std::thread::scope(|scope| {
        let h = scope.spawn(|| post(&s, "method=inflate&refine=1000&id=slow-1", &good));
        let mut seen = None;
        while !h.is_finished() && seen.is_none() {
            let p = get(&s, "/api/progress/slow-1");
            if p.status == 200 && p.json()["state"] == "refining" && p.json()["step"].as_u64() > Some(0) {
                seen = Some(p.json());
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        (h.join().unwrap(), seen)
    });
    assert_eq!(r.status, 504, "{}", String::from_utf8_lossy(&r.body));
    assert!(r.error().contains("longer than this server's limit"), "{}", r.error());
    assert!(t.elapsed() < Duration::from_secs(15));
    let seen = seen.expect("the refinement's progress was never seen");
    assert_eq!(seen["steps"], 1000, "{seen}");
    // The worker is freed at the refinement's next step: a good request is
    // answered (it would be 503 while the cancelled one still held the only place).
    answered_within(&s, &good, Duration::from_secs(10));
}

/// Waits until a good request is answered 200 (503 while the only place is held).
fn answered_within(s: &Running, good: &[u8], limit: Duration) {
    let t = Instant::now();
    loop {
        let a = post(s, "method=inflate", good);
        if a.status == 200 {
            return;
        }
        assert_eq!(a.status, 503, "{}", String::from_utf8_lossy(&a.body));
        assert!(t.elapsed() < limit, "the abandoned refinement kept its worker");
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn a_client_that_goes_away_stops_its_refinement() {
    use std::io::Write as _;
    let limits = Limits { workers: 1, queue: 0, ..Limits::default() };
    let s = start(slow_service(Gate::default(), false, limits));
    let good = drawing("blob-lumpy_l0_v12.sketch.png");
    let mut stream = std::net::TcpStream::connect(s.addr).unwrap();
    let head = format!(
        "POST /api/reconstruct?method=inflate&refine=1000&id=gone HTTP/1.1\r\nHost: {}\r\nContent-Type: image/png\r\n\
         Content-Length: {}\r\n\r\n",
        s.addr,
        good.len()
    );
    stream.write_all(head.as_bytes()).unwrap();
    stream.write_all(&good).unwrap();
    let t = Instant::now();
    loop {
        let p = get(&s, "/api/progress/gone");
        if p.status == 200 && p.json()["state"] == "refining" {
            break;
        }
        assert!(t.elapsed() < Duration::from_secs(30), "the refinement never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(stream);
    answered_within(&s, &good, Duration::from_secs(10));
    assert_eq!(get(&s, "/api/progress/gone").status, 404, "the progress of a request whose client left is gone");
}

/// A raw HTTP/1.1 exchange on its own connection: the request head, then the
/// body written whole before anything is read (as Python's `urllib` and
/// `requests` do); what the server answered, status line first.
fn raw_exchange(s: &Running, extra_headers: &str, body_len: usize, send_body: bool) -> String {
    use std::io::{Read as _, Write as _};
    let mut stream = std::net::TcpStream::connect(s.addr).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let head = format!(
        "POST /api/reconstruct HTTP/1.1\r\nHost: {}\r\nContent-Type: image/png\r\nContent-Length: {body_len}\r\n{extra_headers}\r\n",
        s.addr
    );
    stream.write_all(head.as_bytes()).unwrap();
    if send_body {
        let chunk = vec![0u8; 1 << 16];
        let mut left = body_len;
        while left > 0 {
            let n = left.min(chunk.len());
            stream.write_all(&chunk[..n]).expect("the server closed the connection while the body was being sent");
            left -= n;
        }
    }
    let mut answer = Vec::new();
    let _ = stream.read_to_end(&mut answer);
    String::from_utf8_lossy(&answer).into_owned()
}

#[test]
fn an_over_limit_body_gets_a_413_that_every_client_reads() {
    let mut a = args(None);
    a.max_body_mb = 0.2;
    let s = start(Service::load(&a).unwrap());
    // 20 MB written without waiting: the server reads and drops it, then answers.
    let r = raw_exchange(&s, "", 20_000_000, true);
    assert!(r.starts_with("HTTP/1.1 413"), "{}", r.lines().next().unwrap_or(""));
    assert!(r.contains("above this server's limit of 200000 bytes"), "{r}");
    // With Expect: 100-continue the 413 comes at once, and no body is asked for.
    let r = raw_exchange(&s, "Expect: 100-continue\r\n", 20_000_000, false);
    assert!(r.starts_with("HTTP/1.1 413"), "{}", r.lines().next().unwrap_or(""));
    assert!(!r.contains("100 Continue"), "{r}");
    // The server goes on.
    assert_eq!(post(&s, "", &drawing("blob-lumpy_l0_v12.sketch.png")).status, 200);
}
