//! Fuzzing of the OFF, PLY (ASCII and binary) and OBJ readers without
//! cargo-fuzz (which needs a nightly toolchain): proptest properties that run
//! in the normal `cargo test`, and one ignored, time-bounded loop of random
//! generation and mutation (`make fuzz`, or
//! `FUZZ_SECONDS=30 cargo test --release -p rdsr-formats --test it fuzz_readers:: -- --ignored --nocapture`).
//!
//! Every input goes through `io::parse_mesh` (and, when it parses,
//! `clean::clean` and `topology::topology`) under `catch_unwind`, and is
//! checked against the readers' contract:
//!
//! * no panic, no run longer than a second, no allocation out of proportion
//!   to the input (a counting global allocator measures every call);
//! * an error names the file it was given, its Display string contains that
//!   name, and a line number, where there is one, lies inside a text file;
//! * a parsed mesh has finite coordinates and face indices in range; cleaning
//!   it either fails with `Empty` or gives a mesh without degenerate faces or
//!   unused vertices;
//! * a valid file parses to the mesh it was written from, and a truncated OFF
//!   or PLY file is an error unless only trailing whitespace (or part of the
//!   very last number, which no text format can detect) was cut.
//!
//! The loop draws everything from a splitmix64 generator: a failure prints
//! `FUZZ_SEED` and the iteration, writes the input under
//! `$TMPDIR/rdsr-fuzz/`, and `FUZZ_SEED=<seed> FUZZ_ITER=<iteration>` replays
//! exactly that input.

use glam::DVec3;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use rdsr_formats::clean::clean;
use rdsr_formats::io::parse_mesh;
use rdsr_formats::topology::topology;
use rdsr_formats::{obj, off, ply, Mesh, MeshError, MeshErrorKind};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------
// Allocation accounting: a global allocator that, while a thread measures,
// records the largest single allocation and the peak of the bytes that
// thread allocated and has not yet freed.

mod alloc_count {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    pub struct Counting;

    thread_local! {
        static ON: Cell<bool> = const { Cell::new(false) };
        static NET: Cell<isize> = const { Cell::new(0) };
        static PEAK: Cell<isize> = const { Cell::new(0) };
        static LARGEST: Cell<usize> = const { Cell::new(0) };
    }

    fn on_alloc(size: usize) {
        let _ = ON.try_with(|on| {
            if on.get() {
                let _ = NET.try_with(|n| {
                    let v = n.get() + size as isize;
                    n.set(v);
                    let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
                });
                let _ = LARGEST.try_with(|l| l.set(l.get().max(size)));
            }
        });
    }

    fn on_free(size: usize) {
        let _ = ON.try_with(|on| {
            if on.get() {
                let _ = NET.try_with(|n| n.set(n.get() - size as isize));
            }
        });
    }

    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, l: Layout) -> *mut u8 {
            let p = unsafe { System.alloc(l) };
            if !p.is_null() {
                on_alloc(l.size());
            }
            p
        }
        unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
            let p = unsafe { System.alloc_zeroed(l) };
            if !p.is_null() {
                on_alloc(l.size());
            }
            p
        }
        unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
            unsafe { System.dealloc(p, l) };
            on_free(l.size());
        }
        unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
            let q = unsafe { System.realloc(p, l, new_size) };
            if !q.is_null() {
                on_free(l.size());
                on_alloc(new_size);
            }
            q
        }
    }

    #[derive(Debug, Clone, Copy)]
    pub struct Usage {
        /// Peak of the bytes allocated (and not freed) during the call.
        pub peak: usize,
        /// Largest single allocation during the call.
        pub largest: usize,
    }

    /// Runs `f` on this thread, measuring its allocations. `f` must not panic
    /// (wrap it in `catch_unwind`), or measuring stays on.
    pub fn measure<R>(f: impl FnOnce() -> R) -> (R, Usage) {
        NET.with(|n| n.set(0));
        PEAK.with(|p| p.set(0));
        LARGEST.with(|l| l.set(0));
        ON.with(|o| o.set(true));
        let r = f();
        ON.with(|o| o.set(false));
        let usage = Usage { peak: PEAK.with(|p| p.get()).max(0) as usize, largest: LARGEST.with(|l| l.get()) };
        (r, usage)
    }
}

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// Memory a reader may use for an input of `len` bytes: generous (the
/// readers keep per-element structs several times the size of their text,
/// and ply-rs-bw preallocates up to 65536 list entries), but far below what
/// trusting a declared count of 2^31 would take.
fn memory_budget(len: usize) -> usize {
    (4 << 20) + 64 * len
}

/// Longest a single parse + clean + topology may take.
const TIME_BUDGET: Duration = Duration::from_secs(1);

// ---------------------------------------------------------------------------
// Deterministic random numbers (splitmix64).

#[derive(Clone, Debug)]
struct Rng(u64);

impl Rng {
    fn new(seed: u64) -> Self {
        Rng(seed)
    }
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in `0..n` (`n > 0`).
    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
    /// Uniform in `lo..=hi`.
    fn range(&mut self, lo: usize, hi: usize) -> usize {
        lo + self.below(hi - lo + 1)
    }
    fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
    /// Small counts more likely than large ones: 0..=max, geometric-ish.
    fn small(&mut self, max: usize) -> usize {
        let mut n = 0;
        while n < max && self.chance(0.6) {
            n += 1;
        }
        n
    }
}

// ---------------------------------------------------------------------------
// Meshes to write, and what reading them back must give.

/// Vertices and polygon faces (at least 3 indices each, all in range).
#[derive(Clone, Debug)]
struct Poly {
    positions: Vec<DVec3>,
    polys: Vec<Vec<u32>>,
}

impl Poly {
    /// Fan triangulation from each polygon's first vertex, as the readers do.
    fn fan(&self) -> Vec<[u32; 3]> {
        let mut out = Vec::new();
        for p in &self.polys {
            for k in 1..p.len() - 1 {
                out.push([p[0], p[k], p[k + 1]]);
            }
        }
        out
    }
    fn from_mesh(m: &Mesh) -> Poly {
        Poly { positions: m.positions.clone(), polys: m.faces.iter().map(|f| f.to_vec()).collect() }
    }
}

fn random_coord(rng: &mut Rng) -> f64 {
    match rng.below(10) {
        0 => 0.0,
        1 => rng.range(0, 20) as f64 - 10.0,
        2 => (rng.unit() - 0.5) * 1e-6,
        3 => (rng.unit() - 0.5) * 2000.0,
        _ => rng.unit() * 2.0 - 1.0,
    }
}

fn random_poly(rng: &mut Rng, max_vertices: usize, max_faces: usize, max_sides: usize) -> Poly {
    let nv = rng.range(1, max_vertices);
    let positions = (0..nv).map(|_| DVec3::new(random_coord(rng), random_coord(rng), random_coord(rng))).collect();
    let nf = rng.range(0, max_faces);
    let polys = (0..nf)
        .map(|_| {
            let sides = if rng.chance(0.7) { 3 } else { rng.range(3, max_sides) };
            (0..sides).map(|_| rng.below(nv) as u32).collect()
        })
        .collect();
    Poly { positions, polys }
}

fn random_mesh(rng: &mut Rng, max_vertices: usize, max_faces: usize) -> Mesh {
    let p = random_poly(rng, max_vertices, max_faces, 3);
    Mesh::new(p.positions.clone(), p.fan())
}

/// The mesh as the OBJ reader returns it: every `v` in file order; faces
/// refer to the first vertex with the same (f32) coordinates, since tobj's
/// per-group positions are mapped back to file indices by value.
fn obj_reader_view(m: &Mesh) -> Mesh {
    let mut first: std::collections::HashMap<[u64; 3], u32> = Default::default();
    for (i, p) in m.positions.iter().enumerate() {
        first.entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).or_insert(i as u32);
    }
    let faces = m
        .faces
        .iter()
        .map(|f| {
            f.map(|v| {
                let p = m.positions[v as usize];
                first[&[p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]]
            })
        })
        .collect();
    Mesh::new(m.positions.clone(), faces)
}

fn approx_eq(a: &Mesh, b: &Mesh, tol: f64) -> bool {
    a.faces == b.faces
        && a.positions.len() == b.positions.len()
        && a.positions.iter().zip(&b.positions).all(|(p, q)| (*p - *q).abs().max_element() <= tol)
}

/// `write_off` prints `{:.6}`: at most half a unit of the 6th decimal off.
const OFF_TOL: f64 = 5.0e-7 + 1e-12;

