//! `rdsr-preview`: contact sheets of synthetic shards (layout, tile pixels,
//! labels, the "no sketch" mark, determinism, sample selection) and the
//! binary (object ids through the manifest, shard paths, `--all`, errors).

use rdsr_formats::camera::{Camera, CameraRecord};
use rdsr_formats::font::{draw_text, text_height};
use rdsr_formats::meta::{
    Generator, Manifest, ManifestShard, Normalisation, Pca, SampleMeta, Source, View, SCHEMA_VERSION,
};
use rdsr_formats::picture::picture;
use rdsr_formats::png::{decode, encode_l16, encode_l8, encode_rgb8, Layout};
use rdsr_formats::shard::{read_shard, DecodedSample, ShardWriter};
use rdsr_npr::stage::preview::*;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The synthetic images of one sample: every member differs from the
/// others and from pixel to pixel, so a misplaced tile shows.
struct Images {
    normal: Vec<u8>,
    depth: Vec<u16>,
    mask: Vec<u8>,
    sils: [Vec<u8>; 6],
    sketch: Option<Vec<u8>>,
}

fn images(w: usize, h: usize, seed: usize, sketch: bool) -> Images {
    let n = w * h;
    let inside = |i: usize| {
        let (x, y) = ((i % w) as i64 - w as i64 / 2, (i / w) as i64 - h as i64 / 2);
        4 * (x * x + y * y) < (w.min(h) as i64).pow(2)
    };
    let normal = (0..n).flat_map(|i| [(i * 7 + seed) as u8, (i * 13 + 2 * seed) as u8, (i / 3 + 50) as u8]).collect();
    let depth = (0..n).map(|i| if inside(i) { 1 + ((i * 7 + seed) % 65000) as u16 } else { 0 }).collect();
    let mask = (0..n).map(|i| if inside(i) { 255 } else { 0 }).collect();
    let sils = std::array::from_fn(|k| (0..n).map(|i| ((i % w) * (k + 2) + (i / w) * 3 + seed) as u8).collect());
    let sketch = sketch.then(|| (0..n).map(|i| if matches!((i % w + i / w) % 5, 0) { 0 } else { 255 }).collect());
    Images { normal, depth, mask, sils, sketch }
}

fn camera(w: u32, h: u32) -> CameraRecord {
    CameraRecord::new(
        Camera {
            position: [0.0, 0.0, 3.0],
            target: [0.0; 3],
            up: [0.0, 1.0, 0.0],
            fov_y_deg: 30.0,
            width: w,
            height: h,
        },
        1.8,
        4.2,
    )
}

fn meta(object: &str, split: &str, level: u32, view: usize, w: u32, h: u32, has_sketch: bool) -> SampleMeta {
    let eye = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    SampleMeta {
        schema_version: SCHEMA_VERSION,
        key: format!("{object}_l{level}_v{view:02}"),
        object: object.into(),
        category: object.split('-').next().unwrap().into(),
        split: split.into(),
        level,
        view: View {
            view,
            viewpoint: view / 12,
            up: view / 3 % 4,
            scale_index: view % 3,
            object_scale: 1.0,
            model_to_world: eye,
            front: camera(w, h),
            silhouettes: (0..6).map(|_| camera(w, h)).collect(),
        },
        depth: serde_json::json!({"z_min": 1.8, "z_max": 4.2, "background": 0}),
        normal_encoding: "test".into(),
        level_mesh: format!("prep/{object}/level{level}.ply"),
        level_sha256: "0".repeat(64),
        normalisation: Normalisation { center: [0.0; 3], scale: 1.0 },
        pca: Pca { eigenvalues: [3.0, 2.0, 1.0], axes: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] },
        source: Source {
            collection: "test".into(),
            path: "x.off".into(),
            sha256: "0".repeat(64),
            format: "off".into(),
        },
        has_sketch,
        generator: Generator::new("test"),
    }
}

