//! Boxes, rays, triangles and meshes: the shapes everything else is made of.

mod aabb;
mod mesh;
mod ray;
mod triangle;

pub use aabb::Aabb;
pub use mesh::TriangleMesh;
pub use ray::Ray;
pub use triangle::{
    intersect_triangle, intersect_triangle_along, is_degenerate, TriangleHit, WatertightRay,
};