// ---------------------------------------------------------------------------
// Writers of our own for what the library's writers do not produce: OFF with
// every header style, comments and polygons; PLY in ASCII and both binary
// byte orders with any property types and extra elements; OBJ with vt/vn,
// index forms, relative indices and groups.

fn write_off_rich(p: &Poly, rng: &mut Rng) -> Vec<u8> {
    let nl = if rng.chance(0.2) { "\r\n" } else { "\n" };
    let sep = |rng: &mut Rng| *rng.pick(&[" ", " ", " ", "  ", "\t", " \t "]);
    let mut s = String::new();
    let comment = |rng: &mut Rng, s: &mut String| {
        if rng.chance(0.1) {
            s.push_str(*rng.pick(&["# comment 1 2 3", "#", "   # indented", "", "  \t"]));
            s.push_str(nl);
        }
    };
    comment(rng, &mut s);
    let kw = *rng.pick(&["OFF", "OFF", "OFF", "COFF", "NOFF", "CNOFF"]);
    let (nv, nf) = (p.positions.len(), p.polys.len());
    let ne = if rng.chance(0.8) { 0 } else { rng.below(1000) };
    match rng.below(5) {
        0 => s.push_str(&format!("{kw}{nl}{nv} {nf} {ne}{nl}")),
        1 => s.push_str(&format!("{kw}{nv} {nf} {ne}{nl}")),
        2 => s.push_str(&format!("{kw} {nv} {nf} {ne}{nl}")),
        3 => s.push_str(&format!("{kw}{nl}{nv}{nl}{nf}{nl}{ne}{nl}")),
        _ => s.push_str(&format!("{kw} # header{nl}{nv} {nf} {ne} # counts{nl}")),
    }
    for v in &p.positions {
        comment(rng, &mut s);
        s.push_str(&format!("{}{}{}{}{}", v.x, sep(rng), v.y, sep(rng), v.z));
        if kw.contains('N') {
            s.push_str(" 0 0 1");
        }
        if kw.starts_with('C') {
            s.push_str(" 0.5 0.25 1 1");
        }
        if rng.chance(0.05) {
            s.push_str(" # vertex");
        }
        s.push_str(nl);
    }
    for f in &p.polys {
        comment(rng, &mut s);
        s.push_str(&f.len().to_string());
        for i in f {
            s.push_str(sep(rng));
            s.push_str(&i.to_string());
        }
        if rng.chance(0.1) {
            s.push_str(" 255 128 0");
        }
        if rng.chance(0.05) {
            s.push_str(" # face");
        }
        s.push_str(nl);
    }
    comment(rng, &mut s);
    s.into_bytes()
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Enc {
    Ascii,
    Le,
    Be,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Ty {
    Char,
    UChar,
    Short,
    UShort,
    Int,
    UInt,
    Float,
    Double,
}

impl Ty {
    fn name(self, rng: &mut Rng) -> &'static str {
        let names: &[&str] = match self {
            Ty::Char => &["char", "int8"],
            Ty::UChar => &["uchar", "uint8"],
            Ty::Short => &["short", "int16"],
            Ty::UShort => &["ushort", "uint16"],
            Ty::Int => &["int", "int32"],
            Ty::UInt => &["uint", "uint32"],
            Ty::Float => &["float", "float32"],
            Ty::Double => &["double", "float64"],
        };
        *rng.pick(names)
    }
    /// The value as stored (rounded to the type), in f64.
    fn stored(self, v: f64) -> f64 {
        match self {
            Ty::Float => v as f32 as f64,
            Ty::Double => v,
            _ => v.round(),
        }
    }
    fn put(self, v: f64, enc: Enc, out: &mut Vec<u8>) {
        macro_rules! put {
            ($x:expr) => {{
                let x = $x;
                match enc {
                    Enc::Le => out.extend_from_slice(&x.to_le_bytes()),
                    Enc::Be => out.extend_from_slice(&x.to_be_bytes()),
                    Enc::Ascii => {
                        if !out.is_empty() && *out.last().unwrap() != b'\n' {
                            out.push(b' ');
                        }
                        out.extend_from_slice(x.to_string().as_bytes());
                    }
                }
            }};
        }
        match self {
            Ty::Char => put!(v as i8),
            Ty::UChar => put!(v as u8),
            Ty::Short => put!(v as i16),
            Ty::UShort => put!(v as u16),
            Ty::Int => put!(v as i32),
            Ty::UInt => put!(v as u32),
            Ty::Float => put!(v as f32),
            Ty::Double => put!(v),
        }
    }
}

/// An index type wide enough for `max` (the largest index or count).
fn index_type(rng: &mut Rng, max: usize) -> Ty {
    let mut ok = vec![Ty::Int, Ty::UInt, Ty::Int, Ty::UInt];
    if max <= 127 {
        ok.push(Ty::Char);
    }
    if max <= 255 {
        ok.push(Ty::UChar);
    }
    if max <= 32767 {
        ok.push(Ty::Short);
    }
    if max <= 65535 {
        ok.push(Ty::UShort);
    }
    *rng.pick(&ok)
}

struct PlyFile {
    bytes: Vec<u8>,
    expected: Mesh,
    header_len: usize,
}

/// A PLY file with randomly chosen property types and order, extra
/// properties and elements, comments; `expected` is what it must parse to.
fn write_ply_custom(p: &Poly, enc: Enc, rng: &mut Rng) -> PlyFile {
    let nl = if enc == Enc::Ascii && rng.chance(0.2) { "\r\n" } else { "\n" };
    // Vertex properties: x, y, z in float or double plus extras, shuffled.
    let mut vprops: Vec<(&str, Ty)> = vec![
        ("x", *rng.pick(&[Ty::Float, Ty::Double])),
        ("y", *rng.pick(&[Ty::Float, Ty::Double])),
        ("z", *rng.pick(&[Ty::Float, Ty::Double])),
    ];
    if rng.chance(0.3) {
        vprops.extend([("nx", Ty::Float), ("ny", Ty::Float), ("nz", Ty::Float)]);
    }
    if rng.chance(0.3) {
        vprops.extend([("red", Ty::UChar), ("green", Ty::UChar), ("blue", Ty::UChar)]);
    }
    if rng.chance(0.1) {
        vprops.push(("quality", Ty::Double));
    }
    if rng.chance(0.5) {
        for i in (1..vprops.len()).rev() {
            vprops.swap(i, rng.below(i + 1));
        }
    }
    let max_sides = p.polys.iter().map(Vec::len).max().unwrap_or(3);
    let count_ty = index_type(rng, max_sides);
    let idx_ty = index_type(rng, p.positions.len().saturating_sub(1));
    let list_name = *rng.pick(&["vertex_indices", "vertex_indices", "vertex_index"]);
    let face_extra_before = rng.chance(0.15);
    let face_extra_after = rng.chance(0.15);
    let face_texcoord = rng.chance(0.1);
    let edges = if rng.chance(0.2) { rng.range(0, 4) } else { 0 };
    // Where the extra "edge" element goes: 0 before vertex, 1 between, 2 after face.
    let edge_pos = rng.below(3);

    let mut h = String::new();
    h.push_str(&format!("ply{nl}"));
    let format = match enc {
        Enc::Ascii => "ascii",
        Enc::Le => "binary_little_endian",
        Enc::Be => "binary_big_endian",
    };
    if rng.chance(0.2) {
        h.push_str(&format!("comment written by the fuzz test{nl}"));
    }
    h.push_str(&format!("format {format} 1.0{nl}"));
    if rng.chance(0.2) {
        h.push_str(&format!("obj_info some info 1 2 3{nl}"));
    }
    let edge_header = |h: &mut String, rng: &mut Rng| {
        if edges > 0 || rng.chance(0.1) {
            h.push_str(&format!("element edge {edges}{nl}property int vertex1{nl}property int vertex2{nl}"));
        }
    };
    if edge_pos == 0 {
        edge_header(&mut h, rng);
    }
    h.push_str(&format!("element vertex {}{nl}", p.positions.len()));
    for (name, ty) in &vprops {
        h.push_str(&format!("property {} {name}{nl}", ty.name(rng)));
    }
    if rng.chance(0.1) {
        h.push_str(&format!("comment between elements{nl}"));
    }
    if edge_pos == 1 {
        edge_header(&mut h, rng);
    }
    h.push_str(&format!("element face {}{nl}", p.polys.len()));
    if face_extra_before {
        h.push_str(&format!("property uchar flags{nl}"));
    }
    h.push_str(&format!("property list {} {} {list_name}{nl}", count_ty.name(rng), idx_ty.name(rng)));
    if face_texcoord {
        h.push_str(&format!("property list uchar float texcoord{nl}"));
    }
    if face_extra_after {
        h.push_str(&format!("property int material{nl}"));
    }
    if edge_pos == 2 {
        edge_header(&mut h, rng);
    }
    h.push_str(&format!("end_header{nl}"));
    let header_len = h.len();
    let has_edge_element = h.contains("element edge");

    let mut body = Vec::new();
    let line_end = |body: &mut Vec<u8>| {
        if enc == Enc::Ascii {
            body.extend_from_slice(nl.as_bytes());
        }
    };
    // Elements in header order; the ASCII `put` separates values by spaces
    // and starts each line fresh after a newline.
    let write_edges = |body: &mut Vec<u8>| {
        if has_edge_element {
            for e in 0..edges {
                Ty::Int.put((e % p.positions.len()) as f64, enc, body);
                Ty::Int.put(((e + 1) % p.positions.len()) as f64, enc, body);
                line_end(body);
            }
        }
    };
    let mut positions = Vec::with_capacity(p.positions.len());
    if edge_pos == 0 {
        write_edges(&mut body);
    }
    for v in &p.positions {
        let mut q = [0.0; 3];
        for (name, ty) in &vprops {
            let value = match *name {
                "x" => v.x,
                "y" => v.y,
                "z" => v.z,
                "nx" | "ny" => 0.0,
                "nz" => 1.0,
                "red" => 200.0,
                "green" => 100.0,
                "blue" => 0.0,
                _ => 0.5,
            };
            match *name {
                "x" => q[0] = ty.stored(value),
                "y" => q[1] = ty.stored(value),
                "z" => q[2] = ty.stored(value),
                _ => {}
            }
            ty.put(value, enc, &mut body);
        }
        positions.push(DVec3::from_array(q));
        line_end(&mut body);
    }
    if edge_pos == 1 {
        write_edges(&mut body);
    }
    for f in &p.polys {
        if face_extra_before {
            Ty::UChar.put(7.0, enc, &mut body);
        }
        count_ty.put(f.len() as f64, enc, &mut body);
        for &i in f {
            idx_ty.put(i as f64, enc, &mut body);
        }
        if face_texcoord {
            Ty::UChar.put(2.0, enc, &mut body);
            Ty::Float.put(0.25, enc, &mut body);
            Ty::Float.put(0.75, enc, &mut body);
        }
        if face_extra_after {
            Ty::Int.put(-3.0, enc, &mut body);
        }
        line_end(&mut body);
    }
    if edge_pos == 2 {
        write_edges(&mut body);
    }
    let mut bytes = h.into_bytes();
    bytes.extend_from_slice(&body);
    PlyFile { bytes, expected: Mesh::new(positions, p.fan()), header_len }
}

/// An OBJ file with vt/vn, the four index forms, relative indices, colours,
/// groups and comments; returns it with the mesh it must parse to.
fn write_obj_rich(p: &Poly, rng: &mut Rng) -> (Vec<u8>, Mesh) {
    let rounded: Vec<DVec3> = p.positions.iter().map(|v| v.as_vec3().as_dvec3()).collect();
    // Groups make the reader weld bit-identical positions: only use them
    // when all positions differ, so the expected mesh stays simple.
    let distinct = {
        let mut keys: Vec<[u64; 3]> = rounded.iter().map(|v| [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]).collect();
        keys.sort_unstable();
        keys.windows(2).all(|w| w[0] != w[1])
    };
    let nl = if rng.chance(0.2) { "\r\n" } else { "\n" };
    let mut s = String::new();
    if rng.chance(0.3) {
        s.push_str(&format!("# exported by the fuzz test{nl}mtllib none.mtl{nl}"));
    }
    if rng.chance(0.3) {
        s.push_str(&format!("o object{nl}"));
    }
    let colours = rng.chance(0.15);
    let w = rng.chance(0.1);
    for v in &rounded {
        s.push_str(&format!("v {} {} {}", v.x as f32, v.y as f32, v.z as f32));
        if colours {
            s.push_str(" 0.5 0.5 0.5");
        } else if w {
            s.push_str(" 1");
        }
        s.push_str(nl);
    }
    let nvt = if rng.chance(0.3) { rng.range(1, 4) } else { 0 };
    let nvn = if rng.chance(0.3) { rng.range(1, 4) } else { 0 };
    for k in 0..nvt {
        s.push_str(&format!("vt {} 0.5{nl}", k as f32 / 4.0));
    }
    for _ in 0..nvn {
        s.push_str(&format!("vn 0 0 1{nl}"));
    }
    let nv = p.positions.len() as i64;
    for f in &p.polys {
        if distinct && rng.chance(0.1) {
            s.push_str(&format!("{} part{}{nl}", rng.pick(&["g", "o"]), rng.below(5)));
        }
        if rng.chance(0.05) {
            s.push_str(&format!("usemtl none{nl}s 1{nl}"));
        }
        s.push('f');
        let form = rng.below(4);
        for &i in f {
            let v = if rng.chance(0.2) { i as i64 - nv } else { i as i64 + 1 };
            let t = 1 + rng.below(nvt.max(1));
            let n = 1 + rng.below(nvn.max(1));
            match form {
                1 if nvt > 0 => s.push_str(&format!(" {v}/{t}")),
                2 if nvn > 0 => s.push_str(&format!(" {v}//{n}")),
                3 if nvt > 0 && nvn > 0 => s.push_str(&format!(" {v}/{t}/{n}")),
                _ => s.push_str(&format!(" {v}")),
            }
        }
        s.push_str(nl);
    }
    let expected = obj_reader_view(&Mesh::new(rounded, p.fan()));
    (s.into_bytes(), expected)
}

// ---------------------------------------------------------------------------
// Unstructured input.

const INTERESTING: &[&str] = &[
    "4294967295",
    "4294967296",
    "2147483648",
    "2147483647",
    "18446744073709551615",
    "18446744073709551616",
    "99999999999999999999999",
    "-1",
    "-2147483648",
    "-9223372036854775808",
    "0",
    "1",
    "2",
    "3",
    "255",
    "256",
    "65535",
    "65536",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "infinity",
    "1e999",
    "-1e999",
    "1e308",
    "1.7976931348623157e308",
    "-1.7976931348623157e308",
    "1e200",
    "4.9e-324",
    "-0",
    "+1",
    "0x10",
    "1.5",
    "1.",
    ".5",
    "-",
    "",
    "#",
    "/",
    "//",
    "1/1/1",
    "-1/-1/-1",
    "OFF",
    "ply",
    "end_header",
    "element",
    "property",
    "format",
    "f",
    "v",
    "l",
    "g",
    "\n",
    "\r",
    "\r\n",
    "\t",
    "\u{feff}",
    "é",
    "\0",
];

fn soup_tokens(fmt: Fmt) -> &'static [&'static str] {
    match fmt {
        Fmt::Off => &["OFF", "COFF", "NOFF", "3", "4", "0", "1", "2", "0.5", "-1", "#"],
        Fmt::Obj => &[
            "v", "vt", "vn", "f", "l", "p", "g", "o", "s", "usemtl", "mtllib", "1", "2", "3", "-1", "1/1", "1//1",
            "1/1/1", "0.5", "#",
        ],
        Fmt::PlyAscii | Fmt::PlyBin => &[
            "ply",
            "format",
            "ascii",
            "binary_little_endian",
            "binary_big_endian",
            "1.0",
            "element",
            "vertex",
            "face",
            "property",
            "list",
            "uchar",
            "int",
            "float",
            "double",
            "x",
            "y",
            "z",
            "vertex_indices",
            "end_header",
            "comment",
            "3",
            "0",
            "1",
            "2",
        ],
    }
}