/// A shard of `object` with the given `(level, view, has sketch)` samples of `w x h`.
fn shard_bytes(object: &str, split: &str, samples: &[(u32, usize, bool)], w: u32, h: u32) -> Vec<u8> {
    let mut sw = ShardWriter::new();
    for (i, &(level, view, sk)) in samples.iter().enumerate() {
        let m = meta(object, split, level, view, w, h, sk);
        let im = images(w as usize, h as usize, i * 11 + level as usize, sk);
        let mut members: Vec<(&str, Vec<u8>)> = vec![
            ("depth.png", encode_l16(&im.depth, w, h)),
            ("json", serde_json::to_vec_pretty(&m).unwrap()),
            ("mask.png", encode_l8(&im.mask, w, h)),
            ("normal.png", encode_rgb8(&im.normal, w, h)),
        ];
        const SIL: [&str; 6] = ["sil0.png", "sil1.png", "sil2.png", "sil3.png", "sil4.png", "sil5.png"];
        for (k, s) in im.sils.iter().enumerate() {
            members.push((SIL[k], encode_l8(s, w, h)));
        }
        if let Some(s) = &im.sketch {
            members.push(("sketch.png", encode_l8(s, w, h)));
        }
        sw.add_sample(&m.key, &members);
    }
    sw.finish()
}

fn decoded(dir: &Path, object: &str, samples: &[(u32, usize, bool)], w: u32, h: u32) -> Vec<DecodedSample> {
    let p = dir.join(format!("{object}.tar"));
    std::fs::write(&p, shard_bytes(object, "train", samples, w, h)).unwrap();
    read_shard(&p).unwrap().iter().map(|r| r.decode(&p).unwrap()).collect()
}

fn px(rgb: &[u8], width: usize, x: usize, y: usize) -> [u8; 3] {
    let o = 3 * (y * width + x);
    [rgb[o], rgb[o + 1], rgb[o + 2]]
}

const W: u32 = 72;
const H: u32 = 60;

#[test]
fn sheet_size_follows_the_layout() {
    let dir = tempfile::tempdir().unwrap();
    let s = decoded(dir.path(), "cat-a", &[(0, 0, true), (2, 13, false)], W, H);
    for scale in [1usize, 2] {
        let (w, h, rgb) = contact_sheet(&s, &SheetOptions { scale });
        let t = rdsr_formats::font::text_height(scale);
        let (tw, th) = (W as usize * scale, H as usize * scale);
        // margins 6, 10 tiles 3 apart; header line (the font's line height) + 8; per row key line + 4,
        // labels + 3, tiles; rows 9 apart.
        assert_eq!(w as usize, 6 + 10 * tw + 9 * 3 + 6);
        assert_eq!(h as usize, 6 + t + 8 + 2 * (t + 4 + t + 3 + th) + 9 + 6);
        assert_eq!(rgb.len(), 3 * (w * h) as usize);
        let l = SheetLayout::for_samples(&s, &SheetOptions { scale });
        assert_eq!((l.width, l.height), (w as usize, h as usize));
        assert_eq!(l.tile_origin(1, 9), (6 + 9 * (tw + 3), 6 + t + 8 + (t + 4 + t + 3 + th) + 9 + t + 4 + t + 3));
        // The margins are background.
        assert!(
            (0..w as usize)
                .all(|x| px(&rgb, w as usize, x, 0) == BACKGROUND
                    && px(&rgb, w as usize, x, h as usize - 1) == BACKGROUND)
        );
    }
    // Mixed sizes: cells take the largest image.
    let small = decoded(dir.path(), "cat-b", &[(0, 0, true)], 20, 30);
    let both: Vec<DecodedSample> = s.iter().cloned().chain(small).collect();
    let l = SheetLayout::for_samples(&both, &SheetOptions::default());
    assert_eq!((l.tile_w, l.tile_h, l.rows), (W as usize, H as usize, 3));
    let (w, h, _) = contact_sheet(&both, &SheetOptions::default());
    assert_eq!((w as usize, h as usize), (l.width, l.height));
}

