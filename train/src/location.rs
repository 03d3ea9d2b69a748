//! Where a dataset is read from (`--shards`), as WebDataset takes it: a
//! local folder, an `http://` or `https://` URL, or `pipe:COMMAND`, whose
//! standard output is the file, with `{}` in COMMAND standing for the path
//! inside the shards folder (`pipe:aws s3 cp s3://bucket/out/shards/{} -`).
//! Paths in it (the manifest, the shards, the level meshes of the folder
//! above) are joined onto it. A remote file is streamed, never held whole
//! by this module, and fetched again with backoff when the connection fails
//! (before or midway); a status such as 404 is an error naming the URL.

use rdsr_formats::measure::truth::{load_level_meshes, load_level_meshes_with, LevelMeshes};
use rdsr_formats::shard::ShardError;
use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Tries of one remote file before it counts as unreachable.
pub const ATTEMPTS: u32 = 5;
/// The wait before the second try; it doubles at each further one.
pub const FIRST_BACKOFF: Duration = Duration::from_millis(200);

/// A file or folder of a dataset.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A local path.
    Dir(PathBuf),
    /// An absolute `http(s)://` URL, without a trailing slash.
    Http(String),
    /// `pipe:COMMAND`: `path` (relative to the shards folder, `/`-separated,
    /// empty for the folder itself) replaces `{}` in `command`.
    Pipe { command: String, path: String },
}

/// Why `--shards` is not a location.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LocationError {
    #[error(
        "{0}: a pipe: location needs {{}} where the path inside the shards folder goes \
         (e.g. pipe:curl -sf https://host/out/shards/{{}})"
    )]
    PipeWithoutPath(String),
    #[error("{0}: the URL has no host")]
    NoHost(String),
}

impl Location {
    /// Parses `--shards`: `http(s)://...`, `pipe:...` or a local path.
    pub fn parse(spec: &str) -> Result<Self, LocationError> {
        if let Some(rest) = spec.strip_prefix("pipe:") {
            if !rest.contains("{}") {
                return Err(LocationError::PipeWithoutPath(spec.into()));
            }
            return Ok(Self::Pipe { command: rest.to_string(), path: String::new() });
        }
        let lower = spec.to_ascii_lowercase();
        if lower.starts_with("http://") || lower.starts_with("https://") {
            let host = spec.split("://").nth(1).unwrap_or("").split('/').next().unwrap_or("");
            if host.is_empty() {
                return Err(LocationError::NoHost(spec.into()));
            }
            return Ok(Self::Http(spec.trim_end_matches('/').to_string()));
        }
        Ok(Self::Dir(spec.into()))
    }

    /// [`Location::parse`] of a path argument (clap gives `--shards` as a path).
    pub fn of_path(p: &Path) -> Result<Self, LocationError> {
        match p.to_str() {
            Some(s) => Self::parse(s),
            None => Ok(Self::Dir(p.into())),
        }
    }

    /// Whether it is on this machine's file system.
    pub fn is_local(&self) -> bool {
        matches!(self, Self::Dir(_))
    }

    /// `rel` (a `/`-separated relative path) inside this folder.
    pub fn join(&self, rel: &str) -> Self {
        match self {
            Self::Dir(p) => Self::Dir(p.join(rel)),
            Self::Http(u) => Self::Http(format!("{u}/{}", rel.trim_start_matches('/'))),
            Self::Pipe { command, path } => Self::Pipe {
                command: command.clone(),
                path: if path.is_empty() { rel.to_string() } else { format!("{path}/{rel}") },
            },
        }
    }

    /// The folder this one is in (`.../OUT/shards` -> `.../OUT`).
    pub fn parent(&self) -> Self {
        match self {
            Self::Dir(p) => Self::Dir(match p.parent() {
                Some(q) if !q.as_os_str().is_empty() => q.into(),
                _ => p.join(".."),
            }),
            Self::Http(u) => {
                let origin_end = u.find("://").map(|i| i + 3).unwrap_or(0);
                match u[origin_end..].rfind('/') {
                    Some(i) => Self::Http(u[..origin_end + i].to_string()),
                    None => Self::Http(format!("{u}/..")),
                }
            }
            Self::Pipe { command, path } => {
                let mut parts: Vec<&str> = path.split('/').filter(|s| !s.is_empty()).collect();
                match parts.last() {
                    Some(&last) if last != ".." => {
                        parts.pop();
                    }
                    _ => parts.push(".."),
                }
                Self::Pipe { command: command.clone(), path: parts.join("/") }
            }
        }
    }

    /// How errors name it.
    pub fn name(&self) -> PathBuf {
        PathBuf::from(self.to_string())
    }