/// Random lines of the format's words and interesting numbers.
fn token_soup(fmt: Fmt, rng: &mut Rng) -> Vec<u8> {
    let mut s = String::new();
    match fmt {
        Fmt::Off if rng.chance(0.8) => s.push_str("OFF\n"),
        Fmt::PlyAscii if rng.chance(0.8) => s.push_str("ply\nformat ascii 1.0\n"),
        Fmt::PlyBin if rng.chance(0.8) => s.push_str("ply\nformat binary_little_endian 1.0\n"),
        _ => {}
    }
    let words = soup_tokens(fmt);
    let n = rng.range(0, 150);
    for _ in 0..n {
        let t = if rng.chance(0.8) { *rng.pick(words) } else { *rng.pick(INTERESTING) };
        s.push_str(t);
        s.push_str(if rng.chance(0.25) { "\n" } else { " " });
    }
    let mut bytes = s.into_bytes();
    if fmt == Fmt::PlyBin && rng.chance(0.5) {
        bytes.extend_from_slice(b"end_header\n");
        let n = rng.range(0, 200);
        bytes.extend((0..n).map(|_| rng.next_u64() as u8));
    }
    bytes
}

fn random_bytes(rng: &mut Rng, max: usize) -> Vec<u8> {
    let n = rng.range(0, max);
    (0..n).map(|_| rng.next_u64() as u8).collect()
}

