//! # boxwood
//!
//! Bounding volume hierarchies for ray tracing and collision detection.

mod error;
pub mod geometry;

pub use error::Error;
pub use geometry::{intersect_triangle, is_degenerate, Aabb, Ray, TriangleHit, TriangleMesh, WatertightRay};
pub use glam::{self, Vec3};
