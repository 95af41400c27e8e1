//! The node of the dynamic tree: 40 bytes, the fat box inline.

use crate::Aabb;

/// "No node" in every link (parent of the root, end of the free list, second child of a leaf).
pub(crate) const NULL: u32 = u32::MAX;

/// Set on a node whose box grew through [`super::DynamicTree::enlarge_proxy`] since the last rebuild.
pub(crate) const ENLARGED: u16 = 1;
/// Set on a node that sits in the free list.
pub(crate) const FREE: u16 = 2;

/// One slot of the node pool. A leaf has `height == 0`, its proxy index in `child1` and `child2 == NULL`;
/// an interior node has two children. A free node links to the next free one through `parent`.
#[derive(Clone, Copy, Debug)]
#[repr(C)]
pub(crate) struct TreeNode {
    pub aabb: Aabb,
    pub parent: u32,
    pub child1: u32,
    pub child2: u32,
    pub height: u16,
    pub flags: u16,
}

impl TreeNode {
    pub const EMPTY: TreeNode = TreeNode {
        aabb: Aabb::EMPTY,
        parent: NULL,
        child1: NULL,
        child2: NULL,
        height: 0,
        flags: 0,
    };

    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.height == 0
    }
}

/// Half the surface area without the empty-box branch of [`Aabb::half_area`]: tree boxes are never empty.
#[inline]
pub(crate) fn cost(b: &Aabb) -> f32 {
    let e = b.max - b.min;
    e.x * e.y + e.y * e.z + e.z * e.x
}

#[cfg(test)]
mod tests {
    #[test]
    fn node_is_small() {
        assert_eq!(std::mem::size_of::<super::TreeNode>(), 40);
    }
}