// ---------------------------------------------------------------------------
// Mutations.

/// Spans of the whitespace-separated tokens of `data[..limit]`.
fn token_spans(data: &[u8], limit: usize) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = None;
    for (i, &b) in data[..limit].iter().enumerate() {
        match (b.is_ascii_whitespace(), start) {
            (false, None) => start = Some(i),
            (true, Some(s)) => {
                spans.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        spans.push((s, limit));
    }
    spans
}

/// Where a PLY header ends (after `end_header` and its newline), if it does.
fn ply_header_end(data: &[u8]) -> Option<usize> {
    let k = data.windows(10).position(|w| w == b"end_header")?;
    let mut e = k + 10;
    if data.get(e) == Some(&b'\r') {
        e += 1;
    }
    if data.get(e) == Some(&b'\n') {
        e += 1;
    }
    Some(e)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum MutationKind {
    Truncate,
    Other,
}

/// Applies one random mutation; `splice` is material from another file.
fn mutate(rng: &mut Rng, data: &mut Vec<u8>, splice: &[u8]) -> MutationKind {
    let len = data.len();
    let pos = |rng: &mut Rng| if len == 0 { 0 } else { rng.below(len + 1) };
    match rng.below(12) {
        0 | 1 => {
            let p = pos(rng);
            data.truncate(p);
            return MutationKind::Truncate;
        }
        2 if len > 0 => {
            let p = rng.below(len);
            data[p] ^= 1 << rng.below(8);
        }
        3 if len > 0 => {
            let p = rng.below(len);
            data[p] = rng.next_u64() as u8;
        }
        4 => {
            let p = pos(rng);
            let b = *rng.pick(b" \n\r\t#/-.0123456789eE+");
            data.insert(p, b);
        }
        5 if len > 0 => {
            let p = rng.below(len);
            let n = rng.range(1, 8.min(len - p));
            data.drain(p..p + n);
        }
        6 | 7 => {
            // Replace a token (in a PLY file, preferably one of its header).
            let limit =
                if data.starts_with(b"ply") && rng.chance(0.5) { ply_header_end(data).unwrap_or(len) } else { len };
            let spans = token_spans(data, limit);
            if !spans.is_empty() {
                let (s, e) = *rng.pick(&spans);
                let t = rng.pick(INTERESTING).as_bytes();
                data.splice(s..e, t.iter().copied());
            }
        }
        8 => {
            // Duplicate, delete or swap whole lines.
            let text_lines: Vec<Vec<u8>> = data.split(|&b| b == b'\n').map(|l| l.to_vec()).collect();
            if text_lines.len() > 1 {
                let mut lines = text_lines;
                let i = rng.below(lines.len());
                let j = rng.below(lines.len());
                match rng.below(3) {
                    0 => {
                        let l = lines[i].clone();
                        lines.insert(j, l);
                    }
                    1 => {
                        lines.remove(i);
                    }
                    _ => lines.swap(i, j),
                }
                *data = lines.join(&b'\n');
            }
        }
        9 if len > 0 => {
            // Overwrite with an interesting binary value (binary PLY payloads).
            let values: [&[u8]; 10] = [
                &u32::MAX.to_le_bytes(),
                &0x8000_0000u32.to_le_bytes(),
                &0x7FFF_FFFFu32.to_be_bytes(),
                &f32::NAN.to_le_bytes(),
                &f32::INFINITY.to_le_bytes(),
                &f64::NAN.to_le_bytes(),
                &f32::NAN.to_be_bytes(),
                &[0xFF],
                &[0],
                &[2],
            ];
            let v = *rng.pick(&values);
            let p = rng.below(len);
            for (k, &b) in v.iter().enumerate() {
                if p + k < len {
                    data[p + k] = b;
                }
            }
        }
        10 if !splice.is_empty() => {
            let a = rng.below(splice.len());
            let b = rng.range(a, splice.len().min(a + 64));
            let p = pos(rng);
            data.splice(p..p, splice[a..b].iter().copied());
        }
        _ => {
            let p = pos(rng);
            let t = rng.pick(INTERESTING).as_bytes();
            data.splice(p..p, t.iter().copied());
        }
    }
    MutationKind::Other
}

// ---------------------------------------------------------------------------
// The contract every input is checked against.

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fmt {
    Off,
    PlyAscii,
    PlyBin,
    Obj,
}

impl Fmt {
    const ALL: [Fmt; 4] = [Fmt::Off, Fmt::PlyAscii, Fmt::PlyBin, Fmt::Obj];
    fn ext(self) -> &'static str {
        match self {
            Fmt::Off => "off",
            Fmt::PlyAscii | Fmt::PlyBin => "ply",
            Fmt::Obj => "obj",
        }
    }
}

fn hex(bytes: &[u8], max: usize) -> String {
    let mut s: String = bytes[..bytes.len().min(max)].iter().map(|b| format!("{b:02x}")).collect();
    if bytes.len() > max {
        s.push_str(&format!("... ({} bytes)", bytes.len()));
    }
    s
}

fn describe(name: &str, bytes: &[u8]) -> String {
    format!(
        "file {name:?}, {} bytes\n  text: {:?}\n  hex:  {}",
        bytes.len(),
        String::from_utf8_lossy(&bytes[..bytes.len().min(600)]),
        hex(bytes, 600)
    )
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".into()
    }
}

/// Checks a parsed mesh and cleans it (the next thing every stage does).
fn check_mesh(name: &str, m: &Mesh) -> Result<(), String> {
    if let Some(p) = m.positions.iter().find(|p| !p.is_finite()) {
        return Err(format!("accepted a non-finite vertex {p:?}"));
    }
    let nv = m.positions.len();
    if let Some(f) = m.faces.iter().find(|f| f.iter().any(|&i| i as usize >= nv)) {
        return Err(format!("accepted face {f:?} with only {nv} vertices"));
    }
    match clean(m, name) {
        Err(e) => {
            // Empty meshes, and coordinates so large that areas overflow.
            if !matches!(e.kind, MeshErrorKind::Empty(_) | MeshErrorKind::NonFinite(_)) || e.file != name {
                return Err(format!("clean failed with an unexpected error: {e:?}"));
            }
        }
        Ok((c, report)) => {
            let n = c.positions.len();
            let mut used = vec![false; n];
            for f in &c.faces {
                if f.iter().any(|&i| i as usize >= n) {
                    return Err(format!("clean produced face {f:?} with {n} vertices"));
                }
                if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                    return Err(format!("clean kept degenerate face {f:?}"));
                }
                for &i in f {
                    used[i as usize] = true;
                }
            }
            if used.iter().any(|u| !u) {
                return Err("clean kept an unreferenced vertex".into());
            }
            if c.faces.len() + report.degenerate_faces_removed != m.faces.len()
                || c.positions.len() + report.unreferenced_vertices_removed != nv
            {
                return Err(format!("clean report {report:?} does not add up"));
            }
            let _ = topology(&c);
        }
    }
    Ok(())
}

/// Checks an error: it names the file, and its line lies in the file.
fn check_error(name: &str, bytes: &[u8], e: &MeshError) -> Result<(), String> {
    if e.file != name {
        return Err(format!("error names file {:?}, not {name:?}: {e}", e.file));
    }
    let shown = e.to_string();
    if !shown.contains(name) {
        return Err(format!("error message does not contain {name:?}: {shown}"));
    }
    if let Some(l) = e.line {
        // Binary PLY "lines" count elements (a ply-rs-bw convention): only
        // text files are held to real line numbers.
        let binary_ply = is_binary_ply(bytes);
        let mut lines = bytes.iter().filter(|&&b| b == b'\n').count() + 1;
        if matches!(e.kind, MeshErrorKind::Truncated(_)) {
            // ply-rs-bw reports an unexpected end of file at the line after
            // the last one, even when the file does not end with a newline.
            lines += 1;
        }
        if l == 0 || (!binary_ply && l > lines) {
            return Err(format!("error line {l} outside the file's {lines} lines: {shown}"));
        }
        if !shown.contains(&format!("{name}:{l}:")) {
            return Err(format!("error with line {l} does not show 'file:line:': {shown}"));
        }
    }
    Ok(())
}

