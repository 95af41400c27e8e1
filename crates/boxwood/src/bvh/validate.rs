//! Structural checks of a [`Bvh`], reporting every problem rather than the first.

use std::fmt;

use super::Bvh;
use crate::Aabb;

/// Something wrong with a BVH, as [`Bvh::validate`] finds it.
#[derive(Clone, Debug, PartialEq)]
pub enum Problem {
    /// Nodes without primitives, or primitives without nodes.
    EmptyMismatch { nodes: usize, primitives: usize },
    /// An interior node points past the node array, or back to the root.
    ChildOutOfRange { node: u32, first_child: u32 },
    /// A node is reached twice (a cycle, or two parents).
    NodeReachedTwice { node: u32 },
    /// Some nodes are never reached from the root.
    UnreachableNodes { count: usize },
    /// A leaf's primitive range runs past `prim_indices`.
    LeafRangeOutOfRange { node: u32, first: u32, count: u32 },
    /// Two leaves share a primitive slot.
    LeafRangesOverlap { node: u32 },
    /// Some primitive slots belong to no leaf.
    SlotsUncovered { count: usize },
    /// A child's box is not inside its parent's.
    ChildOutsideParent { parent: u32, child: u32 },
    /// A primitive's box is not inside the box of its leaf.
    PrimitiveOutsideLeaf { node: u32, primitive: u32 },
    /// `prim_indices` names a primitive past the count.
    PrimitiveOutOfRange { primitive: u32 },
    /// A primitive appears in more than one leaf slot.
    PrimitiveDuplicated { primitive: u32 },
    /// A primitive appears in no leaf.
    PrimitiveMissing { primitive: u32 },
    /// The number of boxes given to [`Bvh::validate_with_boxes`] differs from the primitive count.
    BoxCountMismatch { boxes: usize, primitives: usize },
    /// A node box has a NaN bound or `min > max`.
    InvalidBox { node: u32 },
    /// More problems were found than are listed.
    More { count: usize },
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Problem::EmptyMismatch { nodes, primitives } => {
                write!(f, "{nodes} nodes but {primitives} primitives")
            }
            Problem::ChildOutOfRange { node, first_child } => {
                write!(
                    f,
                    "node {node} has children {first_child}.. (the root or past the node array)"
                )
            }
            Problem::NodeReachedTwice { node } => write!(f, "node {node} is reached twice"),
            Problem::UnreachableNodes { count } => write!(f, "{count} nodes are unreachable"),
            Problem::LeafRangeOutOfRange { node, first, count } => write!(
                f,
                "leaf {node} covers primitives {first}..{} past the index array",
                *first as u64 + *count as u64
            ),
            Problem::LeafRangesOverlap { node } => {
                write!(f, "leaf {node} shares primitive slots with another leaf")
            }
            Problem::SlotsUncovered { count } => {
                write!(f, "{count} primitive slots are in no leaf")
            }
            Problem::ChildOutsideParent { parent, child } => {
                write!(f, "child {child} is not inside its parent {parent}")
            }
            Problem::PrimitiveOutsideLeaf { node, primitive } => {
                write!(f, "primitive {primitive} is not inside its leaf {node}")
            }
            Problem::PrimitiveOutOfRange { primitive } => {
                write!(f, "primitive index {primitive} is out of range")
            }
            Problem::PrimitiveDuplicated { primitive } => {
                write!(f, "primitive {primitive} is in more than one leaf slot")
            }
            Problem::PrimitiveMissing { primitive } => {
                write!(f, "primitive {primitive} is in no leaf")
            }
            Problem::BoxCountMismatch { boxes, primitives } => {
                write!(f, "{boxes} boxes given for {primitives} primitives")
            }
            Problem::InvalidBox { node } => write!(f, "node {node} has an invalid box"),
            Problem::More { count } => write!(f, "... and {count} more problems"),
        }
    }
}

/// Collects problems, keeping the first few and counting the rest.
struct Report {
    problems: Vec<Problem>,
    dropped: usize,
}

impl Report {
    const KEEP: usize = 32;

    fn push(&mut self, p: Problem) {
        if self.problems.len() < Self::KEEP {
            self.problems.push(p);
        } else {
            self.dropped += 1;
        }
    }

    fn finish(mut self) -> Result<(), Vec<Problem>> {
        if self.dropped > 0 {
            self.problems.push(Problem::More {
                count: self.dropped,
            });
        }
        if self.problems.is_empty() {
            Ok(())
        } else {
            Err(self.problems)
        }
    }
}

