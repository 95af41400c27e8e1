//! Wide BVHs: the canonical binary tree collapsed into 4- or 8-wide nodes with SoA child boxes, leaves
//! of triangles packed 4 to a block, and SIMD node and triangle tests chosen at run time.
//!
//! - `collapse.rs`: the SAH-aware collapse (largest child opened first, leaves decided with the cost of
//!   their block packing);
//! - `node.rs`, `packet.rs`: the node and the triangle block, and the block's watertight test;
//! - `lanes.rs`, `lanes_x86.rs`: the vector operations, scalar (the reference) and on x86 registers;
//! - `simd.rs`: which path runs ([`SimdPath`], the [`SIMD_ENV`] override);
//! - `traverse.rs`: closest and any hit, written once over the lane types; `stack.rs`: its stack;
//! - `point_tree.rs`, `point.rs`: the closest-point tree (triangles eight to a block with precomputed
//!   normals and barycentric rows, a box and a bounding cylinder per child) and its query (box and
//!   cylinder distances and a triangle filter in SIMD);
//! - `ray_packet.rs`, `packet_traverse.rs`, `packet_leaf.rs`: packets of up to [`PACKET_SIZE`] coherent
//!   rays (their interval bounds, the coherence rule), their traversal, and their leaves' triangles
//!   tested several rays at a time; the hits are the single rays' hits;
//! - `tree.rs`: [`WideBvh`], [`Bvh4`], [`Bvh8`]; `tree_packets.rs`: their many-ray queries, packets where
//!   the rays are coherent.
//!
//! Every path gives the same answers bit for bit: the same IEEE operations in the same order, so hit or
//! miss, `t`, `u`, `v` and the triangle all match the scalar path, whose triangle test is, lane by lane,
//! [`crate::geometry::intersect_triangle_along`].

mod collapse;
mod lanes;
#[cfg(target_arch = "x86_64")]
mod lanes_x86;
mod node;
mod packet;
mod packet_leaf;
mod packet_traverse;
mod point;
mod point_tree;
mod ray_packet;
mod refit;
mod simd;
mod stack;
mod traverse;
mod tree;
mod tree_packets;

pub use node::WideNode;
pub use packet::TriPacket;
pub(crate) use point_tree::PointTree;
pub use ray_packet::PACKET_SIZE;
pub(crate) use refit::RefitBoxes;
pub use simd::{SimdPath, SIMD_ENV};
pub use tree::{Bvh4, Bvh8, WideBvh};