/// Whether the header of a (possibly mangled) PLY file declares a binary
/// format: its first `format` line, before a line starting `end_header`.
fn is_binary_ply(bytes: &[u8]) -> bool {
    if !bytes.starts_with(b"ply") {
        return false;
    }
    for line in bytes.split(|&b| b == b'\n') {
        let mut words = line.split(|b| b.is_ascii_whitespace()).filter(|w| !w.is_empty());
        match words.next() {
            Some(b"end_header") => return false,
            Some(b"format") => return words.next().is_some_and(|w| w.starts_with(b"binary")),
            _ => {}
        }
    }
    false
}

/// What happened to one input.
struct Outcome {
    result: Result<Mesh, MeshError>,
    elapsed: Duration,
}

/// Parses `bytes` as `name` and checks the contract (no panic, time,
/// memory, error and mesh invariants). Err is a description for a report.
fn run_checked(name: &str, bytes: &[u8]) -> Result<Outcome, String> {
    let start = Instant::now();
    let (caught, usage) = alloc_count::measure(|| {
        catch_unwind(AssertUnwindSafe(|| {
            let r = parse_mesh(bytes, name);
            let check = match &r {
                Ok(m) => check_mesh(name, m),
                Err(e) => check_error(name, bytes, e),
            };
            (r, check)
        }))
    });
    let elapsed = start.elapsed();
    let (result, check) = match caught {
        Ok(x) => x,
        Err(p) => return Err(format!("PANIC: {}\n  {}", panic_message(p.as_ref()), describe(name, bytes))),
    };
    if let Err(msg) = check {
        return Err(format!("{msg}\n  {}", describe(name, bytes)));
    }
    if elapsed > TIME_BUDGET {
        return Err(format!("took {elapsed:?}\n  {}", describe(name, bytes)));
    }
    if usage.peak > memory_budget(bytes.len()) || usage.largest > memory_budget(bytes.len()) {
        return Err(format!("allocated {usage:?} for {} bytes of input\n  {}", bytes.len(), describe(name, bytes)));
    }
    Ok(Outcome { result, elapsed })
}

/// The truncation rule. `Binary`: any cut is an error, `Truncated` once
/// the header is complete. `Text`: a cut in trailing whitespace parses to the
/// full file's mesh; a cut inside the last token may parse (the element
/// counts must still agree: nothing silently dropped); any other cut is an error.
#[derive(Clone, Copy, Debug)]
enum TruncRule {
    Binary { header_len: usize },
    Text,
}

fn check_truncation(
    rule: TruncRule,
    orig: &[u8],
    cut: usize,
    full: &Mesh,
    r: &Result<Mesh, MeshError>,
) -> Result<(), String> {
    if cut >= orig.len() {
        return Ok(());
    }
    let what = || format!("cut at {cut} of {} bytes", orig.len());
    match rule {
        TruncRule::Binary { header_len } => match r {
            Ok(m) => Err(format!(
                "truncated binary PLY parsed ({} of {} vertices, {} of {} faces), {}",
                m.positions.len(),
                full.positions.len(),
                m.faces.len(),
                full.faces.len(),
                what()
            )),
            Err(e) if cut >= header_len && !matches!(e.kind, MeshErrorKind::Truncated(_)) => {
                Err(format!("truncated payload gave {e:?}, not Truncated, {}", what()))
            }
            Err(_) => Ok(()),
        },
        TruncRule::Text => {
            let end = orig.iter().rposition(|b| !b.is_ascii_whitespace()).map_or(0, |i| i + 1);
            let last_start = orig[..end].iter().rposition(|b| b.is_ascii_whitespace()).map_or(0, |i| i + 1);
            match r {
                Ok(m) if cut >= end => {
                    if m != full {
                        Err(format!("cut in trailing whitespace changed the mesh, {}", what()))
                    } else {
                        Ok(())
                    }
                }
                Err(e) if cut >= end => Err(format!("cut in trailing whitespace made it fail: {e}, {}", what())),
                Ok(m) if cut > last_start => {
                    if m.positions.len() != full.positions.len() || m.faces.len() != full.faces.len() {
                        Err(format!("cut in the last token dropped elements, {}", what()))
                    } else {
                        Ok(())
                    }
                }
                Ok(m) => Err(format!(
                    "truncated file parsed ({} of {} vertices, {} of {} faces), {}",
                    m.positions.len(),
                    full.positions.len(),
                    m.faces.len(),
                    full.faces.len(),
                    what()
                )),
                Err(_) => Ok(()),
            }
        }
    }
}

// ---------------------------------------------------------------------------
// Valid files of each format (what the generators and mutations start from).

struct Sample {
    fmt: Fmt,
    bytes: Vec<u8>,
    /// The mesh it must parse to, and the tolerance (0 = exact).
    expected: Mesh,
    tol: f64,
    /// Whether the truncation rule applies, and how.
    trunc: Option<TruncRule>,
}

fn valid_sample(fmt: Fmt, rng: &mut Rng, max_vertices: usize, max_faces: usize) -> Sample {
    match fmt {
        Fmt::Off => {
            if rng.chance(0.5) {
                let m = random_mesh(rng, max_vertices, max_faces);
                let mut bytes = Vec::new();
                off::write_off(&m, &mut bytes).unwrap();
                Sample { fmt, bytes, expected: m, tol: OFF_TOL, trunc: Some(TruncRule::Text) }
            } else {
                let p = random_poly(rng, max_vertices, max_faces, 7);
                let bytes = write_off_rich(&p, rng);
                Sample { fmt, bytes, expected: Mesh::new(p.positions.clone(), p.fan()), tol: 0.0, trunc: None }
            }
        }
        Fmt::PlyAscii => {
            let p = random_poly(rng, max_vertices, max_faces, 7);
            let f = write_ply_custom(&p, Enc::Ascii, rng);
            // Only the payload of our ASCII writer is free of comments, so
            // the text rule holds for it.
            Sample { fmt, bytes: f.bytes, expected: f.expected, tol: 0.0, trunc: Some(TruncRule::Text) }
        }
        Fmt::PlyBin => {
            if rng.chance(0.5) {
                let m = random_mesh(rng, max_vertices, max_faces);
                let normals = rng.chance(0.5).then(|| m.vertex_normals());
                let comments: Vec<String> = (0..rng.small(3)).map(|i| format!("comment {i}")).collect();
                let mut bytes = Vec::new();
                ply::write_ply(&m, normals.as_deref(), &comments, &mut bytes).unwrap();
                let header_len = ply_header_end(&bytes).unwrap();
                Sample {
                    fmt,
                    bytes,
                    expected: m.rounded_to_f32(),
                    tol: 0.0,
                    trunc: Some(TruncRule::Binary { header_len }),
                }
            } else {
                let p = random_poly(rng, max_vertices, max_faces, 7);
                let enc = if rng.chance(0.5) { Enc::Le } else { Enc::Be };
                let f = write_ply_custom(&p, enc, rng);
                Sample {
                    fmt,
                    bytes: f.bytes,
                    expected: f.expected,
                    tol: 0.0,
                    trunc: Some(TruncRule::Binary { header_len: f.header_len }),
                }
            }
        }
        Fmt::Obj => {
            if rng.chance(0.5) {
                let m = random_mesh(rng, max_vertices, max_faces);
                let mut bytes = Vec::new();
                obj::write_obj(&m, &mut bytes).unwrap();
                Sample { fmt, bytes, expected: obj_reader_view(&m.rounded_to_f32()), tol: 0.0, trunc: None }
            } else {
                let p = random_poly(rng, max_vertices, max_faces, 7);
                let (bytes, expected) = write_obj_rich(&p, rng);
                Sample { fmt, bytes, expected, tol: 0.0, trunc: None }
            }
        }
    }
}

fn check_round_trip(name: &str, s: &Sample) -> Result<Outcome, String> {
    let out = run_checked(name, &s.bytes)?;
    match &out.result {
        Ok(m) if approx_eq(m, &s.expected, s.tol) => Ok(out),
        Ok(m) => Err(format!(
            "{:?} parsed to a different mesh\n  got      {:?}\n  expected {:?}\n  {}",
            s.fmt,
            m,
            s.expected,
            describe(name, &s.bytes)
        )),
        Err(e) => Err(format!("{:?} valid file failed: {e}\n  {}", s.fmt, describe(name, &s.bytes))),
    }
}

