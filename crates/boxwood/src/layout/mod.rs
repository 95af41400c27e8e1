//! Layouts converted from the canonical [`crate::Bvh`] for faster traversal. Each owns its data.

mod soa2;

pub use soa2::Soa2;
