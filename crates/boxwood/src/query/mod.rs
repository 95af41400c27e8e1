//! Queries on a [`crate::Bvh`]: closest hit and any hit along a ray, for any kind of primitive.

mod ray;
mod stack;

pub use ray::{ClosestHit, PrimitiveIntersector};
