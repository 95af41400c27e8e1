//! The 32-byte node of the canonical binary BVH.

use bytemuck::{Pod, Zeroable};

use crate::Aabb;

/// One node of a [`crate::Bvh`]: a box, and either two children or a run of primitives.
///
/// `#[repr(C)]` and [`Pod`], with no pointers, so a node array uploads to a GPU as it is (two `vec4`s:
/// `min.xyz, first` and `max.xyz, count`).
///
/// - Interior node (`count == 0`): its children are `first` and `first + 1`, always adjacent.
/// - Leaf (`count > 0`): its primitives are `prim_indices[first .. first + count]` of the BVH.
///
/// ```
/// assert_eq!(std::mem::size_of::<boxwood::Node>(), 32);
/// ```
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Node {
    pub min: [f32; 3],
    pub first: u32,
    pub max: [f32; 3],
    pub count: u32,
}

impl Node {
    pub fn leaf(bounds: &Aabb, first: u32, count: u32) -> Self {
        debug_assert!(count > 0, "a leaf holds at least one primitive");
        Self {
            min: bounds.min.to_array(),
            first,
            max: bounds.max.to_array(),
            count,
        }
    }

    pub fn interior(bounds: &Aabb, first_child: u32) -> Self {
        Self {
            min: bounds.min.to_array(),
            first: first_child,
            max: bounds.max.to_array(),
            count: 0,
        }
    }

    #[inline(always)]
    pub fn is_leaf(&self) -> bool {
        self.count > 0
    }

    pub fn bounds(&self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }
}
