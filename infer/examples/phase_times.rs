//! Time of the preprocessing and the inflation of one sketch file, median of 20 runs.
fn main() {
    let path = std::path::PathBuf::from(std::env::args().nth(1).unwrap());
    let cfg = rdsr_infer::sketch_input::SketchConfig::default();
    let (mut tp, mut ti) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let t = std::time::Instant::now();
        let p = rdsr_infer::sketch_input::prepare_file(&path, None, &cfg).unwrap();
        tp.push(t.elapsed().as_secs_f64() * 1e3);
        let t = std::time::Instant::now();
        let m = rdsr_infer::inflate::inflate(&p.mask, &Default::default()).unwrap();
        ti.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(m);
    }
    tp.sort_by(f64::total_cmp);
    ti.sort_by(f64::total_cmp);
    println!("prepare {:.2} ms, inflate {:.2} ms (medians of 20)", tp[10], ti[10]);
}
