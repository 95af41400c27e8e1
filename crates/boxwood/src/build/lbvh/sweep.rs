//! The LBVH's tree from its sorted codes in one bottom-up sweep per range, then laid out in place.
//!
//! The radix tree over distinct keys is the Cartesian tree of the prefix lengths between neighbouring
//! keys: a range of keys splits where its neighbours share the shortest prefix, and that position is
//! unique within the range. So a left-to-right sweep with a stack builds it bottom-up: each new
//! primitive is pushed, and while the node below it on the stack shares a longer prefix with it than it
//! shares with its right neighbour, the two merge into their parent. A node is thus finished the
//! moment its parent is known, and its box, count, SAH cost and leaf decision (the same rule, in the same
//! `f64` arithmetic, as [`super::layout`]) come out of the sweep at once: no node array, no per-node
//! range search, no second pass over the boxes, which are read once each, in sorted order.
//!
//! Children are written as adjacent records only once their parent is known to stay interior, so the
//! subtrees the SAH turns into leaves never reach memory. Ranges above [`SWEEP_MAX`] primitives are split
//! at their root (found by binary search on the prefixes, as Karras finds a node's split) and their
//! halves swept in parallel, each into its own part of the record array. The records live in the tree's
//! own storage, a little above where the nodes end up, and a last pass moves them down into the
//! canonical layout: no second array of nodes.
//!
//! The tree is the one [`super::hierarchy`] and [`super::layout`] give (the tests compare them), and it
//! depends on nothing but the sorted codes: not on the ranges, nor on the threads.

use bytemuck::Zeroable;
use glam::Vec4;

use super::{delta, half_area};
use crate::build::BuildConfig;
use crate::prefetch::prefetch_at;
use crate::{parallel, Aabb, Node};

/// Ranges of at most this many primitives are swept by one thread.
const SWEEP_MAX: usize = 1 << 15;
// Split ranges are never leaves: leaves hold at most 255 primitives.
const _: () = assert!(SWEEP_MAX > 255);

/// How many primitives ahead of its work a sweep asks for their boxes.
const PREFETCH_AHEAD: usize = 16;

/// A node of the sweep: finished itself, waiting for its parent.
#[derive(Clone, Copy, Zeroable)]
#[repr(C)]
struct Open {
    /// The node's record as it is written (the two halves of a [`Node`]): its box's lower corner
    /// with the record's `first` in the last lane (as bits), its upper corner with `count`. An interior
    /// record's `first` is where its children were written, right then left, in its range's records.
    lo: Vec4,
    hi: Vec4,
    /// SAH cost of the subtree, unnormalised. Needed only while `count <= max_leaf_size`, when an
    /// ancestor may still turn the subtree into a leaf.
    cost: f64,
    /// First sorted position below it.
    first: u32,
    /// Primitives below it.
    count: u32,
    /// Nodes below it in the final tree.
    descendants: u32,
    /// Edges down to its deepest leaf.
    height: u32,
    /// Prefix length of its first key and the previous one; -1 at the start of the range.
    left_delta: i32,
}

impl Open {
    fn is_leaf(&self) -> bool {
        self.hi.w.to_bits() != 0
    }

    fn bounds(&self) -> Aabb {
        Aabb::new(self.lo.truncate(), self.hi.truncate())
    }

    /// The node, its descendants written at `block_base` onwards.
    fn node(&self, block_base: u32) -> Node {
        let mut node = self.record();
        if !self.is_leaf() {
            // The children were written last of all the subtree's records, so they come first in its block.
            node.first = block_base + self.descendants - 2 - node.first;
        }
        node
    }

    /// The node as a record: an interior node's children stay a position in the records.
    #[inline(always)]
    fn record(&self) -> Node {
        bytemuck::cast([self.lo, self.hi])
    }
}

/// Half area of the box with corners `lo` and `hi` (first three lanes): [`half_area`]'s arithmetic.
#[inline(always)]
fn half_area_of(lo: Vec4, hi: Vec4) -> f64 {
    half_area(&Aabb::new(lo.truncate(), hi.truncate()))
}

/// `lo` and `hi` with their last lanes set to the bits of a record's `first` and `count`.
#[inline(always)]
fn with_fields(lo: Vec4, hi: Vec4, first: u32, count: u32) -> (Vec4, Vec4) {
    (
        lo.truncate().extend(f32::from_bits(first)),
        hi.truncate().extend(f32::from_bits(count)),
    )
}

/// Records copied at a time by one thread.
const COPY_MIN: usize = 1 << 13;

