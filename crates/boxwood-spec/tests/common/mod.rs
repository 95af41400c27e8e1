//! Test-only helpers: where the shared data lives, and mesh files through `boxwood-io`.

#![allow(dead_code)] // each test binary uses a different subset

use std::path::{Path, PathBuf};

use boxwood::TriangleMesh;

/// The shared data folder: `$BOXWOOD_SHARED`, or `shared/` beside the checkout.
pub fn shared_dir() -> PathBuf {
    std::env::var_os("BOXWOOD_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared")))
}

/// The path of a standard mesh (`bunny`, `crytek_sponza`, ...), or `None` (with a note) when absent.
pub fn shared_mesh(name: &str) -> Option<PathBuf> {
    let path = shared_dir().join(format!("data/meshes/tri/{name}.ply.gz"));
    if path.is_file() {
        Some(path)
    } else {
        eprintln!(
            "skipping: {} not found (set BOXWOOD_SHARED)",
            path.display()
        );
        None
    }
}

/// Loads a shared mesh file with the project's own loader.
pub fn load_ply_gz(path: &Path) -> TriangleMesh {
    boxwood_io::load(path).unwrap_or_else(|e| panic!("{e}"))
}

/// The `.mesh` (ABMESH01) bytes of a mesh.
pub fn mesh_bytes(mesh: &TriangleMesh) -> Vec<u8> {
    let mut bytes = Vec::new();
    boxwood_io::write_abmesh(&mut bytes, mesh).expect("writing to memory");
    bytes
}

/// A mesh from `.mesh` bytes.
pub fn parse_mesh_bytes(bytes: &[u8]) -> TriangleMesh {
    boxwood_io::read_abmesh(bytes, "test bytes").unwrap_or_else(|e| panic!("{e}"))
}