// ---------------------------------------------------------------------------
// proptest properties (run in the normal `cargo test`).

fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        // No regression files next to the tests: a failure prints its
        // (shrunk) input, and the ignored loop replays by seed.
        failure_persistence: None,
        max_shrink_iters: 2000,
        ..ProptestConfig::default()
    }
}

fn coord_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.0), (-10i32..=10).prop_map(f64::from), -1.0f64..1.0, -1000.0f64..1000.0, -1e-6f64..1e-6,]
}

/// Meshes of 1..50 vertices and up to 80 random (possibly degenerate) faces.
fn mesh_strategy() -> impl Strategy<Value = Mesh> {
    (1usize..50).prop_flat_map(|nv| {
        (
            prop::collection::vec(prop::array::uniform3(coord_strategy()), nv),
            prop::collection::vec(prop::array::uniform3(0..nv as u32), 0..80),
        )
            .prop_map(|(p, f)| Mesh::new(p.into_iter().map(DVec3::from_array).collect(), f))
    })
}

/// Arbitrary bytes, bytes after the format's magic, or a token soup.
fn arbitrary_input(fmt: Fmt) -> BoxedStrategy<Vec<u8>> {
    let prefix: &'static [u8] = match fmt {
        Fmt::Off => b"OFF\n",
        Fmt::PlyAscii => b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
        Fmt::PlyBin => b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n",
        Fmt::Obj => b"v 0 0 0\nv 1 0 0\nv 0 1 0\n",
    };
    prop_oneof![
        prop::collection::vec(any::<u8>(), 0..600),
        prop::collection::vec(any::<u8>(), 0..300).prop_map(move |b| [prefix, &b[..]].concat()),
        any::<u64>().prop_map(move |s| token_soup(fmt, &mut Rng::new(s))),
    ]
    .boxed()
}

fn as_case(r: Result<(), String>) -> Result<(), TestCaseError> {
    r.map_err(TestCaseError::fail)
}

fn no_contract_violation(name: &str, bytes: &[u8]) -> Result<(), TestCaseError> {
    as_case(run_checked(name, bytes).map(|_| ()))
}

/// Mutates a valid sample `n` times; checks the contract and, for a single
/// truncation, the truncation rule.
fn check_mutated(name: &str, s: &Sample, seed: u64, n: usize) -> Result<(), String> {
    let mut rng = Rng::new(seed);
    let mut data = s.bytes.clone();
    let splice = valid_sample(*rng.pick(&Fmt::ALL), &mut rng, 5, 5).bytes;
    let mut kinds = Vec::new();
    for _ in 0..n {
        kinds.push(mutate(&mut rng, &mut data, &splice));
    }
    let out = run_checked(name, &data)?;
    if let (Some(rule), [MutationKind::Truncate]) = (s.trunc, &kinds[..]) {
        let full = parse_mesh(&s.bytes, name).map_err(|e| format!("valid file failed: {e}"))?;
        check_truncation(rule, &s.bytes, data.len(), &full, &out.result)
            .map_err(|m| format!("{m}\n  {}", describe(name, &data)))?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(256))]

    // (a) arbitrary input never panics; errors name the file.

    #[test]
    fn arbitrary_bytes_off(bytes in arbitrary_input(Fmt::Off)) {
        no_contract_violation("fuzz/arbitrary.off", &bytes)?;
    }

    #[test]
    fn arbitrary_bytes_ply_ascii(bytes in arbitrary_input(Fmt::PlyAscii)) {
        no_contract_violation("fuzz/arbitrary.ply", &bytes)?;
    }

    #[test]
    fn arbitrary_bytes_ply_binary(bytes in arbitrary_input(Fmt::PlyBin)) {
        no_contract_violation("fuzz/arbitrary.ply", &bytes)?;
    }

    #[test]
    fn arbitrary_bytes_obj(bytes in arbitrary_input(Fmt::Obj)) {
        no_contract_violation("fuzz/arbitrary.obj", &bytes)?;
    }

    // (b) what our writers write parses back to the same mesh.

    #[test]
    fn round_trip_off(m in mesh_strategy()) {
        let mut bytes = Vec::new();
        off::write_off(&m, &mut bytes).unwrap();
        let s = Sample { fmt: Fmt::Off, bytes, expected: m, tol: OFF_TOL, trunc: None };
        as_case(check_round_trip("rt/mesh.off", &s).map(|_| ()))?;
    }

    #[test]
    fn round_trip_ply_binary(m in mesh_strategy(), normals in any::<bool>(),
                             comments in prop::collection::vec("[a-zA-Z0-9 ]{0,20}", 0..3)) {
        let n = normals.then(|| m.vertex_normals());
        let mut bytes = Vec::new();
        ply::write_ply(&m, n.as_deref(), &comments, &mut bytes).unwrap();
        // Binary PLY stores f32: the mesh comes back exactly in f32.
        let s = Sample { fmt: Fmt::PlyBin, bytes, expected: m.rounded_to_f32(), tol: 0.0, trunc: None };
        as_case(check_round_trip("rt/mesh.ply", &s).map(|_| ()))?;
        if let Some(n) = n {
            let back = ply::read_ply_normals(&s.bytes, "rt/mesh.ply").unwrap().unwrap();
            let want: Vec<DVec3> = n.iter().map(|v| v.as_vec3().as_dvec3()).collect();
            prop_assert_eq!(back, want);
        }
    }

    #[test]
    fn round_trip_obj(m in mesh_strategy()) {
        let mut bytes = Vec::new();
        obj::write_obj(&m, &mut bytes).unwrap();
        // OBJ: f32 text; vertices in file order, faces on the first of equal positions.
        let s = Sample { fmt: Fmt::Obj, bytes, expected: obj_reader_view(&m.rounded_to_f32()), tol: 0.0, trunc: None };
        as_case(check_round_trip("rt/mesh.obj", &s).map(|_| ()))?;
    }

    #[test]
    fn round_trip_ply_ascii(m in mesh_strategy(), seed in any::<u64>()) {
        let f = write_ply_custom(&Poly::from_mesh(&m), Enc::Ascii, &mut Rng::new(seed));
        let s = Sample { fmt: Fmt::PlyAscii, bytes: f.bytes, expected: f.expected, tol: 0.0, trunc: None };
        as_case(check_round_trip("rt/mesh.ply", &s).map(|_| ()))?;
    }

    /// Structure-aware generation beyond our writers: every OFF header
    /// style, comments, CRLF, polygons; PLY with any types, property order,
    /// extra elements, both byte orders; OBJ with vt/vn, relative indices, groups.
    #[test]
    fn generated_files_parse_as_written(seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        for fmt in Fmt::ALL {
            let s = valid_sample(fmt, &mut rng, 50, 60);
            as_case(check_round_trip(&format!("gen/mesh.{}", fmt.ext()), &s).map(|_| ()))?;
        }
    }

    // (c) mutated valid files never panic; a single truncation of an OFF or
    // PLY file is an error unless only trailing whitespace was cut.

    #[test]
    fn mutated_off(seed in any::<u64>(), n in 1usize..6) {
        let mut rng = Rng::new(seed);
        let s = valid_sample(Fmt::Off, &mut rng, 20, 30);
        as_case(check_mutated("mut/mesh.off", &s, rng.next_u64(), n))?;
    }

    #[test]
    fn mutated_ply_ascii(seed in any::<u64>(), n in 1usize..6) {
        let mut rng = Rng::new(seed);
        let s = valid_sample(Fmt::PlyAscii, &mut rng, 20, 30);
        as_case(check_mutated("mut/mesh.ply", &s, rng.next_u64(), n))?;
    }

    #[test]
    fn mutated_ply_binary(seed in any::<u64>(), n in 1usize..6) {
        let mut rng = Rng::new(seed);
        let s = valid_sample(Fmt::PlyBin, &mut rng, 20, 30);
        as_case(check_mutated("mut/mesh.ply", &s, rng.next_u64(), n))?;
    }

    #[test]
    fn mutated_obj(seed in any::<u64>(), n in 1usize..6) {
        let mut rng = Rng::new(seed);
        let s = valid_sample(Fmt::Obj, &mut rng, 20, 30);
        as_case(check_mutated("mut/mesh.obj", &s, rng.next_u64(), n))?;
    }

    #[test]
    fn huge_number_in_any_token(seed in any::<u64>(), fmt_i in 0usize..4,
                                 token in prop::sample::select(vec!["4294967295", "2147483648", "18446744073709551615", "nan", "inf", "-1", "1e999"])) {
        let mut rng = Rng::new(seed);
        let fmt = Fmt::ALL[fmt_i];
        let s = valid_sample(fmt, &mut rng, 20, 30);
        let limit = if fmt == Fmt::PlyBin { s.bytes.len().min(ply_header_end(&s.bytes).unwrap()) } else { s.bytes.len() };
        let spans = token_spans(&s.bytes, limit);
        let (a, b) = spans[rng.below(spans.len())];
        let mut data = s.bytes.clone();
        data.splice(a..b, token.bytes());
        no_contract_violation(&format!("mut/huge.{}", fmt.ext()), &data)?;
    }

    #[test]
    fn truncated_off_is_an_error(m in mesh_strategy(), cut in 0.0f64..1.0) {
        let mut bytes = Vec::new();
        off::write_off(&m, &mut bytes).unwrap();
        truncation_case("cut/mesh.off", &bytes, TruncRule::Text, cut)?;
    }

    #[test]
    fn truncated_binary_ply_is_an_error(m in mesh_strategy(), cut in 0.0f64..1.0, normals in any::<bool>()) {
        let n = normals.then(|| m.vertex_normals());
        let mut bytes = Vec::new();
        ply::write_ply(&m, n.as_deref(), &[], &mut bytes).unwrap();
        let header_len = ply_header_end(&bytes).unwrap();
        truncation_case("cut/mesh.ply", &bytes, TruncRule::Binary { header_len }, cut)?;
    }

    #[test]
    fn truncated_custom_ply_is_an_error(seed in any::<u64>(), enc_i in 0usize..3, cut in 0.0f64..1.0) {
        let mut rng = Rng::new(seed);
        let p = random_poly(&mut rng, 30, 30, 6);
        let enc = [Enc::Ascii, Enc::Le, Enc::Be][enc_i];
        let f = write_ply_custom(&p, enc, &mut rng);
        let rule = if enc == Enc::Ascii { TruncRule::Text } else { TruncRule::Binary { header_len: f.header_len } };
        truncation_case("cut/custom.ply", &f.bytes, rule, cut)?;
    }
}