/// `block[k] = records[len - 1 - k]` with [`to_slot`], in parallel halves for long blocks.
fn copy_reversed(block: &mut [Node], records: &[Node], last_pair: u32) {
    if block.len() > COPY_MIN {
        let half = block.len() / 2;
        let (first, second) = block.split_at_mut(half);
        let (rest, last) = records.split_at(records.len() - half);
        parallel::join(
            || copy_reversed(first, last, last_pair),
            || copy_reversed(second, rest, last_pair),
        );
        return;
    }
    for (slot, record) in block.iter_mut().zip(records.iter().rev()) {
        *slot = *record;
        to_slot(slot, last_pair);
    }
}

/// A node above the swept ranges, or a swept range's root.
enum Sub {
    /// The root of the swept range that starts at sorted position `lo`, and how many records it wrote
    /// (from record `2 lo` on).
    Swept {
        root: Open,
        lo: usize,
        written: usize,
    },
    Split {
        bounds: Aabb,
        descendants: u32,
        height: u32,
        halves: Box<[Sub; 2]>,
    },
}

impl Sub {
    fn bounds(&self) -> Aabb {
        match self {
            Sub::Swept { root, .. } => root.bounds(),
            Sub::Split { bounds, .. } => *bounds,
        }
    }

    fn descendants(&self) -> u32 {
        match self {
            Sub::Swept { root, .. } => root.descendants,
            Sub::Split { descendants, .. } => *descendants,
        }
    }

    fn height(&self) -> u32 {
        match self {
            Sub::Swept { root, .. } => root.height,
            Sub::Split { height, .. } => *height,
        }
    }

    /// The node, its descendants written at tree slot `block_base` onwards.
    fn node(&self, block_base: u32) -> Node {
        match self {
            Sub::Swept { root, .. } => root.node(block_base),
            Sub::Split { bounds, .. } => Node::interior(bounds, block_base),
        }
    }

    /// Moves the node's descendants from the records into their depth-first place in `tree` (tree slot
    /// `block_base` onwards): the children pair, then the left subtree, then the right.
    ///
    /// Called on the root's subtree, left to right: every block lands at or below its records (see
    /// [`RECORD_OFFSET`]) and above every record not yet moved, so nothing is overwritten before it
    /// is read.
    fn place(&self, tree: &mut [Node], block_base: u32) {
        match self {
            Sub::Swept { lo, written, .. } => {
                move_records(tree, RECORDS_START + 2 * lo, *written, block_base as usize);
            }
            Sub::Split { halves, .. } => {
                let [l, r] = &**halves;
                let left_base = block_base + 2;
                let right_base = left_base + l.descendants();
                tree[block_base as usize] = l.node(left_base);
                tree[block_base as usize + 1] = r.node(right_base);
                l.place(tree, left_base);
                r.place(tree, right_base);
            }
        }
    }
}

/// Moves the `len` records at tree slot `from` to the block at slot `to <= from`, in reverse (records
/// come in the reverse of the depth-first order, see `Sweep::sweep`), turning the children's record
/// positions into slots.
fn move_records(tree: &mut [Node], from: usize, len: usize, to: usize) {
    debug_assert!(to <= from, "a block moves down");
    // Record position `p` of a children pair becomes slot `to + len - 2 - p` (records come in pairs:
    // none for a range that is one leaf).
    let last_pair = (to + len).saturating_sub(2) as u32;
    if to + len <= from {
        let (below, records) = tree.split_at_mut(from);
        copy_reversed(&mut below[to..to + len], &records[..len], last_pair);
    } else {
        let records = &mut tree[from..from + len];
        records.reverse();
        for record in records.iter_mut() {
            to_slot(record, last_pair);
        }
        tree.copy_within(from..from + len, to);
    }
}

/// Turns an interior record's position of its children into their slot (see [`move_records`]).
#[inline(always)]
fn to_slot(node: &mut Node, last_pair: u32) {
    // Without a branch: leaves and interior nodes alternate unpredictably.
    let slot = last_pair.wrapping_sub(node.first);
    node.first = if node.is_leaf() { node.first } else { slot };
}

struct Sweep<'a> {
    codes: &'a [u64],
    prim_indices: &'a [u32],
    boxes: &'a [Aabb],
    max_leaf_size: u32,
    traversal: f64,
    intersection: f64,
}

/// Tree slots between the root and the records. The descendants of the nodes above the swept ranges
/// (at most 96 levels of them: each has a longer common prefix than its parent, of keys of 64 code bits
/// and 32 position bits) come before the blocks below them, two slots a level; every other node before
/// a range's block covers primitives before the range, which wrote at least as many records. So every
/// block lands at or below its records.
const RECORD_OFFSET: usize = 2 * 96;

/// The first tree slot of the records.
const RECORDS_START: usize = 1 + RECORD_OFFSET;

/// Tree slots [`build_in`] needs for `n >= 1` primitives: the root, the offset and the records (a range
/// of m primitives writes fewer than 2m).
pub(super) fn slots(n: usize) -> usize {
    RECORDS_START + 2 * n - 1
}

