//! The user-facing contract of the mesh readers for malformed (and a few
//! unusual but valid) files, through `io::parse_mesh` with the file names a
//! user would see: for every case the error kind, the line where the format
//! has lines (OFF, ASCII PLY where ply-rs-bw reports one, OBJ face-size
//! errors), and that the message names the file. Empty meshes parse and are
//! then rejected by `clean` with `Empty`.
//!
//! The tables run in the normal `cargo test`; the `#[ignore]`d tests at the
//! end pin down reader bugs found while writing them (run them with
//! `cargo test --release -p rdsr-formats --test it malformed:: -- --ignored`).

use rdsr_formats::clean::clean;
use rdsr_formats::io::parse_mesh;
use rdsr_formats::{ply, Mesh, MeshErrorKind as K};

/// Where the error must point.
#[derive(Debug, Clone, Copy)]
enum Line {
    /// `line == Some(n)`, and the message shows `file:n:`.
    At(usize),
    /// `line == None`.
    No,
    /// Not checked (the format or the library gives no line for this error).
    Any,
}

#[derive(Debug)]
enum Want {
    /// Parsing fails with this kind. Kinds that carry a message match when
    /// the actual message contains the given text ("" matches any).
    Err(K, Line),
    /// Parses to `nv` vertices and exactly these faces.
    Mesh(usize, Vec<[u32; 3]>),
    /// Parses (the format allows it), and `clean` then fails with `Empty`.
    CleanEmpty,
}

struct Case {
    file: &'static str,
    input: Vec<u8>,
    want: Want,
}

fn err(file: &'static str, input: impl AsRef<[u8]>, kind: K, line: Line) -> Case {
    Case { file, input: input.as_ref().to_vec(), want: Want::Err(kind, line) }
}

fn mesh(file: &'static str, input: impl AsRef<[u8]>, nv: usize, faces: &[[u32; 3]]) -> Case {
    Case { file, input: input.as_ref().to_vec(), want: Want::Mesh(nv, faces.to_vec()) }
}

fn empty(file: &'static str, input: impl AsRef<[u8]>) -> Case {
    Case { file, input: input.as_ref().to_vec(), want: Want::CleanEmpty }
}

fn s(m: &str) -> String {
    m.to_string()
}

fn kind_matches(want: &K, got: &K) -> bool {
    match (want, got) {
        (K::Io(w), K::Io(g))
        | (K::Truncated(w), K::Truncated(g))
        | (K::BadHeader(w), K::BadHeader(g))
        | (K::CountMismatch(w), K::CountMismatch(g))
        | (K::NonFinite(w), K::NonFinite(g))
        | (K::BadNumber(w), K::BadNumber(g))
        | (K::Empty(w), K::Empty(g))
        | (K::UnknownFormat(w), K::UnknownFormat(g))
        | (K::Format(w), K::Format(g)) => g.contains(w.as_str()),
        _ => want == got,
    }
}

/// Checks one case; returns a description of what is wrong.
fn check(c: &Case) -> Result<(), String> {
    let r = parse_mesh(&c.input, c.file);
    match (&c.want, r) {
        (Want::Err(kind, line), Err(e)) => {
            let shown = e.to_string();
            let mut problems = Vec::new();
            if e.file != c.file {
                problems.push(format!("error names file {:?}", e.file));
            }
            if !shown.contains(c.file) {
                problems.push("message does not contain the file name".to_string());
            }
            if !kind_matches(kind, &e.kind) {
                problems.push(format!("kind {:?}, expected {kind:?}", e.kind));
            }
            match (line, e.line) {
                (Line::At(n), Some(l)) if *n == l => {
                    if !shown.starts_with(&format!("{}:{n}: ", c.file)) {
                        problems.push(format!("message does not start with '{}:{n}: '", c.file));
                    }
                }
                (Line::At(n), l) => problems.push(format!("line {l:?}, expected Some({n})")),
                (Line::No, Some(l)) => problems.push(format!("line Some({l}), expected None")),
                _ => {}
            }
            if problems.is_empty() {
                Ok(())
            } else {
                Err(format!("{} (error: {shown})", problems.join("; ")))
            }
        }
        (Want::Err(kind, _), Ok(m)) => {
            Err(format!("parsed ({} vertices, faces {:?}), expected {kind:?}", m.positions.len(), m.faces))
        }
        (Want::Mesh(nv, faces), Ok(m)) => {
            if m.positions.len() == *nv && &m.faces == faces {
                Ok(())
            } else {
                Err(format!("parsed to {} vertices, faces {:?}; expected {nv}, {faces:?}", m.positions.len(), m.faces))
            }
        }
        (Want::CleanEmpty, Ok(m)) => match clean(&m, c.file) {
            Err(e) if matches!(e.kind, K::Empty(_)) && e.file == c.file => {
                if e.to_string().contains(c.file) {
                    Ok(())
                } else {
                    Err(format!("clean's message does not name the file: {e}"))
                }
            }
            Err(e) => Err(format!("clean failed with {e:?}, expected Empty")),
            Ok((c2, _)) => {
                Err(format!("clean accepted it ({} vertices, {} faces)", c2.positions.len(), c2.faces.len()))
            }
        },
        (_, Err(e)) => Err(format!("failed: {e}")),
    }
}