#[test]
fn tiles_hold_the_source_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let s = decoded(dir.path(), "cat-a", &[(0, 0, true), (1, 5, true), (2, 35, false)], W, H);
    for scale in [1usize, 2] {
        let opts = SheetOptions { scale };
        let (sw, _, rgb) = contact_sheet(&s, &opts);
        let sw = sw as usize;
        let l = SheetLayout::for_samples(&s, &opts);
        for (r, smp) in s.iter().enumerate() {
            let dg = depth_grey(&smp.depth);
            for y in 0..H as usize {
                for x in 0..W as usize {
                    let i = y * W as usize + x;
                    let g = |v: u8| [v, v, v];
                    let mut want = vec![
                        [smp.normal[3 * i], smp.normal[3 * i + 1], smp.normal[3 * i + 2]],
                        g(dg[i]),
                        g(smp.mask[i]),
                    ];
                    want.extend(smp.silhouettes.iter().map(|sil| g(sil[i])));
                    if let Some(sk) = &smp.sketch {
                        want.push(g(sk[i]));
                    }
                    for (c, want) in want.iter().enumerate() {
                        let (tx, ty) = l.tile_origin(r, c);
                        for (dx, dy) in [(0, 0), (scale - 1, 0), (0, scale - 1), (scale - 1, scale - 1)] {
                            let got = px(&rgb, sw, tx + x * scale + dx, ty + y * scale + dy);
                            assert_eq!(got, *want, "scale {scale} row {r} tile {c} pixel ({x}, {y})");
                        }
                    }
                }
            }
            // Depth: background black, object grey from white (nearest) down.
            let fg: Vec<usize> = (0..smp.depth.len()).filter(|&i| smp.depth[i] != 0).collect();
            assert!((0..smp.depth.len()).all(|i| (smp.depth[i] == 0) == (dg[i] == 0)));
            let near = *fg.iter().min_by_key(|&&i| smp.depth[i]).unwrap();
            let far = *fg.iter().max_by_key(|&&i| smp.depth[i]).unwrap();
            assert_eq!((dg[near], dg[far]), (255, DEPTH_FAR_GREY));
            for &a in &fg {
                for &b in fg.iter().step_by(97) {
                    if smp.depth[a] < smp.depth[b] {
                        assert!(dg[a] >= dg[b]);
                    }
                }
            }
        }
        // Row 2 has no sketch: its tile is the mark (fill, cross, words), not an image.
        let (tx, ty) = l.tile_origin(2, 9);
        let (tw, th) = (l.tile_w, l.tile_h);
        let tile: Vec<[u8; 3]> =
            (ty..ty + th).flat_map(|y| (tx..tx + tw).map(move |x| (x, y))).map(|(x, y)| px(&rgb, sw, x, y)).collect();
        let count = |c: [u8; 3]| tile.iter().filter(|&&p| p == c).count();
        assert!(count(NO_SKETCH_FILL) > tile.len() / 2, "scale {scale}");
        assert!(count(NO_SKETCH_MARK) > 2 * th, "the cross");
        // The words, anti-aliased: white on the dark box, with greys between.
        let grey_between = |p: &[u8; 3]| p[0] == p[1] && p[1] == p[2] && p[0] > BACKGROUND[0];
        assert!(tile.iter().filter(|p| grey_between(p)).count() > 20, "the words");
        assert_eq!(px(&rgb, sw, tx, ty), NO_SKETCH_MARK, "the cross reaches the corners");
        assert_eq!(px(&rgb, sw, tx + tw - 1, ty), NO_SKETCH_MARK);
        let words = tile.iter().filter(|p| grey_between(p)).count();
        assert_eq!(count(NO_SKETCH_FILL) + count(NO_SKETCH_MARK) + words + count(BACKGROUND), tile.len());
        assert!(count(NO_SKETCH_TEXT) <= words);
    }
}

/// The pixels of `text` drawn alone on the background in a band of the sheet's width.
fn band_with(text: &str, width: usize, x: usize, color: [u8; 3], scale: usize, max_w: usize) -> Vec<u8> {
    let mut band = picture(width, text_height(scale), BACKGROUND);
    draw_text(&mut band, x, 0, text, color, scale, max_w);
    band.into_raw()
}

