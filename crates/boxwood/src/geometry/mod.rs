//! Boxes, rays, triangles and meshes: the shapes everything else is made of.

mod aabb;
mod closest_point_triangle;
mod degenerate;
mod mesh;
mod ray;
mod sphere;
mod transform;
mod triangle;
mod triangle_overlap;

pub use aabb::Aabb;
pub use closest_point_triangle::{closest_point_on_triangle, TriangleFeature, TrianglePoint};
pub use degenerate::is_degenerate;
pub(crate) use degenerate::is_degenerate_a;
pub use mesh::TriangleMesh;
pub use ray::Ray;
pub use sphere::{distance_squared_to_aabb, Sphere};
pub(crate) use transform::{normal_through, ray_through, winding_normal_through};
pub use transform::{Transform, MIN_RELATIVE_VOLUME};
pub use triangle::{intersect_triangle, intersect_triangle_along, TriangleHit, WatertightRay};
pub use triangle_overlap::triangles_intersect;