fn truncation_case(name: &str, bytes: &[u8], rule: TruncRule, cut: f64) -> Result<(), TestCaseError> {
    let full = parse_mesh(bytes, name).map_err(|e| TestCaseError::fail(format!("valid file failed: {e}")))?;
    let k = ((bytes.len() as f64) * cut) as usize;
    let data = &bytes[..k];
    let out = run_checked(name, data).map_err(TestCaseError::fail)?;
    as_case(
        check_truncation(rule, bytes, k, &full, &out.result).map_err(|m| format!("{m}\n  {}", describe(name, data))),
    )
}

/// Every cut point of small files of each kind.
#[test]
fn every_truncation_of_small_files() {
    let mut rng = Rng::new(0x5EED);
    for round in 0..20 {
        let m = random_mesh(&mut rng, 6, 5);
        let mut off_bytes = Vec::new();
        off::write_off(&m, &mut off_bytes).unwrap();
        let mut ply_bytes = Vec::new();
        ply::write_ply(&m, None, &[], &mut ply_bytes).unwrap();
        let p = random_poly(&mut rng, 6, 4, 5);
        let enc = [Enc::Ascii, Enc::Le, Enc::Be][round % 3];
        let custom = write_ply_custom(&p, enc, &mut rng);
        let files = [
            ("cut/small.off", off_bytes, TruncRule::Text),
            ("cut/small.ply", ply_bytes.clone(), TruncRule::Binary { header_len: ply_header_end(&ply_bytes).unwrap() }),
            (
                "cut/custom.ply",
                custom.bytes,
                if enc == Enc::Ascii { TruncRule::Text } else { TruncRule::Binary { header_len: custom.header_len } },
            ),
        ];
        for (name, bytes, rule) in files {
            let full = parse_mesh(&bytes, name).unwrap();
            for k in 0..bytes.len() {
                let out = run_checked(name, &bytes[..k]).unwrap_or_else(|e| panic!("{e}"));
                if let Err(m) = check_truncation(rule, &bytes, k, &full, &out.result) {
                    panic!("{m}\n  {}", describe(name, &bytes[..k]));
                }
            }
        }
    }
}

