//! Mesh collections: the Princeton benchmark as its zip or unpacked folder,
//! a folder of category sub-folders, or a folder with `categories.tsv`
//! (`id<TAB>category`, ids are file stems) next to the meshes.

use crate::princeton;
use anyhow::{anyhow, bail, Context, Result};
use rdsr_formats::io::MeshFormat;
use rdsr_formats::summary::Failure;
use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

/// How a collection is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    PrincetonZip,
    PrincetonFolder,
    CategoriesTsv,
    CategoryFolders,
}

/// A collection on disk.
#[derive(Debug, Clone)]
pub struct Collection {
    /// The argument as given (recorded in outputs).
    pub arg: String,
    pub root: PathBuf,
    pub layout: Layout,
}

/// One mesh of a collection.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub object: String,
    pub category: String,
    /// Zip member name or path relative to the root (with `/`).
    pub path: String,
}

/// Lower-case id text: `[a-z0-9-]`, anything else becomes `-` (sample keys
/// use `_` and `.` as separators, so ids must not contain them).
pub fn sanitize(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect()
}

fn is_mesh(name: &str) -> bool {
    MeshFormat::from_name(name).is_some()
}

/// The Princeton id of `<digits>.off` files.
fn princeton_id(name: &str) -> Option<u32> {
    let file = name.rsplit('/').next()?;
    let stem = file.strip_suffix(".off")?;
    if stem.is_empty() || !stem.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    stem.parse().ok()
}

fn rel(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).to_string_lossy().replace('\\', "/")
}

fn files_sorted(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}: cannot list folder", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    v.sort();
    Ok(v)
}

/// Folders that may hold the Princeton `data/off` meshes.
fn princeton_off_dir(root: &Path) -> Option<PathBuf> {
    [root.join("MeshsegBenchmark-1.0/data/off"), root.join("data/off"), root.join("off"), root.to_path_buf()]
        .into_iter()
        .find(|d| {
            let Ok(files) = files_sorted(d) else { return false };
            let meshes: Vec<_> = files.iter().filter(|f| f.is_file() && is_mesh(&f.to_string_lossy())).collect();
            !meshes.is_empty() && meshes.iter().all(|f| princeton_id(&f.to_string_lossy()).is_some())
        })
}

impl Collection {
    /// Recognises the layout of `path` (see the module doc).
    pub fn open(path: &Path) -> Result<Self> {
        let arg = path.to_string_lossy().into_owned();
        if !path.exists() {
            bail!("{arg}: collection not found");
        }
        let layout = if path.is_file() {
            if !arg.to_ascii_lowercase().ends_with(".zip") {
                bail!("{arg}: a collection is a folder or the Princeton benchmark's .zip");
            }
            Layout::PrincetonZip
        } else if path.join("categories.tsv").is_file() {
            Layout::CategoriesTsv
        } else if princeton_off_dir(path).is_some() {
            Layout::PrincetonFolder
        } else {
            Layout::CategoryFolders
        };
        Ok(Self { arg, root: path.to_path_buf(), layout })
    }

    /// Every mesh of the collection, sorted by object id, and the files that
    /// could not become objects (unknown category, duplicate id).
    pub fn members(&self) -> Result<(Vec<Member>, Vec<Failure>)> {
        let mut found: Vec<(String, String, String)> = Vec::new(); // (object, category, path)
        let mut rejected = Vec::new();
        let reject = |rejected: &mut Vec<Failure>, path: &str, why: String| {
            rejected.push(Failure { object: String::new(), source: path.to_string(), error: why })
        };
        match self.layout {
            Layout::PrincetonZip => {
                let zip = self.open_zip()?;
                let names: Vec<String> = zip
                    .file_names()
                    .map(|n| n.map(|n| n.into_owned()))
                    .collect::<Result<_, _>>()
                    .map_err(|e| anyhow!("{}: bad zip directory: {e}", self.arg))?;
                for name in names.iter().map(String::as_str) {
                    if name.ends_with('/') || !is_mesh(name) {
                        continue;
                    }
                    match princeton_id(name).and_then(|id| princeton::category(id).map(|c| (id, c))) {
                        Some((id, c)) => {
                            found.push((princeton::object_id(id).unwrap(), c.to_string(), name.to_string()))
                        }
                        None => {
                            reject(&mut rejected, name, "not a Princeton benchmark mesh (<id>.off, id 1-400)".into())
                        }
                    }
                }
            }
            Layout::PrincetonFolder => {
                let dir = princeton_off_dir(&self.root).expect("layout checked");
                for f in files_sorted(&dir)? {
                    let name = rel(&self.root, &f);
                    if !is_mesh(&name) {
                        continue;
                    }
                    match princeton_id(&name).and_then(|id| princeton::category(id).map(|c| (id, c))) {
                        Some((id, c)) => found.push((princeton::object_id(id).unwrap(), c.to_string(), name)),
                        None => reject(&mut rejected, &name, "Princeton id outside 1-400".into()),
                    }
                }
            }
            Layout::CategoriesTsv => {
                let tsv_path = self.root.join("categories.tsv");
                let text = std::fs::read_to_string(&tsv_path)
                    .with_context(|| format!("{}: cannot read", tsv_path.display()))?;
                let mut table = BTreeMap::new();
                for (i, line) in text.lines().enumerate() {
                    let line = line.trim_end_matches('\r');
                    if line.trim().is_empty() || (i == 0 && line.starts_with("id\t")) {
                        continue;
                    }
                    let (id, cat) = line
                        .split_once('\t')
                        .ok_or_else(|| anyhow!("{}:{}: expected 'id<TAB>category'", tsv_path.display(), i + 1))?;
                    table.insert(id.trim().to_string(), cat.trim().to_string());
                }
                for f in files_sorted(&self.root)? {
                    let name = rel(&self.root, &f);
                    if !f.is_file() || !is_mesh(&name) {
                        continue;
                    }
                    let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
                    match table.get(&stem) {
                        Some(cat) => {
                            found.push((format!("{}-{}", sanitize(cat), sanitize(&stem)), sanitize(cat), name))
                        }
                        None => reject(&mut rejected, &name, format!("'{stem}' is not listed in categories.tsv")),
                    }
                }
            }
            Layout::CategoryFolders => {
                for d in files_sorted(&self.root)? {
                    if !d.is_dir() {
                        let name = rel(&self.root, &d);
                        if is_mesh(&name) {
                            reject(
                                &mut rejected,
                                &name,
                                "mesh outside a category folder (and no categories.tsv)".into(),
                            );
                        }
                        continue;
                    }
                    let cat = sanitize(&d.file_name().unwrap().to_string_lossy());
                    for f in files_sorted(&d)? {
                        let name = rel(&self.root, &f);
                        if f.is_file() && is_mesh(&name) {
                            let stem = f.file_stem().unwrap().to_string_lossy().into_owned();
                            found.push((format!("{cat}-{}", sanitize(&stem)), cat.clone(), name));
                        }
                    }
                }
            }
        }
        found.sort();
        let mut members: Vec<Member> = Vec::with_capacity(found.len());
        for (object, category, path) in found {
            if let Some(prev) = members.iter().find(|m| m.object == object) {
                let why = format!("object id '{object}' is already used by {}", prev.path);
                reject(&mut rejected, &path, why);
                continue;
            }
            members.push(Member { object, category, path });
        }
        if members.is_empty() && rejected.is_empty() {
            bail!("{}: no meshes found (.off, .obj, .ply)", self.arg);
        }
        Ok((members, rejected))
    }