/// Pixels inked by text (anti-aliased: any colour but the background).
fn inked(band: &[u8]) -> usize {
    band.chunks(3).filter(|p| *p != BACKGROUND).count()
}

fn band_of(rgb: &[u8], width: usize, y: usize, scale: usize) -> Vec<u8> {
    rgb[3 * width * y..3 * width * (y + text_height(scale))].to_vec()
}

#[test]
fn labels_are_drawn_in_their_bands() {
    let dir = tempfile::tempdir().unwrap();
    let s = decoded(dir.path(), "chair-0042", &[(0, 13, true), (2, 26, false)], W, H);
    for scale in [1usize, 2] {
        let opts = SheetOptions { scale };
        let (sw, _, rgb) = contact_sheet(&s, &opts);
        let sw = sw as usize;
        let l = SheetLayout::for_samples(&s, &opts);
        let inner = sw - 2 * MARGIN;
        let (hx, hy) = l.header_origin();
        assert_eq!(band_of(&rgb, sw, hy, scale), band_with(&header_label(2), sw, hx, HEADER_COLOR, scale, inner));
        for (r, smp) in s.iter().enumerate() {
            let label = row_label(smp);
            assert!(
                label.starts_with(&format!(
                    "chair-0042_l{}_v{}   split train   category chair   level {}",
                    smp.meta.level, smp.meta.view.view, smp.meta.level
                )),
                "{label}"
            );
            let (kx, ky) = l.key_origin(r);
            let band = band_of(&rgb, sw, ky, scale);
            assert_eq!(band, band_with(&label, sw, kx, KEY_COLOR, scale, inner), "row {r} key line");
            assert!(inked(&band) > 100 * scale * scale);
            // Tile labels: each column's label band is exactly its label.
            let (_, ly) = l.label_origin(r, 0);
            let mut want = picture(sw, text_height(scale), BACKGROUND);
            for (c, text) in TILE_LABELS.iter().enumerate() {
                let (lx, _) = l.label_origin(r, c);
                draw_text(&mut want, lx, 0, text, LABEL_COLOR, scale, l.tile_w);
                let n = (0..text_height(scale))
                    .flat_map(|y| (lx..lx + l.tile_w).map(move |x| (x, y)))
                    .filter(|&(x, y)| px(&rgb, sw, x, ly + y) != BACKGROUND)
                    .count();
                assert!(n >= 10 * scale * scale, "row {r} label {text}: {n} pixels");
            }
            assert_eq!(band_of(&rgb, sw, ly, scale), want.into_raw(), "row {r} tile labels");
        }
        // The gaps between bands are background, and the separator line is drawn.
        let (_, ky) = l.key_origin(1);
        let sep = l.separator_y(0);
        assert!(sep < ky);
        assert!((MARGIN..sw - MARGIN).all(|x| px(&rgb, sw, x, sep) == SEPARATOR_COLOR));
        assert!((0..sw).all(|x| px(&rgb, sw, x, ky - 1) == BACKGROUND));
    }
}

#[test]
fn output_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let samples = [(0, 0, true), (2, 26, false)];
    let a = decoded(dir.path(), "cat-a", &samples, W, H);
    let b = decoded(dir.path(), "cat-a", &samples, W, H);
    let (w1, h1, r1) = contact_sheet(&a, &SheetOptions::default());
    let (w2, h2, r2) = contact_sheet(&b, &SheetOptions::default());
    assert_eq!((w1, h1), (w2, h2));
    assert!(r1 == r2);
    assert!(encode_sheet(w1, h1, &r1) == encode_sheet(w2, h2, &r2));
    let back = decode(&encode_sheet(w1, h1, &r1), Layout::Rgb8).unwrap();
    assert_eq!((back.width, back.height), (w1, h1));
    assert!(back.bytes == r1);
}