/// Declared counts are never trusted: tiny files claiming 2^31 (or 2^32 - 1)
/// elements fail at once, without allocating for them.
#[test]
fn huge_declared_counts_fail_fast_without_allocating() {
    fn binary_ply(header_tail: &str, payload: &[u8]) -> Vec<u8> {
        let mut v = format!("ply\nformat binary_little_endian 1.0\n{header_tail}end_header\n").into_bytes();
        v.extend_from_slice(payload);
        v
    }
    let xyz = "property float x\nproperty float y\nproperty float z\n";
    let tri: Vec<u8> = [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0].iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut huge_list = tri.clone();
    huge_list.extend(u32::MAX.to_le_bytes());
    huge_list.extend([0u8; 12]);
    let cases: Vec<(&str, Vec<u8>)> = vec![
        // The shortest OFF claiming 2^31 vertices (17 bytes; the count alone has 10 digits).
        ("huge/glued.off", b"OFF2147483648 0 0".to_vec()),
        ("huge/vertices.off", b"OFF\n2147483648 1 0\n".to_vec()),
        ("huge/faces.off", b"OFF\n3 2147483648 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n".to_vec()),
        ("huge/polygon.off", b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2147483648 0 1 2\n".to_vec()),
        ("huge/max.off", b"OFF\n18446744073709551615 18446744073709551615 0\n".to_vec()),
        (
            "huge/vertices_ascii.ply",
            format!("ply\nformat ascii 1.0\nelement vertex 2147483648\n{xyz}element face 1\nproperty list uchar int vertex_indices\nend_header\n").into_bytes(),
        ),
        (
            "huge/vertices_binary.ply",
            binary_ply(&format!("element vertex 2147483648\n{xyz}element face 1\nproperty list uchar int vertex_indices\n"), &tri),
        ),
        (
            "huge/faces_binary.ply",
            binary_ply(&format!("element vertex 3\n{xyz}element face 2147483648\nproperty list uchar int vertex_indices\n"), &tri),
        ),
        (
            "huge/list_binary.ply",
            binary_ply(&format!("element vertex 3\n{xyz}element face 1\nproperty list uint int vertex_indices\n"), &huge_list),
        ),
        (
            "huge/list_ascii.ply",
            format!("ply\nformat ascii 1.0\nelement vertex 3\n{xyz}element face 1\nproperty list uint int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n4294967295 0 1 2\n").into_bytes(),
        ),
        ("huge/index.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2147483648\n".to_vec()),
        ("huge/negative.obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -2147483648\n".to_vec()),
    ];
    for (name, bytes) in cases {
        let t = Instant::now();
        let (r, usage) = alloc_count::measure(|| parse_mesh(&bytes, name));
        let elapsed = t.elapsed();
        let e = match r {
            Ok(m) => panic!("{name}: parsed ({} vertices)", m.positions.len()),
            Err(e) => e,
        };
        assert_eq!(e.file, name);
        assert!(elapsed < Duration::from_secs(1), "{name}: took {elapsed:?}");
        // ply-rs-bw reserves at most 65536 list entries (256 KiB of i32).
        assert!(usage.largest < 1 << 20 && usage.peak < 2 << 20, "{name}: allocated {usage:?} ({e})");
    }
}

// ---------------------------------------------------------------------------
// The long-running loop (`make fuzz`).

fn iteration_seed(seed: u64, iter: u64) -> u64 {
    Rng::new(seed ^ iter.wrapping_mul(0xD1B5_4A32_D192_ED03)).next_u64()
}

/// One fuzz input: its name, bytes, and the sample (with its expected mesh)
/// when it is an unmutated valid file, or a once-truncated one.
struct FuzzCase {
    name: String,
    bytes: Vec<u8>,
    fmt: Fmt,
    origin: &'static str,
    mutations: usize,
    valid: Option<Sample>,
    truncated_from: Option<Sample>,
}

fn fuzz_case(seed: u64, iter: u64) -> FuzzCase {
    let mut rng = Rng::new(iteration_seed(seed, iter));
    let fmt = *rng.pick(&Fmt::ALL);
    let big = rng.chance(0.02);
    let (max_v, max_f) = if big { (2000, 3000) } else { (40, 60) };
    let (mut bytes, origin, sample) = match rng.below(10) {
        0 => (random_bytes(&mut rng, 512), "random bytes", None),
        1 | 2 => (token_soup(fmt, &mut rng), "token soup", None),
        _ => {
            let s = valid_sample(fmt, &mut rng, max_v, max_f);
            (s.bytes.clone(), "valid file", Some(s))
        }
    };
    let n = if sample.is_some() && rng.chance(0.1) { 0 } else { 1 + rng.small(6) };
    let splice = valid_sample(*rng.pick(&Fmt::ALL), &mut rng, 6, 6).bytes;
    let mut kinds = Vec::new();
    for _ in 0..n {
        kinds.push(mutate(&mut rng, &mut bytes, &splice));
    }
    let ext = if rng.chance(0.05) { *rng.pick(&["off", "ply", "obj", "OFF", "Ply"]) } else { fmt.ext() };
    let name = format!("fuzz/{iter}.{ext}");
    let (valid, truncated_from) = match (sample, &kinds[..], ext == fmt.ext()) {
        (Some(s), [], true) => (Some(s), None),
        (Some(s), [MutationKind::Truncate], true) if s.trunc.is_some() => (None, Some(s)),
        _ => (None, None),
    };
    FuzzCase { name, bytes, fmt, origin, mutations: n, valid, truncated_from }
}

fn fuzz_check(c: &FuzzCase) -> Result<Outcome, String> {
    if let Some(s) = &c.valid {
        return check_round_trip(&c.name, s);
    }
    let out = run_checked(&c.name, &c.bytes)?;
    if let Some(s) = &c.truncated_from {
        let full = parse_mesh(&s.bytes, &c.name).map_err(|e| format!("valid file failed: {e}"))?;
        let rule = s.trunc.unwrap();
        check_truncation(rule, &s.bytes, c.bytes.len(), &full, &out.result)
            .map_err(|m| format!("{m}\n  {}", describe(&c.name, &c.bytes)))?;
    }
    Ok(out)
}

fn env_u64(name: &str) -> Option<u64> {
    let v = std::env::var(name).ok()?;
    let v = v.trim();
    match v.strip_prefix("0x") {
        Some(h) => u64::from_str_radix(h, 16).ok(),
        None => v.parse().ok(),
    }
}

fn save_failure(seed: u64, iter: u64, c: &FuzzCase) -> String {
    let dir = std::env::temp_dir().join("rdsr-fuzz");
    let _ = std::fs::create_dir_all(&dir);
    let ext = c.name.rsplit('.').next().unwrap_or("bin");
    let path = dir.join(format!("{seed:#x}-{iter}.{ext}"));
    match std::fs::write(&path, &c.bytes) {
        Ok(()) => path.display().to_string(),
        Err(e) => format!("(could not write {}: {e})", path.display()),
    }
}

/// Aborts the process when one input runs for more than `limit`, after
/// printing how to replay it (a hang would otherwise just stall `make fuzz`).
struct Watchdog {
    busy_since_ms: std::sync::Arc<std::sync::atomic::AtomicU64>,
    iter: std::sync::Arc<std::sync::atomic::AtomicU64>,
    origin: Instant,
}

impl Watchdog {
    fn start(seed: u64, limit: Duration) -> Watchdog {
        use std::sync::atomic::{AtomicU64, Ordering};
        use std::sync::Arc;
        let busy_since_ms = Arc::new(AtomicU64::new(u64::MAX));
        let iter = Arc::new(AtomicU64::new(0));
        let origin = Instant::now();
        let (b, i) = (busy_since_ms.clone(), iter.clone());
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let since = b.load(Ordering::SeqCst);
            let now = origin.elapsed().as_millis() as u64;
            if since != u64::MAX && now.saturating_sub(since) > limit.as_millis() as u64 {
                let it = i.load(Ordering::SeqCst);
                let c = fuzz_case(seed, it);
                let path = save_failure(seed, it, &c);
                eprintln!(
                    "FUZZ HANG at FUZZ_SEED={seed:#x} FUZZ_ITER={it}: one input ran for more than {limit:?}\n  {}\n  input saved to {path}",
                    describe(&c.name, &c.bytes)
                );
                std::process::exit(1);
            }
        });
        Watchdog { busy_since_ms, iter, origin }
    }
    fn enter(&self, iter: u64) {
        use std::sync::atomic::Ordering;
        self.iter.store(iter, Ordering::SeqCst);
        self.busy_since_ms.store(self.origin.elapsed().as_millis() as u64, Ordering::SeqCst);
    }
    fn leave(&self) {
        self.busy_since_ms.store(u64::MAX, std::sync::atomic::Ordering::SeqCst);
    }
}

#[test]
#[ignore = "long-running fuzz loop: make fuzz (FUZZ_SECONDS, FUZZ_SEED, FUZZ_ITER)"]
fn fuzz_for_a_while() {
    let seconds = env_u64("FUZZ_SECONDS").unwrap_or(60);
    let seed = env_u64("FUZZ_SEED").unwrap_or(0x5244_5352_4655_5A5A);
    let only = env_u64("FUZZ_ITER");
    match only {
        Some(i) => println!("replaying FUZZ_SEED={seed:#x} FUZZ_ITER={i}"),
        None => println!("fuzzing the OFF/PLY/OBJ readers for {seconds} s, FUZZ_SEED={seed:#x}"),
    }
    let start = Instant::now();
    let deadline = Duration::from_secs(seconds);
    let mut failures = Vec::new();
    let mut tried = 0u64;
    let mut parsed = [0u64; 4];
    let mut rejected = [0u64; 4];
    let mut bytes_total = 0u64;
    let mut slowest = (Duration::ZERO, 0u64);
    let (mut round_trips, mut truncations) = (0u64, 0u64);
    let watchdog = Watchdog::start(seed, Duration::from_secs(10));
    let mut iter = only.unwrap_or(0);
    loop {
        if only.is_none() && start.elapsed() >= deadline {
            break;
        }
        let c = fuzz_case(seed, iter);
        if only.is_some() {
            println!("{:?} input ({}, {} mutations):\n  {}", c.fmt, c.origin, c.mutations, describe(&c.name, &c.bytes));
        }
        tried += 1;
        bytes_total += c.bytes.len() as u64;
        let fi = Fmt::ALL.iter().position(|&f| f == c.fmt).unwrap();
        round_trips += c.valid.is_some() as u64;
        truncations += c.truncated_from.is_some() as u64;
        watchdog.enter(iter);
        let checked = fuzz_check(&c);
        watchdog.leave();
        match checked {
            Ok(out) => {
                if out.result.is_ok() {
                    parsed[fi] += 1;
                } else {
                    rejected[fi] += 1;
                }
                if out.elapsed > slowest.0 {
                    slowest = (out.elapsed, iter);
                }
                if only.is_some() {
                    println!(
                        "result (vertices, faces): {:?} in {:?}",
                        out.result.map(|m| (m.positions.len(), m.faces.len())),
                        out.elapsed
                    );
                }
            }
            Err(msg) => {
                let path = save_failure(seed, iter, &c);
                eprintln!(
                    "FUZZ FAILURE at FUZZ_SEED={seed:#x} FUZZ_ITER={iter} ({:?}, {}, {} mutations): {msg}\n  input saved to {path}\n  replay: FUZZ_SEED={seed:#x} FUZZ_ITER={iter} cargo test --release -p rdsr-formats --test it fuzz_readers::fuzz_for_a_while -- --ignored --nocapture",
                    c.fmt, c.origin, c.mutations
                );
                failures.push(iter);
                if failures.len() >= 20 {
                    break;
                }
            }
        }
        if only.is_some() {
            break;
        }
        iter += 1;
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "fuzz: {tried} inputs in {elapsed:.1} s ({:.0}/s, {:.1} MB), FUZZ_SEED={seed:#x}",
        tried as f64 / elapsed.max(1e-9),
        bytes_total as f64 / 1e6
    );
    for (i, f) in Fmt::ALL.iter().enumerate() {
        println!("  {f:?}: {} parsed, {} rejected", parsed[i], rejected[i]);
    }
    println!(
        "  {round_trips} unmutated valid files checked against their mesh, {truncations} truncations against the truncation rule"
    );
    println!("  slowest input: iteration {} ({:?})", slowest.1, slowest.0);
    assert!(failures.is_empty(), "{} failing inputs (iterations {:?}), see above", failures.len(), failures);
}