    /// The whole file (a manifest, a mesh: small files), after [`Location::read_with`]'s retries.
    pub fn read_all(&self) -> Result<Vec<u8>, ShardError> {
        self.read_with(|r| {
            let mut bytes = Vec::new();
            r.read_to_end(&mut bytes).map_err(|e| ShardError { shard: self.name(), key: None, what: e.to_string() })?;
            Ok(bytes)
        })
    }

    /// Runs `consume` on a stream of the file. For a URL, a failed
    /// connection, a 5xx or 429 status, or a read that fails midway starts
    /// `consume` again on a fresh stream, up to [`ATTEMPTS`] tries with
    /// doubling waits; an error of `consume`'s own (bad content) is final.
    pub fn read_with<T>(
        &self,
        mut consume: impl FnMut(&mut dyn Read) -> Result<T, ShardError>,
    ) -> Result<T, ShardError> {
        let fail = |what: String| ShardError { shard: self.name(), key: None, what };
        match self {
            Self::Dir(p) => {
                let file = std::fs::File::open(p).map_err(|e| fail(e.to_string()))?;
                consume(&mut BufReader::with_capacity(1 << 16, file))
            }
            Self::Pipe { .. } => {
                let command = self.pipe_command();
                let mut pipe = PipeReader::spawn(&command).map_err(fail)?;
                let r = consume(&mut pipe);
                // A command that failed explains the content error it caused.
                match (r, pipe.finish()) {
                    (Ok(v), Ok(())) => Ok(v),
                    (_, Err(e)) => Err(fail(e)),
                    (Err(e), Ok(())) => Err(e),
                }
            }
            Self::Http(url) => {
                let mut last = String::new();
                for attempt in 0..ATTEMPTS {
                    if attempt > 0 {
                        std::thread::sleep(FIRST_BACKOFF * 2u32.pow(attempt - 1));
                    }
                    let body = match get(url) {
                        Ok(b) => b,
                        Err(Get::Final(e)) => return Err(fail(e)),
                        Err(Get::Retry(e)) => {
                            last = e;
                            continue;
                        }
                    };
                    let mut watched = Watched { inner: body, failed: None };
                    match consume(&mut watched) {
                        Ok(v) => return Ok(v),
                        Err(e) => match watched.failed {
                            // The connection broke: the content error is its consequence.
                            Some(io) => last = format!("the connection failed midway: {io}"),
                            None => return Err(e),
                        },
                    }
                }
                Err(fail(format!("unreachable after {ATTEMPTS} tries: {last}")))
            }
        }
    }

    /// The pipe's shell command, `{}` replaced by the quoted path.
    fn pipe_command(&self) -> String {
        match self {
            Self::Pipe { command, path } => {
                let path = if path.is_empty() { "." } else { path.as_str() };
                command.replace("{}", &format!("'{}'", path.replace('\'', r"'\''")))
            }
            _ => unreachable!("only pipes have a command"),
        }
    }
}

impl From<&Path> for Location {
    fn from(p: &Path) -> Self {
        Self::Dir(p.into())
    }
}

impl From<PathBuf> for Location {
    fn from(p: PathBuf) -> Self {
        Self::Dir(p)
    }
}

/// The level meshes of `wanted` (relative path -> SHA-256) under `root`,
/// the shards folder's parent, wherever it is.
pub fn level_meshes(root: &Location, wanted: &BTreeMap<String, String>) -> LevelMeshes {
    match root {
        Location::Dir(p) => load_level_meshes(p, wanted),
        _ => load_level_meshes_with(wanted, |rel| {
            let at = root.join(rel);
            at.read_all().map(|b| (b, at.to_string())).map_err(|e| format!("ground-truth level mesh {e}"))
        }),
    }
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Dir(p) => write!(f, "{}", p.display()),
            Self::Http(u) => write!(f, "{u}"),
            Self::Pipe { .. } => write!(f, "pipe:{}", self.pipe_command()),
        }
    }
}

/// Why a GET gave no body.
enum Get {
    /// Worth another try (no connection, a timeout, 5xx, 429).
    Retry(String),
    /// Not (4xx and the like, a URL that does not parse).
    Final(String),
}

/// One process-wide agent: its connection pool is shared by the reader
/// threads. rustls with ring (no system OpenSSL), the Mozilla roots.
// rustls deprecates ring's provider for lacking post-quantum key exchange;
// aws-lc-rs has it but compiles a large C library into every build, which
// public dataset downloads do not need.
#[allow(deprecated)]
fn agent() -> &'static ureq::Agent {
    static AGENT: OnceLock<ureq::Agent> = OnceLock::new();
    AGENT.get_or_init(|| {
        let tls = ureq::tls::TlsConfig::builder()
            .provider(ureq::tls::TlsProvider::Rustls)
            .unversioned_rustls_crypto_provider(Arc::new(rustls::crypto::ring::default_provider()))
            .build();
        ureq::Agent::config_builder()
            .tls_config(tls)
            .http_status_as_error(false)
            .timeout_connect(Some(Duration::from_secs(10)))
            .timeout_recv_response(Some(Duration::from_secs(30)))
            .user_agent(concat!("rdsr/", env!("CARGO_PKG_VERSION")))
            .build()
            .new_agent()
    })
}

