//! Queries on a [`crate::Bvh`], for any kind of primitive: closest hit and any hit along a ray, the
//! primitives a box or sphere overlaps, the nearest primitives to a point, and overlapping pairs
//! between two trees or within one.

mod child_pair;
mod nearest;
mod overlap;
mod ray;
mod stack;
mod top_down;
mod tree_pairs;

pub(crate) use nearest::search_limit;
pub use overlap::OverlapVolume;
pub(crate) use ray::{any_hit_with, closest_hit_with, Traverse};
pub use ray::{ClosestHit, TraversalCounts};
pub(crate) use stack::{Entry, TraversalStack};
