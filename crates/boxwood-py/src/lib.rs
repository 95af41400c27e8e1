//! The `boxwood._boxwood` extension module behind the Python package `boxwood` (see `docs/PYTHON.md`).
//!
//! One file per Python class or concern: `mesh.rs` (`Mesh`, `load`), `mesh_bvh.rs` (`MeshBVH`: build,
//! stats, bytes, pickling, and the method table), `rays.rs` (ray queries and their result classes), `ray_arrays.rs` (their
//! rays, read in place),
//! `contains.rs` (inside tests), `proximity.rs` (closest points, signed distance), `overlap.rs` (boxes,
//! spheres, triangle pairs), `broad_phase.rs` (`BroadPhase`), `scene.rs` (`Scene`); `arrays.rs` reads numpy input, `threads.rs` runs work without the GIL
//! on a pool of the requested size, `errors.rs` maps Rust errors to Python exceptions.

mod arrays;
mod broad_phase;
mod contains;
mod errors;
mod mesh;
mod mesh_bvh;
mod overlap;
mod proximity;
mod ray_arrays;
mod rays;
mod scene;
mod threads;

use pyo3::prelude::*;

#[pymodule]
fn _boxwood(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<mesh::PyMesh>()?;
    m.add_class::<mesh_bvh::PyMeshBvh>()?;
    m.add_class::<rays::RayHits>()?;
    m.add_class::<rays::AllRayHits>()?;
    m.add_class::<proximity::ClosestPoints>()?;
    m.add_class::<overlap::Overlaps>()?;
    m.add_class::<broad_phase::PyBroadPhase>()?;
    m.add_class::<broad_phase::PairEvents>()?;
    m.add_class::<scene::PyScene>()?;
    m.add_class::<scene::SceneHits>()?;
    m.add_function(wrap_pyfunction!(mesh::load, m)?)?;
    Ok(())
}