    fn open_zip(&self) -> Result<zip::ZipArchive<std::fs::File>> {
        let f = std::fs::File::open(&self.root).with_context(|| format!("{}: cannot open", self.arg))?;
        zip::ZipArchive::new(f).map_err(|e| anyhow!("{}: not a readable zip: {e}", self.arg))
    }

    /// The bytes of one member (zip entry or file).
    pub fn read(&self, path: &str) -> Result<Vec<u8>> {
        match self.layout {
            Layout::PrincetonZip => {
                let mut zip = self.open_zip()?;
                let mut entry = zip.by_name(path).map_err(|e| anyhow!("{}: {path}: {e}", self.arg))?;
                let mut bytes = Vec::with_capacity(entry.size().min(1 << 28) as usize);
                entry.read_to_end(&mut bytes).map_err(|e| anyhow!("{}: {path}: {e}", self.arg))?;
                Ok(bytes)
            }
            _ => {
                let p = self.root.join(path);
                std::fs::read(&p).with_context(|| format!("{}: cannot read", p.display()))
            }
        }
    }

    /// The file a make rule should depend on for `path` (the zip as a whole).
    pub fn dependency(&self, path: &str) -> PathBuf {
        match self.layout {
            Layout::PrincetonZip => self.root.clone(),
            _ => self.root.join(path),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sanitizes_ids() {
        assert_eq!(sanitize("Four Leg.v2_x"), "four-leg-v2-x");
    }

    #[test]
    fn category_folders_and_duplicates() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(d.path().join("Cat")).unwrap();
        std::fs::create_dir_all(d.path().join("dog")).unwrap();
        for p in ["Cat/a.off", "Cat/a.obj", "dog/b.ply", "dog/notes.txt", "loose.off"] {
            std::fs::write(d.path().join(p), b"x").unwrap();
        }
        let c = Collection::open(d.path()).unwrap();
        assert_eq!(c.layout, Layout::CategoryFolders);
        let (m, r) = c.members().unwrap();
        let ids: Vec<_> = m.iter().map(|m| m.object.as_str()).collect();
        assert_eq!(ids, ["cat-a", "dog-b"]);
        assert_eq!(r.len(), 2, "{r:?}");
        assert!(r.iter().any(|f| f.source == "Cat/a.off" && f.error.contains("already used")));
        assert!(r.iter().any(|f| f.source == "loose.off"));
    }

    #[test]
    fn categories_tsv() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("categories.tsv"), "id\tcategory\n9\tHuman\n30\tCup\n").unwrap();
        for p in ["9.off", "30.off", "31.off"] {
            std::fs::write(d.path().join(p), b"x").unwrap();
        }
        let c = Collection::open(d.path()).unwrap();
        assert_eq!(c.layout, Layout::CategoriesTsv);
        let (m, r) = c.members().unwrap();
        assert_eq!(m.iter().map(|m| m.object.as_str()).collect::<Vec<_>>(), ["cup-30", "human-9"]);
        assert_eq!(r.len(), 1);
    }

    #[test]
    fn princeton_folder() {
        let d = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(d.path().join("data/off")).unwrap();
        for p in ["data/off/381.off", "data/off/9.off"] {
            std::fs::write(d.path().join(p), b"x").unwrap();
        }
        let c = Collection::open(d.path()).unwrap();
        assert_eq!(c.layout, Layout::PrincetonFolder);
        let (m, _) = c.members().unwrap();
        assert_eq!(
            m[0],
            Member { object: "fourleg-0381".into(), category: "fourleg".into(), path: "data/off/381.off".into() }
        );
    }
}