impl Bvh {
    /// Checks the structure: every node reached exactly once from the root (no cycles, no sharing), child
    /// and leaf ranges in bounds, child boxes inside their parents, and every primitive in exactly one
    /// leaf slot.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let boxes: Vec<Aabb> = (0..100)
    ///     .map(|i| Aabb::from_point(Vec3::splat(i as f32)))
    ///     .collect();
    /// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    /// assert_eq!(bvh.validate_with_boxes(&boxes), Ok(()));
    /// ```
    pub fn validate(&self) -> Result<(), Vec<Problem>> {
        self.check(None)
    }

    /// [`Bvh::validate`], and also that every primitive's box lies inside its leaf's box.
    pub fn validate_with_boxes(&self, boxes: &[Aabb]) -> Result<(), Vec<Problem>> {
        self.check(Some(boxes))
    }

    fn check(&self, boxes: Option<&[Aabb]>) -> Result<(), Vec<Problem>> {
        let mut report = Report {
            problems: Vec::new(),
            dropped: 0,
        };
        let (nodes, prims) = (self.nodes(), &self.prim_indices);
        if let Some(b) = boxes {
            if b.len() != prims.len() {
                report.push(Problem::BoxCountMismatch {
                    boxes: b.len(),
                    primitives: prims.len(),
                });
                return report.finish();
            }
        }
        if nodes.is_empty() || prims.is_empty() {
            if nodes.len() + prims.len() > 0 {
                report.push(Problem::EmptyMismatch {
                    nodes: nodes.len(),
                    primitives: prims.len(),
                });
            }
            return report.finish();
        }
        let mut node_seen = vec![false; nodes.len()];
        let mut slot_seen = vec![false; prims.len()];
        let mut stack = vec![0u32];
        node_seen[0] = true;
        let mut reached = 1usize;
        while let Some(index) = stack.pop() {
            let node = &nodes[index as usize];
            let bounds = node.bounds();
            if bounds.is_empty() {
                report.push(Problem::InvalidBox { node: index });
            }
            if node.is_leaf() {
                let end = node.first as u64 + node.count as u64;
                if end > prims.len() as u64 {
                    report.push(Problem::LeafRangeOutOfRange {
                        node: index,
                        first: node.first,
                        count: node.count,
                    });
                    continue;
                }
                for slot in node.first as usize..end as usize {
                    if slot_seen[slot] {
                        report.push(Problem::LeafRangesOverlap { node: index });
                        break;
                    }
                    slot_seen[slot] = true;
                    let primitive = prims[slot];
                    if let Some(b) = boxes.and_then(|b| b.get(primitive as usize)) {
                        if !bounds.contains_aabb(b) {
                            report.push(Problem::PrimitiveOutsideLeaf {
                                node: index,
                                primitive,
                            });
                        }
                    }
                }
                continue;
            }
            let first = node.first;
            if first == 0 || first as u64 + 1 >= nodes.len() as u64 {
                report.push(Problem::ChildOutOfRange {
                    node: index,
                    first_child: first,
                });
                continue;
            }
            for child in [first, first + 1] {
                if node_seen[child as usize] {
                    report.push(Problem::NodeReachedTwice { node: child });
                    continue;
                }
                node_seen[child as usize] = true;
                reached += 1;
                if !bounds.contains_aabb(&nodes[child as usize].bounds()) {
                    report.push(Problem::ChildOutsideParent {
                        parent: index,
                        child,
                    });
                }
                stack.push(child);
            }
        }
        if reached < nodes.len() {
            report.push(Problem::UnreachableNodes {
                count: nodes.len() - reached,
            });
        }
        // Each primitive exactly once over all slots (slots themselves are unique, checked above).
        let mut count = vec![0u8; prims.len()];
        for &p in prims {
            match count.get_mut(p as usize) {
                None => report.push(Problem::PrimitiveOutOfRange { primitive: p }),
                Some(c) => {
                    *c = c.saturating_add(1);
                    if *c == 2 {
                        report.push(Problem::PrimitiveDuplicated { primitive: p });
                    }
                }
            }
        }
        for (p, &c) in count.iter().enumerate() {
            if c == 0 {
                report.push(Problem::PrimitiveMissing {
                    primitive: p as u32,
                });
            }
        }
        let uncovered = slot_seen.iter().filter(|s| !**s).count();
        if uncovered > 0 {
            report.push(Problem::SlotsUncovered { count: uncovered });
        }
        report.finish()
    }
}
