//! Acceleration structures over whole scenes: the triangle-mesh accelerator.

mod batch;
mod mesh_bvh;

pub use mesh_bvh::{Hit, MeshBvh};