/// The LBVH over `codes` (sorted, `prim_indices[k]` the primitive of position `k`, at least one) and
/// the primitives' `boxes`, in the first slots of `tree` ([`slots`] of them, contents irrelevant), which
/// also holds the records on the way. Returns the node count and the depth.
pub(super) fn build_in(
    codes: &[u64],
    prim_indices: &[u32],
    boxes: &[Aabb],
    config: &BuildConfig,
    tree: &mut [Node],
) -> (usize, u32) {
    let n = codes.len();
    let sweep = Sweep {
        codes,
        prim_indices,
        boxes,
        max_leaf_size: config.max_leaf_size,
        traversal: config.sah.traversal as f64,
        intersection: config.sah.intersection as f64,
    };
    // Ranges own disjoint parts of the records. Fresh pages are mapped on first write, and the parts
    // the SAH leaves unused are never touched.
    let root = sweep.range(0, n - 1, &mut tree[RECORDS_START..slots(n)]);
    tree[0] = root.node(1);
    root.place(tree, 1);
    (1 + root.descendants() as usize, root.height())
}

impl Sweep<'_> {
    /// The subtree over sorted positions `lo ..= hi`, its records written into `records` (records `2 lo`
    /// onwards, at least `2 (hi - lo) + 1` of them).
    fn range(&self, lo: usize, hi: usize, records: &mut [Node]) -> Sub {
        if hi - lo < SWEEP_MAX {
            let (root, written) = self.sweep(lo, hi, records);
            return Sub::Swept { root, lo, written };
        }
        let g = split(self.codes, lo, hi);
        let (left_records, right_records) = records.split_at_mut(2 * (g + 1 - lo));
        let (left, right) = parallel::join(
            || self.range(lo, g, left_records),
            || self.range(g + 1, hi, right_records),
        );
        Sub::Split {
            bounds: left.bounds().union(&right.bounds()),
            descendants: 2 + left.descendants() + right.descendants(),
            height: 1 + left.height().max(right.height()),
            halves: Box::new([left, right]),
        }
    }

    /// The subtree over `lo ..= hi` by one sweep from right to left, and how many records it wrote.
    ///
    /// A node's children are written when it is known to stay interior, right child then left, after
    /// all their descendants, the right subtree's before the left's. Read backwards, the records are
    /// therefore in the depth-first order of the layout: the children pair, the left subtree, the
    /// right subtree. Interior records keep the position of their children's pair in the records.
    fn sweep(&self, lo: usize, hi: usize, records: &mut [Node]) -> (Open, usize) {
        // Prefix lengths rise strictly up the stack, and there are at most 96 of them (code and
        // position bits): a fixed array, with no growth to check on every push.
        let mut stack = [Open::zeroed(); 97];
        let mut depth = 0;
        let mut written = 0;
        for i in (lo..=hi).rev() {
            // The boxes are read in sorted order, that is at random: each asked for well ahead, so
            // that the reads overlap the work on the primitives in between.
            if i >= lo + PREFETCH_AHEAD {
                let ahead = self.prim_indices[i - PREFETCH_AHEAD] as usize;
                let at = self.boxes.as_ptr().wrapping_add(ahead);
                prefetch_at(at);
                // Its last byte, which may lie on the next cache line.
                prefetch_at(
                    at.cast::<u8>()
                        .wrapping_add(std::mem::size_of::<Aabb>() - 1),
                );
            }
            let bounds = self.boxes[self.prim_indices[i] as usize];
            let (lo_corner, hi_corner) =
                with_fields(bounds.min.extend(0.0), bounds.max.extend(0.0), i as u32, 1);
            let mut left = Open {
                lo: lo_corner,
                hi: hi_corner,
                cost: self.intersection * half_area(&bounds),
                first: i as u32,
                count: 1,
                descendants: 0,
                height: 0,
                left_delta: if i > lo {
                    delta(self.codes, i, i as i64 - 1)
                } else {
                    -1
                },
            };
            while depth > 0 && stack[depth - 1].left_delta > left.left_delta {
                depth -= 1;
                left = self.merge(&left, &stack[depth], records, &mut written);
            }
            stack[depth] = left;
            depth += 1;
        }
        debug_assert_eq!(depth, 1);
        (stack[0], written)
    }

    /// The parent of neighbours `left` and `right`: a leaf if the SAH says so, else interior with both
    /// written as records.
    ///
    /// The two records are written whatever the SAH chooses (a leaf's, past the kept records, are
    /// overwritten later), so its unpredictable choice only selects the parent's fields.
    #[inline(always)]
    fn merge(&self, left: &Open, right: &Open, records: &mut [Node], written: &mut usize) -> Open {
        let (lo, hi) = (left.lo.min(right.lo), left.hi.max(right.hi));
        let count = left.count + right.count;
        let area = half_area_of(lo, hi);
        let split_cost = self.traversal * area + left.cost + right.cost;
        let leaf_cost = self.intersection * count as f64 * area;
        // Beyond `max_leaf_size` the cost is never read (no ancestor can become a leaf).
        let collapse = (count <= self.max_leaf_size) & (leaf_cost <= split_cost);
        let at = *written;
        records[at] = right.record();
        records[at + 1] = left.record();
        let below = left.descendants + right.descendants;
        // A leaf takes back the records of both subtrees, the last ones written.
        *written = if collapse {
            at - below as usize
        } else {
            at + 2
        };
        let (first_field, count_field) = if collapse {
            (left.first, count)
        } else {
            (at as u32, 0)
        };
        let (lo, hi) = with_fields(lo, hi, first_field, count_field);
        Open {
            lo,
            hi,
            cost: if collapse { leaf_cost } else { split_cost },
            first: left.first,
            count,
            descendants: if collapse { 0 } else { 2 + below },
            height: if collapse {
                0
            } else {
                1 + left.height.max(right.height)
            },
            left_delta: left.left_delta,
        }
    }
}