/// Every level and view of a real shard's numbering: 3 x 36 samples.
fn full_grid() -> Vec<(u32, usize, bool)> {
    (0..3).flat_map(|l| (0..36).map(move |v| (l, v, false))).collect()
}

#[test]
fn default_selection_spreads_levels_and_views() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cat-a.tar");
    std::fs::write(&p, shard_bytes("cat-a", "val", &full_grid(), 8, 8)).unwrap();
    let keys = |levels: &[u32], n| load_samples(&p, levels, n).unwrap().into_iter().map(|s| s.key).collect::<Vec<_>>();
    assert_eq!(
        keys(&[0, 2], 6),
        ["cat-a_l0_v00", "cat-a_l0_v13", "cat-a_l0_v26", "cat-a_l2_v00", "cat-a_l2_v13", "cat-a_l2_v26"]
    );
    assert_eq!(keys(&[0, 2], 1), ["cat-a_l0_v00"]);
    assert_eq!(keys(&[1], 2), ["cat-a_l1_v00", "cat-a_l1_v13"]);
    let e = load_samples(&p, &[4], 1).unwrap_err().to_string();
    assert!(e.contains("cat-a.tar") && e.contains("level 4 (levels present: 0, 1, 2)"), "{e}");
}

/// `OUT` with shards of two objects and their manifest.
fn out_dir(dir: &Path) -> PathBuf {
    let out = dir.join("out");
    let mut shards = Vec::new();
    for (object, split) in [("cat-a", "train"), ("dog-b", "test")] {
        let path = format!("{split}/{object}.tar");
        let full = out.join("shards").join(&path);
        std::fs::create_dir_all(full.parent().unwrap()).unwrap();
        let samples: Vec<(u32, usize, bool)> = full_grid().into_iter().filter(|&(_, v, _)| v % 13 == 0).collect();
        let bytes = shard_bytes(object, split, &samples, 24, 20);
        std::fs::write(&full, &bytes).unwrap();
        shards.push(ManifestShard {
            path,
            object: object.into(),
            split: split.into(),
            category: object.split('-').next().unwrap().into(),
            samples: samples.len(),
            bytes: bytes.len() as u64,
            sha256: rdsr_formats::hash::sha256_hex(&bytes),
            has_sketches: false,
        });
    }
    let m = Manifest {
        schema_version: SCHEMA_VERSION,
        generator: Generator::new("test"),
        config_sha256: "0".repeat(64),
        config: serde_json::json!({}),
        samples: [("test".to_string(), 9), ("train".to_string(), 9)].into_iter().collect(),
        shards,
    };
    std::fs::write(manifest_path(&out), serde_json::to_vec_pretty(&m).unwrap()).unwrap();
    out
}

fn preview(args: &[&str]) -> (i32, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_rdsr-preview")).args(args).output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stdout).into(),
        String::from_utf8_lossy(&o.stderr).into(),
    )
}

fn sheet_of(png: &Path) -> (u32, u32, Vec<u8>) {
    let d = decode(&std::fs::read(png).unwrap(), Layout::Rgb8).unwrap();
    (d.width, d.height, d.bytes)
}

