//! # boxwood
//!
//! Bounding volume hierarchies for ray tracing and collision detection.
//!
//! ```
//! use boxwood::{MeshBvh, Ray, TriangleMesh, Vec3};
//! let mesh = TriangleMesh::new(
//!     vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
//!     vec![[0, 1, 2], [1, 3, 2]],
//! )
//! .unwrap();
//! let bvh = MeshBvh::new(&mesh, &Default::default()).unwrap();
//! let hit = bvh.intersect(&Ray::new(Vec3::new(0.75, 0.75, -1.0), Vec3::Z)).unwrap();
//! assert_eq!((hit.t, hit.prim), (1.0, 1));
//! assert!(!bvh.occluded(&Ray::new(Vec3::new(2.0, 2.0, -1.0), Vec3::Z)));
//! ```

pub mod build;
pub mod bvh;
pub mod dynamic;
mod error;
mod float;
pub mod geometry;
pub mod layout;
mod parallel;
mod prefetch;
pub mod query;
pub mod scene;
#[cfg(test)]
mod test_rng;
pub mod wide;

pub use build::{BuildConfig, BuilderKind};
pub use bvh::{Bvh, BvhStats, Node, Problem, SahCost};
pub use error::Error;
pub use geometry::{
    intersect_triangle, is_degenerate, Aabb, Ray, Transform, TriangleHit, TriangleMesh,
    WatertightRay,
};
pub use glam::{self, Affine3A, Vec3};
pub use scene::{AllHits, ClosestPoint, DeformingMeshBvh, Hit, Layout, MeshBvh, UpdatePolicy};