/// The split of the radix tree's node over `lo ..= hi` (`lo < hi`): the last position whose key shares
/// more than the whole range's common prefix with the key at `lo`.
fn split(codes: &[u64], lo: usize, hi: usize) -> usize {
    let common = delta(codes, lo, hi as i64);
    // delta(lo, ·) does not increase along the range: binary search for its last value above `common`.
    let (mut yes, mut no) = (lo, hi);
    while no - yes > 1 {
        let mid = yes + (no - yes) / 2;
        if delta(codes, lo, mid as i64) > common {
            yes = mid;
        } else {
            no = mid;
        }
    }
    yes
}

#[cfg(test)]
mod tests {
    use super::super::{gather_by, hierarchy, layout};
    use super::*;
    use crate::test_rng::TestRng;
    use crate::Bvh;

    /// [`build_in`] into storage full of junk (which it must not read).
    fn build(codes: &[u64], order: Vec<u32>, boxes: &[Aabb], config: &BuildConfig) -> Bvh {
        let junk = Node {
            min: [f32::NAN; 3],
            first: 12345,
            max: [-1.0; 3],
            count: 0,
        };
        let mut tree = vec![junk; slots(codes.len())];
        let (count, depth) = build_in(codes, &order, boxes, config, &mut tree);
        tree.truncate(count);
        Bvh::from_parts_unchecked(tree, order, depth)
    }

    /// The radix tree of [`hierarchy`] laid out by [`layout`]: the two-pass construction.
    fn two_pass(codes: &[u64], boxes: &[Aabb], order: &[u32], config: &BuildConfig) -> Bvh {
        let sorted_boxes = gather_by(order, |i| boxes[i as usize]);
        let (nodes, depth) = layout(&hierarchy(codes), &sorted_boxes, config);
        Bvh::from_parts_unchecked(nodes, order.to_vec(), depth)
    }

    #[test]
    fn sweep_equals_the_two_pass_construction() {
        let mut rng = TestRng(11);
        for n in [1usize, 2, 3, 9, 100, 5000, 70_000, 140_000] {
            for modulus in [u64::MAX >> 1, 1 << 20, 13, 1] {
                let mut codes: Vec<u64> = (0..n).map(|_| (rng.next_u64() >> 1) % modulus).collect();
                codes.sort_unstable();
                // Boxes of varied sizes, so the SAH collapses some subtrees and keeps others.
                let boxes: Vec<Aabb> = (0..n)
                    .map(|_| {
                        let c = rng.vec3() * 100.0;
                        Aabb::new(c, c + (rng.vec3().abs() * 3.0).powf(4.0))
                    })
                    .collect();
                let order: Vec<u32> = (0..n as u32).rev().collect();
                for (max_leaf_size, traversal) in
                    [(1, 1.0), (4, 1.0), (8, 1.0), (8, 0.3), (8, 3.0), (255, 1.0)]
                {
                    let config = BuildConfig {
                        max_leaf_size,
                        sah: crate::bvh::SahCost {
                            traversal,
                            intersection: 1.0,
                        },
                        ..BuildConfig::new(crate::BuilderKind::Lbvh)
                    };
                    let swept = build(&codes, order.clone(), &boxes, &config);
                    assert!(
                        swept == two_pass(&codes, &boxes, &order, &config),
                        "n {n} modulus {modulus} {config:?}"
                    );
                    swept.validate_with_boxes(&boxes).unwrap();
                }
            }
        }
    }
}