#[test]
fn binary_writes_the_library_sheet() {
    let dir = tempfile::tempdir().unwrap();
    let out = out_dir(dir.path());
    let (o, od) = (dir.path().join("sheets/one.png"), out.to_str().unwrap());
    let (code, stdout, stderr) = preview(&["cat-a", "--out-dir", od, "--out", o.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("6 samples from 1 shard"), "{stdout}");
    let shard = out.join("shards/train/cat-a.tar");
    let want = contact_sheet(&load_samples(&shard, &[0, 2], 6).unwrap(), &SheetOptions::default());
    assert!(sheet_of(&o) == want);
    // The same by path, and byte-identical on a rerun.
    let o2 = dir.path().join("two.png");
    let (code, _, stderr) = preview(&[shard.to_str().unwrap(), "--out", o2.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(std::fs::read(&o).unwrap(), std::fs::read(&o2).unwrap());
    // Several inputs, levels, samples and scale.
    let (code, _, stderr) = preview(&[
        "dog-b",
        "cat-a",
        "--out-dir",
        od,
        "--out",
        o2.to_str().unwrap(),
        "--levels",
        "1",
        "--samples",
        "2",
        "--scale",
        "2",
    ]);
    assert_eq!(code, 0, "{stderr}");
    let mut s = load_samples(&out.join("shards/test/dog-b.tar"), &[1], 2).unwrap();
    s.extend(load_samples(&shard, &[1], 2).unwrap());
    assert_eq!(
        s.iter().map(|s| s.key.as_str()).collect::<Vec<_>>(),
        ["dog-b_l1_v00", "dog-b_l1_v26", "cat-a_l1_v00", "cat-a_l1_v26"]
    );
    assert!(sheet_of(&o2) == contact_sheet(&s, &SheetOptions { scale: 2 }));
    // --all: one row per object, in manifest order.
    let (code, stdout, stderr) = preview(&["--all", "--out-dir", od, "--out", o2.to_str().unwrap()]);
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("2 samples from 2 shards"), "{stdout}");
    let mut s = load_samples(&shard, &[0, 2], 1).unwrap();
    s.extend(load_samples(&out.join("shards/test/dog-b.tar"), &[0, 2], 1).unwrap());
    assert!(sheet_of(&o2) == contact_sheet(&s, &SheetOptions::default()));
    // No temporary files left beside the outputs.
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .filter(|n| n.to_string_lossy().starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn binary_errors_are_clear() {
    let dir = tempfile::tempdir().unwrap();
    let out = out_dir(dir.path());
    let (od, png) = (out.to_str().unwrap(), dir.path().join("x.png"));
    let png = png.to_str().unwrap();
    let fails = |args: &[&str], needles: &[&str]| {
        let (code, _, stderr) = preview(args);
        assert_ne!(code, 0, "{args:?}");
        for n in needles {
            assert!(stderr.contains(n), "{args:?}: {stderr}");
        }
        assert!(!Path::new(png).exists(), "{args:?} wrote a sheet");
    };
    let e = ["rdsr-preview: error: "];
    fails(
        &["cat-x", "--out-dir", od, "--out", png],
        &[e[0], "unknown object 'cat-x'", "manifest.json", "did you mean cat-a?"],
    );
    fails(
        &["nope", "--out-dir", od, "--out", png],
        &[e[0], "unknown object 'nope'", "2 objects there, e.g. cat-a, dog-b"],
    );
    let missing = dir.path().join("missing");
    fails(
        &["cat-a", "--out-dir", missing.to_str().unwrap(), "--out", png],
        &[e[0], "manifest.json", "rdsr-render manifest"],
    );
    fails(&["--all", "--out-dir", missing.to_str().unwrap(), "--out", png], &[e[0], "manifest.json"]);
    // A truncated shard and a file that is not a tar at all.
    let shard = out.join("shards/train/cat-a.tar");
    let bytes = std::fs::read(&shard).unwrap();
    std::fs::write(&shard, &bytes[..bytes.len() - 1024]).unwrap();
    fails(&["cat-a", "--out-dir", od, "--out", png], &[e[0], "cat-a.tar", "truncated"]);
    let junk = dir.path().join("junk.tar");
    std::fs::write(&junk, b"this is not a shard").unwrap();
    fails(&[junk.to_str().unwrap(), "--out", png], &[e[0], "junk.tar"]);
    fails(&[dir.path().join("absent.tar").to_str().unwrap(), "--out", png], &[e[0], "absent.tar"]);
    // A level the shard lacks.
    fails(&["dog-b", "--out-dir", od, "--out", png, "--levels", "3"], &[e[0], "dog-b.tar", "level 3"]);
    // Usage errors come from clap.
    fails(&["--out", png], &["SHARD_OR_OBJECT"]);
    fails(&["cat-a", "--all", "--out", png], &["cannot be used with"]);
    fails(&["cat-a", "--out", png, "--scale", "3"], &["--scale"]);
}
