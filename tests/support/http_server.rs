//! A file server on loopback for the tests of `--shards http://...`: it
//! serves a folder over HTTP/1.1 (one request a connection) and can be told
//! to misbehave, so that the reader's retries and errors are seen against
//! real sockets: cut a body midway, answer 503, or change a file's bytes.
//! Hand-written because the faults are the point: a stock server cannot be
//! made to break a connection after half a body.
#![allow(dead_code)]

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// What to do to one path's next answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// Send the headers with the full length and half the body, then close.
    CutMidway,
    /// Answer 503 Service Unavailable.
    Unavailable,
    /// Send the file with one byte changed (always).
    Corrupt,
}

#[derive(Default)]
struct State {
    /// Path -> (fault, how many more times; `usize::MAX` for always).
    faults: HashMap<String, (Fault, usize)>,
    /// Path -> requests seen.
    hits: HashMap<String, usize>,
}

pub struct FileServer {
    pub base: String,
    state: Arc<Mutex<State>>,
}

impl FileServer {
    /// Serves `root` at `http://127.0.0.1:PORT/` (port chosen by the system).
    pub fn start(root: PathBuf) -> Self {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let base = format!("http://{}", listener.local_addr().unwrap());
        let state = Arc::new(Mutex::new(State::default()));
        let st = state.clone();
        std::thread::spawn(move || {
            for conn in listener.incoming() {
                let Ok(conn) = conn else { continue };
                let (root, st) = (root.clone(), st.clone());
                std::thread::spawn(move || {
                    let _ = answer(conn, &root, &st);
                });
            }
        });
        Self { base, state }
    }

    /// Applies `fault` to the next `times` requests of `path` (relative, `/`-separated).
    pub fn fault(&self, path: &str, fault: Fault, times: usize) {
        self.state.lock().unwrap().faults.insert(format!("/{path}"), (fault, times));
    }

    /// Requests seen for `path`.
    pub fn hits(&self, path: &str) -> usize {
        *self.state.lock().unwrap().hits.get(&format!("/{path}")).unwrap_or(&0)
    }

    /// Requests seen in all.
    pub fn total_hits(&self) -> usize {
        self.state.lock().unwrap().hits.values().sum()
    }
}

fn answer(conn: TcpStream, root: &std::path::Path, st: &Mutex<State>) -> std::io::Result<()> {
    let mut reader = BufReader::new(conn.try_clone()?);
    let mut line = String::new();
    reader.read_line(&mut line)?;
    let path = line.split_whitespace().nth(1).unwrap_or("/").to_string();
    loop {
        let mut h = String::new();
        if reader.read_line(&mut h)? == 0 || h == "\r\n" || h == "\n" {
            break;
        }
    }
    let fault = {
        let mut s = st.lock().unwrap();
        *s.hits.entry(path.clone()).or_insert(0) += 1;
        match s.faults.get_mut(&path) {
            Some((f, n)) if *n > 0 => {
                if *n != usize::MAX {
                    *n -= 1;
                }
                Some(*f)
            }
            _ => None,
        }
    };
    let mut out = conn;
    // Normalise `a/../b` as a server would.
    let mut parts: Vec<&str> = Vec::new();
    for p in path.trim_start_matches('/').split('/') {
        match p {
            ".." => {
                parts.pop();
            }
            "" | "." => {}
            p => parts.push(p),
        }
    }
    let file = root.join(parts.join("/"));
    let send = |out: &mut TcpStream, status: &str, body: &[u8], len: usize| -> std::io::Result<()> {
        write!(out, "HTTP/1.1 {status}\r\nContent-Length: {len}\r\nConnection: close\r\n\r\n")?;
        out.write_all(body)?;
        out.flush()
    };
    if fault == Some(Fault::Unavailable) {
        return send(&mut out, "503 Service Unavailable", b"busy", 4);
    }
    let Ok(mut body) = std::fs::read(&file) else {
        return send(&mut out, "404 Not Found", b"not found", 9);
    };
    match fault {
        Some(Fault::CutMidway) => {
            let len = body.len();
            send(&mut out, "200 OK", &body[..len / 2], len)?;
            out.shutdown(std::net::Shutdown::Both)
        }
        Some(Fault::Corrupt) => {
            let k = body.len() / 2;
            body[k] ^= 0x55;
            send(&mut out, "200 OK", &body, body.len())
        }
        _ => send(&mut out, "200 OK", &body, body.len()),
    }
}
