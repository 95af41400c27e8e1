//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};

use boxwood::{TriangleMesh, Vec3};
use boxwood_io::LoadError;

/// A fresh, empty folder under the system temp dir, removed when dropped.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("boxwood-io-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }

    /// Writes `bytes` to `name` in the folder and returns its path.
    pub fn file(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let path = self.0.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    gz.write_all(bytes).unwrap();
    gz.finish().unwrap()
}

/// Loads `path`, expecting an error whose message names the file and contains every `needle`.
pub fn load_err(path: &Path, needles: &[&str]) -> LoadError {
    let e = match boxwood_io::load(path) {
        Ok(m) => panic!(
            "{} loaded ({} triangles) but should fail",
            path.display(),
            m.triangle_count()
        ),
        Err(e) => e,
    };
    let msg = e.to_string();
    let name = path.file_name().unwrap().to_string_lossy();
    assert!(
        msg.contains(&*name),
        "message does not name the file: {msg}"
    );
    for needle in needles {
        assert!(msg.contains(needle), "expected {needle:?} in: {msg}");
    }
    e
}

/// A small mesh with a degenerate triangle and an unreferenced vertex.
pub fn sample_mesh() -> TriangleMesh {
    TriangleMesh::new(
        vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-0.25, 1e-20, 3.5e7),
            Vec3::new(9.0, 9.0, 9.0),
        ],
        vec![[0, 1, 2], [0, 2, 3], [3, 3, 1]],
    )
    .unwrap()
}

/// Where the shared test meshes are, or `None` (and a note) when they are absent.
pub fn shared_meshes() -> Option<PathBuf> {
    let root = std::env::var_os("BOXWOOD_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared").into());
    let dir = root.join("data/meshes");
    if dir.join("manifest.json").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "skipping: {} not found (set BOXWOOD_SHARED)",
            dir.join("manifest.json").display()
        );
        None
    }
}