fn get(url: &str) -> Result<Box<dyn Read + Send>, Get> {
    match agent().get(url).call() {
        Ok(resp) => {
            let status = resp.status();
            if status.is_success() {
                Ok(Box::new(resp.into_body().into_reader()))
            } else {
                let what = format!("HTTP {status}");
                if status.is_server_error() || status.as_u16() == 429 {
                    Err(Get::Retry(what))
                } else {
                    Err(Get::Final(what))
                }
            }
        }
        Err(e @ (ureq::Error::BadUri(_) | ureq::Error::Http(_) | ureq::Error::RequireHttpsOnly(_))) => {
            Err(Get::Final(e.to_string()))
        }
        Err(e) => Err(Get::Retry(e.to_string())),
    }
}

/// A body reader that remembers whether the connection failed under it.
struct Watched<R> {
    inner: R,
    failed: Option<String>,
}

impl<R: Read> Read for Watched<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.inner.read(buf).inspect_err(|e| self.failed = Some(e.to_string()))
    }
}

/// The standard output of `sh -c COMMAND`; its exit status and standard
/// error are checked at the end.
struct PipeReader {
    command: String,
    child: Child,
    stdout: ChildStdout,
    stderr: Option<std::thread::JoinHandle<Vec<u8>>>,
}

impl PipeReader {
    fn spawn(command: &str) -> Result<Self, String> {
        let mut child = Command::new("sh")
            .arg("-c")
            .arg(command)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run the pipe command: {e}"))?;
        let stdout = child.stdout.take().expect("piped stdout");
        let mut err = child.stderr.take().expect("piped stderr");
        let stderr = std::thread::spawn(move || {
            let mut b = Vec::new();
            let _ = err.read_to_end(&mut b);
            b
        });
        Ok(Self { command: command.into(), child, stdout, stderr: Some(stderr) })
    }

    /// Waits for the command; an error when it failed, with its last words.
    fn finish(&mut self) -> Result<(), String> {
        let _ = std::io::copy(&mut self.stdout, &mut std::io::sink());
        let status = self.child.wait().map_err(|e| e.to_string())?;
        let stderr = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        if status.success() {
            return Ok(());
        }
        let text = String::from_utf8_lossy(&stderr);
        let tail: Vec<&str> = text.lines().rev().take(3).collect::<Vec<_>>().into_iter().rev().collect();
        Err(format!(
            "`{}` failed ({status}){}",
            self.command,
            if tail.is_empty() { String::new() } else { format!(": {}", tail.join(" / ")) }
        ))
    }
}

impl Read for PipeReader {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.stdout.read(buf)
    }
}

impl Drop for PipeReader {
    fn drop(&mut self) {
        if self.stderr.is_some() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_join_parent() {
        let h = Location::parse("https://host/out/shards/").unwrap();
        assert_eq!(h, Location::Http("https://host/out/shards".into()));
        assert_eq!(h.join("manifest.json").to_string(), "https://host/out/shards/manifest.json");
        assert_eq!(h.parent().join("prep/a/b.obj").to_string(), "https://host/out/prep/a/b.obj");
        assert_eq!(Location::parse("http://host").unwrap().parent().to_string(), "http://host/..");
        assert!(Location::parse("http:///x").is_err());
        let p = Location::parse("pipe:cat /data/out/shards/{}").unwrap();
        assert_eq!(p.join("train/a.tar").to_string(), "pipe:cat /data/out/shards/'train/a.tar'");
        assert_eq!(p.parent().join("prep/x.obj").to_string(), "pipe:cat /data/out/shards/'../prep/x.obj'");
        assert!(Location::parse("pipe:cat x").is_err());
        let d = Location::parse("out/shards").unwrap();
        assert_eq!(d.parent(), Location::Dir("out".into()));
        assert_eq!(Location::parse("shards").unwrap().parent(), Location::Dir("shards/..".into()));
    }

    #[test]
    fn pipe_reads_the_command_output_and_names_a_failure() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.txt"), b"hello").unwrap();
        let root = Location::parse(&format!("pipe:cat {}/{{}}", dir.path().display())).unwrap();
        assert_eq!(root.join("a.txt").read_all().unwrap(), b"hello");
        let e = root.join("missing.txt").read_all().unwrap_err().to_string();
        assert!(e.contains("missing.txt") && e.contains("failed"), "{e}");
    }
}
