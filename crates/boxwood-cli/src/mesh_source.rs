//! What a MESH argument names: a file, a mesh of the shared data set by name, or a procedural mesh.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use boxwood::TriangleMesh;

/// A mesh and the short name results are reported under.
pub struct NamedMesh {
    pub name: String,
    pub mesh: TriangleMesh,
    pub load_ms: f64,
}

/// The folder of the shared data: `$BOXWOOD_SHARED`, else `../shared` from the working directory, else
/// `shared/` beside the repository this binary was built in.
pub fn shared_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("BOXWOOD_SHARED") {
        return dir.into();
    }
    let beside_cwd = Path::new("../shared");
    if beside_cwd.is_dir() {
        return beside_cwd.to_path_buf();
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
}

/// The bundled default scene, found next to the sources this binary was built from.
pub fn bundled_spot() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/spot.ply.gz")
}

/// Path of a shared mesh by name (`bunny` → `<shared>/data/meshes/tri/bunny.ply.gz`).
pub fn shared_mesh_path(name: &str) -> PathBuf {
    shared_dir()
        .join("data/meshes/tri")
        .join(format!("{name}.ply.gz"))
}

/// Resolves and loads a MESH argument: an existing file path; `blobs` (the procedural mesh of SPEC §3.2);
/// `spot` (bundled); or the name of a mesh in the shared data.
pub fn load(spec: &str) -> Result<NamedMesh> {
    let start = Instant::now();
    let (name, mesh) = if Path::new(spec).is_file() {
        (stem(spec), boxwood_io::load(spec)?)
    } else if spec == "blobs" {
        (spec.to_string(), boxwood_spec::blobs())
    } else if spec == "spot" {
        (spec.to_string(), boxwood_io::load(bundled_spot())?)
    } else {
        let path = shared_mesh_path(spec);
        if !path.is_file() {
            bail!(
                "no mesh {spec:?}: not a file, not `blobs` or `spot`, and not in {} (set BOXWOOD_SHARED)",
                path.display()
            );
        }
        let mesh =
            boxwood_io::load(&path).with_context(|| format!("loading shared mesh {spec}"))?;
        (spec.to_string(), mesh)
    };
    Ok(NamedMesh {
        name,
        mesh,
        load_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// `path/to/dragon.ply.gz` → `dragon`.
fn stem(path: &str) -> String {
    let file = Path::new(path)
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.to_string());
    file.split('.').next().unwrap_or(&file).to_string()
}