fn run_table(cases: Vec<Case>) {
    let mut failures = Vec::new();
    for c in &cases {
        if let Err(m) = check(c) {
            failures.push(format!("  {}: {m}\n    input: {:?}", c.file, String::from_utf8_lossy(&c.input)));
        }
    }
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), cases.len(), failures.join("\n"));
}

// ---------------------------------------------------------------------------
// OFF

/// A triangle; line 1 `OFF`, 2 the counts, 3-5 the vertices, 6 the face.
const OFF_TRI: &str = "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";

fn off_tri_with_face(face: &str) -> String {
    format!("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n{face}\n")
}

fn off_tri_with_vertex2(v: &str) -> String {
    format!("OFF\n3 1 0\n0 0 0\n1 0 0\n{v}\n3 0 1 2\n")
}

const OFF_SQUARE: &str = "0 0 0\n1 0 0\n1 1 0\n0 1 0\n";

#[test]
fn off_table() {
    let nonfinite: Vec<Case> = ["nan", "-nan", "NaN", "inf", "+inf", "-infinity", "1e400", "-1e309"]
        .iter()
        .map(|t| {
            err(
                "bad/nonfinite.off",
                off_tri_with_vertex2(&format!("0 1 {t}")),
                K::NonFinite(s("vertex 2 coordinate")),
                Line::At(5),
            )
        })
        .collect();
    let mut cases = vec![
        // Truncated files.
        err("bad/truncated.off", "", K::Truncated(s("no OFF header")), Line::No),
        err(
            "bad/truncated.off",
            "\n  \n# only a comment\n",
            K::Truncated(s("no OFF header")),
            Line::No,
        ),
        err(
            "bad/truncated.off",
            "# comment\nOFF 3",
            K::Truncated(s("header ends before")),
            Line::At(2),
        ),
        err(
            "bad/truncated.off",
            "OFF\n# two of three\n3 1 0\n0 0 0\n\n1 0 0\n",
            K::Truncated(s("expected 3 vertices, found 2")),
            Line::At(6),
        ),
        err(
            "bad/truncated.off",
            "OFF\n3 2 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            K::Truncated(s("expected 2 faces, found 1")),
            Line::At(6),
        ),
        err(
            "bad/truncated.off",
            "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1",
            K::CountMismatch(s("vertex 2 has 2 coordinates")),
            Line::At(5),
        ),
        err(
            "bad/truncated.off",
            "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1",
            K::CountMismatch(s("declares 3 vertices but lists 2")),
            Line::At(6),
        ),
        // Counts that do not match.
        err(
            "bad/count.off",
            format!("OFF\n4 1 0\n{OFF_SQUARE}4 0 1 2\n"),
            K::CountMismatch(s("face 0 declares 4 vertices but lists 3")),
            Line::At(7),
        ),
        err(
            "bad/count.off",
            "OFF\n3 1 0\n0 0 0\n1 0\n0 1 0\n3 0 1 2\n",
            K::CountMismatch(s("vertex 1 has 2 coordinates, expected 3")),
            Line::At(4),
        ),
        err(
            "bad/count.off",
            format!("{OFF_TRI}3 2 1 0\n"),
            K::CountMismatch(s("data after the 3 vertices and 1 faces")),
            Line::At(7),
        ),
        err(
            "bad/count.off",
            format!("{OFF_TRI}# more\n\n0 0 1\n"),
            K::CountMismatch(s("data after")),
            Line::At(9),
        ),
        err(
            "bad/count.off",
            "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0\n0 1 0 0 0 1\n3 0 1 2\n",
            K::CountMismatch(s("vertex 1 lacks the normal")),
            Line::At(4),
        ),
        err(
            "bad/count.off",
            "OFF\n3 1 0 9\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            K::BadHeader(s("more than three counts")),
            Line::At(2),
        ),
        err(
            "bad/count.off",
            off_tri_with_face("4294967295 0 1 2"),
            K::CountMismatch(s("declares 4294967295 vertices but lists 3")),
            Line::At(6),
        ),
        // Indices out of range, negative ones included.
        err(
            "bad/index.off",
            off_tri_with_face("3 0 1 3"),
            K::IndexOutOfRange {
                index: 3,
                vertex_count: 3,
            },
            Line::At(6),
        ),
        err(
            "bad/index.off",
            off_tri_with_face("3 -2 1 2"),
            K::IndexOutOfRange {
                index: -2,
                vertex_count: 3,
            },
            Line::At(6),
        ),
        err(
            "bad/index.off",
            off_tri_with_face("3 0 1 2147483648"),
            K::IndexOutOfRange {
                index: 2147483648,
                vertex_count: 3,
            },
            Line::At(6),
        ),
        err(
            "bad/index.off",
            off_tri_with_face("3 0 1 2.0"),
            K::BadNumber(s("face 0 index '2.0'")),
            Line::At(6),
        ),
        err(
            "bad/index.off",
            off_tri_with_face("three 0 1 2"),
            K::BadNumber(s("face 0 vertex count")),
            Line::At(6),
        ),
        err(
            "bad/number.off",
            off_tri_with_vertex2("0 1 zero"),
            K::BadNumber(s("vertex 2 coordinate 'zero'")),
            Line::At(5),
        ),
        // Faces with fewer than 3 vertices.
        err(
            "bad/small_face.off",
            off_tri_with_face("2 0 1"),
            K::FaceTooSmall(2),
            Line::At(6),
        ),
        err(
            "bad/small_face.off",
            off_tri_with_face("1 0"),
            K::FaceTooSmall(1),
            Line::At(6),
        ),
        err(
            "bad/small_face.off",
            off_tri_with_face("0"),
            K::FaceTooSmall(0),
            Line::At(6),
        ),
        // Empty meshes parse; cleaning rejects them.
        empty("bad/empty.off", "OFF\n0 0 0\n"),
        empty("bad/empty.off", "OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n"),
        empty("bad/empty.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n2 0 0\n3 0 1 2\n"),
        empty("bad/empty.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 0 1\n"),
        // Not a mesh (or not OFF).
        err(
            "bad/not_a_mesh.off",
            "hello world\n",
            K::BadHeader(s("expected 'OFF', found 'hello world'")),
            Line::At(1),
        ),
        err(
            "bad/not_a_mesh.off",
            "ply\nformat ascii 1.0\n",
            K::BadHeader(s("expected 'OFF'")),
            Line::At(1),
        ),
        err(
            "bad/not_a_mesh.off",
            "OFFX 3 1 0\n",
            K::BadHeader(s("expected 'OFF'")),
            Line::At(1),
        ),
        err(
            "bad/not_a_mesh.off",
            b"\x00\xff\xfeOFF".as_slice(),
            K::BadHeader(s("not text")),
            Line::No,
        ),
        err(
            "bad/header.off",
            "OFF\n3 one 0\n",
            K::BadHeader(s("face count 'one'")),
            Line::At(2),
        ),
        // Header styles: Princeton's `OFF` on its own line and `OFF` glued
        // to the counts, both must parse; also counts after a space or
        // spread over lines.
        mesh(
            "ok/princeton.off",
            format!("OFF\n4 2 0\n{OFF_SQUARE}3 0 1 2\n3 0 2 3\n"),
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
        mesh(
            "ok/glued.off",
            format!("OFF4 2 0\n{OFF_SQUARE}3 0 1 2\n3 0 2 3\n"),
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
        mesh(
            "ok/same_line.off",
            format!("OFF 4 2 0\n{OFF_SQUARE}3 0 1 2\n3 0 2 3\n"),
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
        mesh(
            "ok/spread.off",
            format!("OFF\n4\n2 0\n{OFF_SQUARE}3 0 1 2\n3 0 2 3\n"),
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
        // Comments, blank lines, CRLF, colours.
        mesh(
            "ok/comments.off",
            "# made by hand\nOFF # keyword\n\n3 1 0 # counts\n# the vertices\n0 0 0\n1 0 0 # second\n\n0 1 0\n# the face\n3 0 1 2 # done\n# trailing comment\n\n",
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/crlf.off",
            "OFF\r\n3 1 0\r\n0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n",
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/colours.off",
            "COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 0.5 0.5 0.5\n",
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/normals.off",
            "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n3 0 1 2\n",
            3,
            &[[0, 1, 2]],
        ),
        // Polygons are fan-triangulated from their first vertex.
        mesh(
            "ok/quad.off",
            format!("OFF\n4 1 0\n{OFF_SQUARE}4 3 0 1 2\n"),
            4,
            &[[3, 0, 1], [3, 1, 2]],
        ),
        mesh(
            "ok/polygons.off",
            "OFF\n6 2 0\n0 0 0\n1 0 0\n2 1 0\n1 2 0\n0 2 0\n5 5 5\n5 0 1 2 3 4\n3 4 5 0\n",
            6,
            &[[0, 1, 2], [0, 2, 3], [0, 3, 4], [4, 5, 0]],
        ),
    ];
    cases.extend(nonfinite);
    run_table(cases);
}

// ---------------------------------------------------------------------------
// ASCII PLY

/// Header of a triangle file: 9 lines, so the vertices are lines 10-12 and
/// the face line 13.
const PLY_HEADER: &str = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";

fn ply_tri(v1: &str, face: &str) -> String {
    format!("{PLY_HEADER}0 0 0\n{v1}\n0 1 0\n{face}\n")
}

fn ply_ascii(elements: &str, data: &str) -> String {
    format!("ply\nformat ascii 1.0\n{elements}end_header\n{data}")
}

const XYZ: &str = "property float x\nproperty float y\nproperty float z\n";
const FACE_LIST: &str = "property list uchar int vertex_indices\n";

#[test]
fn ply_ascii_table() {
    let cases = vec![
        // Truncated files.
        err("bad/truncated.ply", "", K::Truncated(s("magic number")), Line::No),
        err(
            "bad/truncated.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\n",
            K::Truncated(s("missing 'end_header'")),
            Line::At(4),
        ),
        err(
            "bad/truncated.ply",
            format!("{PLY_HEADER}0 0 0\n1 0 0\n"),
            K::Truncated(s("element 'vertex' (expected 3, got 2)")),
            Line::At(12),
        ),
        err(
            "bad/truncated.ply",
            format!("{PLY_HEADER}0 0 0\n1 0 0\n0 1 0\n"),
            K::Truncated(s("element 'face' (expected 1, got 0)")),
            Line::At(13),
        ),
        err(
            "bad/truncated.ply",
            format!("{PLY_HEADER}0 0 0\n1 0 0\n0 1 0\n3 0 1"),
            K::Format(s("Expected 3 list elements, but found only 2")),
            Line::At(13),
        ),
        err(
            "bad/truncated.ply",
            "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_hea",
            K::Format(s("Couldn't parse line")),
            Line::At(5),
        ),
        // Counts that do not match (reported by ply-rs-bw as format errors).
        err(
            "bad/count.ply",
            ply_tri("1 0 0", "4 0 1 2"),
            K::Format(s("Expected 4 list elements, but found only 3")),
            Line::At(13),
        ),
        err(
            "bad/count.ply",
            ply_tri("1 0", "3 0 1 2"),
            K::Format(s("found nothing")),
            Line::At(11),
        ),
        err(
            "bad/count.ply",
            format!("{PLY_HEADER}0 0 0\n\n1 0 0\n0 1 0\n3 0 1 2\n"),
            K::Format(s("found nothing")),
            Line::At(11),
        ),
        err(
            "bad/count.ply",
            ply_ascii(
                &format!("element vertex 2\nproperty float x\nproperty float y\nelement face 0\n{FACE_LIST}"),
                "0 0\n1 0\n",
            ),
            K::CountMismatch(s("vertex 0 lacks an x, y or z property")),
            Line::Any,
        ),
        err(
            "bad/count.ply",
            ply_ascii(
                &format!("element vertex 3\n{XYZ}element face 1\nproperty list uchar int corners\n"),
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            ),
            K::CountMismatch(s("face 0 has no vertex_indices list")),
            Line::Any,
        ),
        err(
            "bad/count.ply",
            format!("ply\nformat ascii 1.0\nelement vertex 2147483648\n{XYZ}element face 1\n{FACE_LIST}end_header\n"),
            K::Truncated(s("header declares 2147483648 'vertex' elements")),
            Line::Any,
        ),
        // Indices out of range, negative ones included.
        err(
            "bad/index.ply",
            ply_tri("1 0 0", "3 0 1 3"),
            K::IndexOutOfRange {
                index: 3,
                vertex_count: 3,
            },
            Line::Any,
        ),
        err(
            "bad/index.ply",
            ply_tri("1 0 0", "3 0 -1 2"),
            K::IndexOutOfRange {
                index: -1,
                vertex_count: 3,
            },
            Line::Any,
        ),
        err(
            "bad/index.ply",
            ply_tri("1 0 0", "3 0 1 4294967295"),
            K::Format(s("Couldn't parse element at index 2")),
            Line::At(13),
        ),
        err(
            "bad/index.ply",
            ply_ascii(
                &format!("element vertex 3\n{XYZ}element face 1\nproperty list uchar uint vertex_indices\n"),
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 4294967295\n",
            ),
            K::IndexOutOfRange {
                index: 4294967295,
                vertex_count: 3,
            },
            Line::Any,
        ),
        // Non-finite coordinates: numbers that overflow are NonFinite; the
        // words nan/inf are not numbers to ply-rs-bw's grammar.
        err(
            "bad/nonfinite.ply",
            ply_tri("1 1e999 0", "3 0 1 2"),
            K::NonFinite(s("vertex 1")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.ply",
            ply_tri("1 0 -3.5e38", "3 0 1 2"),
            K::NonFinite(s("vertex 1")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.ply",
            ply_tri("1 nan 0", "3 0 1 2"),
            K::Format(s("Couldn't read element line")),
            Line::At(11),
        ),
        err(
            "bad/nonfinite.ply",
            ply_tri("inf 0 0", "3 0 1 2"),
            K::Format(s("Couldn't read element line")),
            Line::At(11),
        ),
        // Faces with fewer than 3 vertices.
        err(
            "bad/small_face.ply",
            ply_tri("1 0 0", "2 0 1"),
            K::FaceTooSmall(2),
            Line::Any,
        ),
        err(
            "bad/small_face.ply",
            ply_tri("1 0 0", "0"),
            K::FaceTooSmall(0),
            Line::Any,
        ),
        // Empty meshes.
        empty(
            "bad/empty.ply",
            ply_ascii(&format!("element vertex 0\n{XYZ}element face 0\n{FACE_LIST}"), ""),
        ),
        empty(
            "bad/empty.ply",
            ply_ascii(
                &format!("element vertex 3\n{XYZ}element face 0\n{FACE_LIST}"),
                "0 0 0\n1 0 0\n0 1 0\n",
            ),
        ),
        // Not a mesh, or not a PLY mesh.
        err(
            "bad/not_a_mesh.ply",
            "hello world\n",
            K::Format(s("Expected magic number 'ply'")),
            Line::At(1),
        ),
        err(
            "bad/not_a_mesh.ply",
            OFF_TRI,
            K::Format(s("Expected magic number 'ply'")),
            Line::At(1),
        ),
        err(
            "bad/header.ply",
            "ply\nelement vertex 0\nend_header\n",
            K::Format(s("No format line found")),
            Line::Any,
        ),
        err(
            "bad/header.ply",
            ply_ascii(&format!("element vertex 1\n{XYZ}"), "0 0 0\n"),
            K::BadHeader(s("no 'face' element")),
            Line::No,
        ),
        err(
            "bad/header.ply",
            ply_ascii(&format!("element face 0\n{FACE_LIST}"), ""),
            K::BadHeader(s("no 'vertex' element")),
            Line::No,
        ),
        err(
            "bad/header.ply",
            "ply\nformat ascii 1.0\nproperty float x\nend_header\n",
            K::Format(s("without preceding element")),
            Line::At(3),
        ),
        // Comments, obj_info, CRLF, the `vertex_index` name, element order.
        mesh(
            "ok/comments.ply",
            format!("ply\nformat ascii 1.0\ncomment made by hand\nobj_info nothing\nelement vertex 3\n{XYZ}comment the faces\nelement face 1\n{FACE_LIST}end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/crlf.ply",
            ply_tri("1 0 0", "3 0 1 2").replace('\n', "\r\n"),
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/vertex_index.ply",
            ply_ascii(
                &format!("element vertex 3\n{XYZ}element face 1\nproperty list uchar int vertex_index\n"),
                "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n",
            ),
            3,
            &[[0, 1, 2]],
        ),
        mesh(
            "ok/faces_first.ply",
            ply_ascii(
                &format!("element face 1\n{FACE_LIST}element vertex 3\n{XYZ}"),
                "3 2 1 0\n0 0 0\n1 0 0\n0 1 0\n",
            ),
            3,
            &[[2, 1, 0]],
        ),
        mesh(
            "ok/extra_properties.ply",
            ply_ascii(
                "element vertex 3\nproperty double z\nproperty uchar red\nproperty float y\nproperty float x\nelement face 1\nproperty uchar flags\nproperty list uchar uint vertex_indices\nproperty list uchar float texcoord\nelement edge 1\nproperty int vertex1\nproperty int vertex2\n",
                "0 255 0 0\n0 0 0 1\n0 9 1 0\n1 3 0 1 2 2 0.5 0.5\n0 1\n",
            ),
            3,
            &[[0, 1, 2]],
        ),
        // Polygons are fan-triangulated.
        mesh(
            "ok/polygons.ply",
            ply_ascii(
                &format!("element vertex 5\n{XYZ}element face 2\n{FACE_LIST}"),
                "0 0 0\n1 0 0\n2 1 0\n1 2 0\n0 2 0\n5 0 1 2 3 4\n4 4 3 1 0\n",
            ),
            5,
            &[[0, 1, 2], [0, 2, 3], [0, 3, 4], [4, 3, 1], [4, 1, 0]],
        ),
    ];
    run_table(cases);
}

// ---------------------------------------------------------------------------
// Binary PLY

/// A little- or big-endian PLY: `vertices` as float x y z, `faces` as
/// `list uchar int vertex_indices`; `patch` may change the payload.
fn ply_bin(big_endian: bool, vertices: &[[f32; 3]], faces: &[&[i32]], patch: impl FnOnce(&mut Vec<u8>)) -> Vec<u8> {
    let mut out = format!(
        "ply\nformat binary_{}_endian 1.0\nelement vertex {}\n{XYZ}element face {}\n{FACE_LIST}end_header\n",
        if big_endian { "big" } else { "little" },
        vertices.len(),
        faces.len()
    )
    .into_bytes();
    let mut payload = Vec::new();
    for v in vertices {
        for c in v {
            payload.extend(if big_endian { c.to_be_bytes() } else { c.to_le_bytes() });
        }
    }
    for f in faces {
        payload.push(f.len() as u8);
        for i in *f {
            payload.extend(if big_endian { i.to_be_bytes() } else { i.to_le_bytes() });
        }
    }
    patch(&mut payload);
    out.extend(payload);
    out
}

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

#[test]
fn ply_binary_table() {
    let written = {
        let m = Mesh::new(TRI.iter().map(|v| glam::Vec3::from_array(*v).as_dvec3()).collect(), vec![[0, 1, 2]]);
        let mut b = Vec::new();
        ply::write_ply(&m, Some(&m.vertex_normals()), &["a comment".into()], &mut b).unwrap();
        b
    };
    let header_len = written.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
    let cases = vec![
        // Truncated files: anywhere in the payload.
        err("bad/truncated.ply", &written[..written.len() - 1], K::Truncated(s("element 'face'")), Line::Any),
        err("bad/truncated.ply", &written[..header_len + 30], K::Truncated(s("element 'vertex'")), Line::Any),
        err("bad/truncated.ply", &written[..header_len], K::Truncated(s("")), Line::Any),
        err(
            "bad/truncated.ply",
            ply_bin(false, &TRI, &[&[0, 1, 2]], |p| p.truncate(p.len() - 4)),
            K::Truncated(s("")),
            Line::Any,
        ),
        err("bad/truncated.ply", ply_bin(false, &TRI, &[&[0, 1, 2]], |p| p[36] = 200), K::Truncated(s("")), Line::Any),
        // Declared counts far beyond the file.
        err(
            "bad/count.ply",
            replace_once(
                &ply_bin(false, &TRI, &[&[0, 1, 2]], |_| {}),
                b"element vertex 3",
                b"element vertex 2147483648",
            ),
            K::Truncated(s("header declares 2147483648 'vertex' elements")),
            Line::Any,
        ),
        // Indices out of range, negative ones included.
        err(
            "bad/index.ply",
            ply_bin(false, &TRI, &[&[0, 1, 3]], |_| {}),
            K::IndexOutOfRange { index: 3, vertex_count: 3 },
            Line::Any,
        ),
        err(
            "bad/index.ply",
            ply_bin(true, &TRI, &[&[0, -1, 2]], |_| {}),
            K::IndexOutOfRange { index: -1, vertex_count: 3 },
            Line::Any,
        ),
        // Non-finite coordinates.
        err(
            "bad/nonfinite.ply",
            ply_bin(false, &[[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]], &[&[0, 1, 2]], |_| {}),
            K::NonFinite(s("vertex 1")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.ply",
            ply_bin(true, &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, f32::NEG_INFINITY, 0.0]], &[&[0, 1, 2]], |_| {}),
            K::NonFinite(s("vertex 2")),
            Line::Any,
        ),
        // Faces with fewer than 3 vertices.
        err("bad/small_face.ply", ply_bin(false, &TRI, &[&[0, 1, 2], &[0, 1]], |_| {}), K::FaceTooSmall(2), Line::Any),
        err("bad/small_face.ply", ply_bin(false, &TRI, &[&[]], |_| {}), K::FaceTooSmall(0), Line::Any),
        // Empty meshes.
        empty("bad/empty.ply", ply_bin(false, &[], &[], |_| {})),
        empty("bad/empty.ply", ply_bin(true, &TRI, &[], |_| {})),
        // Valid: our writer, both byte orders, polygons.
        mesh("ok/written.ply", &written, 3, &[[0, 1, 2]]),
        mesh("ok/little.ply", ply_bin(false, &TRI, &[&[0, 1, 2]], |_| {}), 3, &[[0, 1, 2]]),
        mesh("ok/big.ply", ply_bin(true, &TRI, &[&[2, 1, 0]], |_| {}), 3, &[[2, 1, 0]]),
        mesh(
            "ok/polygon.ply",
            ply_bin(
                true,
                &[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]],
                &[&[0, 1, 2, 3]],
                |_| {},
            ),
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
    ];
    run_table(cases);
}

fn replace_once(hay: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    let k = hay.windows(from.len()).position(|w| w == from).expect("pattern present");
    [&hay[..k], to, &hay[k + from.len()..]].concat()
}

// ---------------------------------------------------------------------------
// OBJ

/// Three vertices on lines 1-3.
const OBJ_V3: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

#[test]
fn obj_table() {
    let cases = vec![
        // Truncated files (OBJ has no counts: only broken last lines show).
        err("bad/truncated.obj", format!("{OBJ_V3}f 1 2"), K::FaceTooSmall(2), Line::At(4)),
        err(
            "bad/truncated.obj",
            "v 0 0 0\nv 1 0 0\nv 0 1",
            K::CountMismatch(s("vertex 2 has 2 coordinates")),
            Line::At(3),
        ),
        // Counts that do not match: a vertex with 2 coordinates.
        err(
            "bad/count.obj",
            "v 0 0 0\nv 1 0\nv 0 1 0\nf 1 2 3\n",
            K::CountMismatch(s("vertex 1 has 2 coordinates")),
            Line::At(2),
        ),
        err("bad/count.obj", format!("{OBJ_V3}f 1 2 x\n"), K::BadNumber(s("face index 'x'")), Line::At(4)),
        // Faces with fewer than 3 vertices: with the line.
        err("bad/small_face.obj", format!("{OBJ_V3}f 1 2 3\n\nf 3 1\n"), K::FaceTooSmall(2), Line::At(6)),
        err("bad/small_face.obj", format!("# one\n{OBJ_V3}f 1\n"), K::FaceTooSmall(1), Line::At(5)),
        err("bad/small_face.obj", format!("{OBJ_V3}f\n"), K::FaceTooSmall(0), Line::At(4)),
        err("bad/small_face.obj", format!("{OBJ_V3}f 1/1 2/1 # 3\n"), K::FaceTooSmall(2), Line::At(4)),
        err("bad/small_face.obj", format!("{OBJ_V3}f 1 2 3\r\nf 1 2\r\n"), K::FaceTooSmall(2), Line::At(5)),
        // Indices out of range, with the line (1-based; negative = relative).
        err(
            "bad/index.obj",
            format!("{OBJ_V3}f 1 2 4\n"),
            K::IndexOutOfRange { index: 4, vertex_count: 3 },
            Line::At(4),
        ),
        err(
            "bad/index.obj",
            format!("{OBJ_V3}f 1 2 -4\n"),
            K::IndexOutOfRange { index: -4, vertex_count: 3 },
            Line::At(4),
        ),
        err(
            "bad/index.obj",
            format!("{OBJ_V3}f 0 1 2\n"),
            K::IndexOutOfRange { index: 0, vertex_count: 3 },
            Line::At(4),
        ),
        err(
            "bad/index.obj",
            format!("{OBJ_V3}f 1 2 2147483648\n"),
            K::IndexOutOfRange { index: 2147483648, vertex_count: 3 },
            Line::At(4),
        ),
        err(
            "bad/index.obj",
            format!("{OBJ_V3}vt 0 0\nf 1/1 2/2 3/1\n"),
            K::Format(s("texcoord index out of bounds")),
            Line::Any,
        ),
        // Non-finite coordinates (OBJ is read in f32: 1e39 overflows).
        err(
            "bad/nonfinite.obj",
            format!("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n"),
            K::NonFinite(s("vertex 1")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.obj",
            format!("v 0 0 0\nv 1 0 0\nv 0 -inf 0\nf 1 2 3\n"),
            K::NonFinite(s("vertex 2")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.obj",
            format!("v 0 0 1e39\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            K::NonFinite(s("vertex 0")),
            Line::Any,
        ),
        err(
            "bad/nonfinite.obj",
            format!("v 1 1 1 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            K::Format(s("scaling (w) by zero")),
            Line::Any,
        ),
        // Empty meshes, and text that is not a mesh: OBJ ignores unknown
        // statements, so these parse and cleaning rejects them.
        empty("bad/empty.obj", ""),
        empty("bad/empty.obj", OBJ_V3),
        empty("bad/empty.obj", "# nothing here\n\n"),
        empty("bad/not_a_mesh.obj", "hello world\nthis is not a mesh\n"),
        empty("bad/empty.obj", format!("{OBJ_V3}f 1 2 1\n")),
        empty("bad/not_a_mesh.obj", b"v 0 0 0\n\xff\xfe\x00binary\n".as_slice()),
        // Valid: comments, index forms, relative indices, groups, CRLF.
        mesh("ok/comments.obj", format!("# exported\n{OBJ_V3}# faces\nf 1 2 3\n"), 3, &[[0, 1, 2]]),
        mesh(
            "ok/forms.obj",
            format!("{OBJ_V3}vt 0 0\nvt 1 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/1/1\nf 1//1 2//1 3//1\nf 1/2 2/1 3/2\n"),
            3,
            &[[0, 1, 2], [0, 1, 2], [0, 1, 2]],
        ),
        mesh("ok/relative.obj", format!("{OBJ_V3}f -3 -2 -1\n"), 3, &[[0, 1, 2]]),
        mesh(
            "ok/groups.obj",
            "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\ng a\nf 1 2 3\ng b\nusemtl none\nf 1 3 4\n",
            4,
            &[[0, 1, 2], [0, 2, 3]],
        ),
        mesh("ok/crlf.obj", format!("{OBJ_V3}f 1 2 3\n").replace('\n', "\r\n"), 3, &[[0, 1, 2]]),
        // Polygons are fan-triangulated.
        mesh(
            "ok/polygon.obj",
            "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 2 0\nf 1 2 3 4 5\n",
            5,
            &[[0, 1, 2], [0, 2, 3], [0, 3, 4]],
        ),
        mesh("ok/quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", 4, &[[0, 1, 2], [0, 2, 3]]),
    ];
    run_table(cases);
}

// ---------------------------------------------------------------------------
// Extensions

#[test]
fn extension_table() {
    let unknown = |file| err(file, OFF_TRI, K::UnknownFormat(s("expected a .off, .obj or .ply file")), Line::No);
    let cases = vec![
        unknown("bad/mesh.stl"),
        unknown("bad/mesh"),
        unknown("bad/mesh.off.gz"),
        unknown("bad/.off"),
        unknown("bad.off/mesh"),
        unknown("bad/mesh.of"),
        mesh("ok/MESH.OFF", OFF_TRI, 3, &[[0, 1, 2]]),
        mesh("ok/archive.zip/dir/mesh.Off", OFF_TRI, 3, &[[0, 1, 2]]),
        // The extension decides, not the content.
        err("bad/off_named.ply", OFF_TRI, K::Format(s("Expected magic number 'ply'")), Line::At(1)),
        err("bad/ply_named.off", PLY_HEADER, K::BadHeader(s("expected 'OFF', found 'ply'")), Line::At(1)),
        empty("bad/off_named.obj", OFF_TRI),
    ];
    run_table(cases);
}

/// `read_mesh` reports unreadable files as `Io` with the path.
#[test]
fn missing_file_is_io_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("missing.off");
    let e = rdsr_formats::io::read_mesh(&path).unwrap_err();
    assert!(matches!(e.kind, K::Io(_)), "{e:?}");
    assert!(e.to_string().contains("missing.off"), "{e}");
    std::fs::write(&path, OFF_TRI).unwrap();
    let m = rdsr_formats::io::read_mesh(&path).unwrap();
    assert_eq!(m.faces, vec![[0, 1, 2]]);
}

// ---------------------------------------------------------------------------
// Bugs found while writing these tables, fixed since: each test states the
// behaviour the contract asks for.

#[test]
fn obj_keeps_vertex_order_and_unused_vertices() {
    let m = parse_mesh(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nf 3 2 1\n", "bug/order.obj").unwrap();
    assert_eq!(
        m.positions,
        vec![
            glam::DVec3::new(0.0, 0.0, 0.0),
            glam::DVec3::new(1.0, 0.0, 0.0),
            glam::DVec3::new(0.0, 1.0, 0.0),
            glam::DVec3::new(5.0, 5.0, 5.0),
        ]
    );
    assert_eq!(m.faces, vec![[2, 1, 0]]);
}

#[test]
fn obj_polylines_are_not_faces() {
    let m = parse_mesh(format!("{OBJ_V3}l 1 2 3\n").as_bytes(), "bug/polyline.obj").unwrap();
    assert!(m.faces.is_empty(), "polyline read as faces {:?}", m.faces);
    let m = parse_mesh(format!("{OBJ_V3}f 1 2 3\nl 1 2\n").as_bytes(), "bug/polyline.obj").unwrap();
    assert_eq!(m.faces, vec![[0, 1, 2]]);
}

#[test]
fn binary_ply_with_a_repeated_property_is_rejected() {
    // Declared record: x x y z (16 bytes); the reader reads x y z (12), so
    // it parses the 4 vertices shifted and takes the 4th for the face.
    let mut f = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float x\nproperty float y\nproperty float z\nelement face 1\n{FACE_LIST}end_header\n"
    )
    .into_bytes();
    for v in [[0.0f32, 9.0, 0.0, 0.0], [1.0, 9.0, 0.0, 0.0], [0.0, 9.0, 1.0, 0.0]] {
        for c in v {
            f.extend(c.to_le_bytes());
        }
    }
    let face: Vec<u8> = std::iter::once(3u8).chain([0i32, 1, 2].iter().flat_map(|i| i.to_le_bytes())).collect();
    f.extend(&face);
    f.extend([0u8; 3]);
    f.extend(&face);
    let r = parse_mesh(&f, "bug/repeated.ply");
    assert!(r.is_err(), "parsed {:?}", r.unwrap());
}

#[test]
fn obj_index_out_of_range_is_reported_as_such() {
    let e = parse_mesh(format!("{OBJ_V3}f 1 2 3\nf 1 2 4\n").as_bytes(), "bug/index.obj").unwrap_err();
    assert!(matches!(e.kind, K::IndexOutOfRange { vertex_count: 3, .. }), "{e:?}");
    assert_eq!(e.line, Some(5), "{e}");
}

#[test]
fn clean_terminates_on_huge_coordinates() {
    // Finite coordinates, so every reader accepts them; found by fuzzing clean.
    let off = "OFF\n5 3 0\n0 1e200 1e300\n0 0 0\n-1e300 -1e300 0\n1e300 1e300 1e300\n1e200 0 1e200\n3 0 1 2\n3 3 2 4\n3 4 2 1\n";
    let m = parse_mesh(off.as_bytes(), "bug/huge.off").unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    // The thread is left spinning if clean hangs; the test still ends.
    std::thread::spawn(move || {
        let _ = tx.send(clean(&m, "bug/huge.off").map(|_| ()));
    });
    let r = rx.recv_timeout(std::time::Duration::from_secs(5)).expect("clean did not return within 5 s");
    if let Err(e) = &r {
        assert_eq!(e.file, "bug/huge.off");
    }
}
