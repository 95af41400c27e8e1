//! LBVH after Karras 2012, "Maximizing parallelism in the construction of BVHs, octrees and k-d trees".
//!
//! 1. 63-bit Morton codes of the centroids ([`super::morton`]), sorted with their primitive indices
//!    ([`super::radix_sort`], stable, so equal codes stay in index order).
//! 2. The radix tree over the sorted keys, Karras's: equal codes are made distinct as he suggests (the
//!    key is the code followed by the sorted position), so a run of equal codes splits in the middle of
//!    its positions instead of degenerating into a chain. Every node gets its box, primitive count and
//!    SAH cost, and a node of at most `max_leaf_size` primitives becomes a leaf when the SAH says that
//!    costs no more than its subtree (so `max_leaf_size: 1` gives one primitive per leaf, Karras's plain
//!    tree). Leaves cover runs of the sorted order; the layout is the canonical one: root at 0, children
//!    after their parent as adjacent pairs, the left subtree before the right.
//!
//! The LBVH itself does step 2 in one bottom-up sweep per range of the sorted order ([`sweep`], ranges
//! in parallel). The two-pass form below serves the builders that make other trees over the same
//! order (PLOC, HLBVH) and the tests: [`hierarchy`] finds every internal node on its own from the
//! common prefixes of its neighbours' keys (parallel over nodes, as on a GPU), and [`layout`] gives
//! every node its summary bottom-up, recursing over the tree with the two halves of large subtrees in
//! parallel (the internal nodes below a node lie in its own index range, so the halves write disjoint
//! slices, with no atomic visit counters, which a GPU version would use instead, for the same result),
//! then writes the canonical layout the same way.
//!
//! Nothing depends on scheduling, so the tree is the same for any thread count. `bins` and `max_depth`
//! are ignored: the depth is bounded by the key length (63 code bits plus 32 index bits).

mod sweep;

use bytemuck::Zeroable;
use glam::Vec3;

use super::morton;
use super::radix_sort;
use super::{check_primitives, BuildConfig};
use crate::{parallel, Aabb, Bvh, Error, Node};

/// Marks a child reference as a leaf (a sorted position) rather than an internal node.
pub(super) const LEAF: u32 = 1 << 31;

/// An internal node of the radix tree: its two children, each an internal node index or `LEAF | position`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Inner {
    pub children: [u32; 2],
}

pub(crate) fn build(boxes: &[Aabb], centroids: &[Vec3], config: &BuildConfig) -> Bvh {
    let mut bvh = Bvh::default();
    let bounds = morton::centroid_bounds(centroids);
    build_in_place(&mut bvh, boxes, |i| centroids[i], &bounds, config, true);
    bvh
}

/// Rebuilds `bvh` over `boxes` (a checked config, fewer than 2^31 boxes), the boxes' centres as
/// centroids, in the tree's own storage (cut to the tree afterwards with `shrink`). Checks the boxes
/// first and leaves the tree as it was when one is empty or not finite.
pub(crate) fn rebuild(
    bvh: &mut Bvh,
    boxes: &[Aabb],
    config: &BuildConfig,
    shrink: bool,
) -> Result<(), Error> {
    // The centroid bounds and the check in one parallel pass; the slow search for the culprit only
    // when there is one.
    let per_chunk = parallel::map_chunks(boxes, 1 << 15, |chunk| {
        let mut bounds = Aabb::EMPTY;
        let mut valid = true;
        for b in chunk {
            let c = b.centroid();
            // A finite centre needs finite corners (an infinite one makes it infinite or NaN), and
            // NaN fails the comparison: the test of `check_primitives`, without branches.
            valid &= b.min.cmple(b.max).all() & c.is_finite();
            bounds.grow(c);
        }
        (bounds, valid)
    });
    if per_chunk.iter().any(|&(_, valid)| !valid) {
        return check_primitives(boxes, |i| boxes[i].centroid());
    }
    let bounds = per_chunk.iter().fold(Aabb::EMPTY, |a, (b, _)| a.union(b));
    build_in_place(bvh, boxes, |i| boxes[i].centroid(), &bounds, config, shrink);
    Ok(())
}

/// The LBVH over valid `boxes` with centroids `centroid(i)` inside `bounds`, in `bvh`'s storage.
///
/// The storage holds, one after the other: the tree's slots (the sweep's, see [`sweep::slots`]), and
/// the Morton codes. The radix sort's scratch arrays are the first of the tree's slots, free until the
/// sweep writes its records; the sorted order is the tree's own.
fn build_in_place(
    bvh: &mut Bvh,
    boxes: &[Aabb],
    centroid: impl Fn(usize) -> Vec3 + Sync,
    bounds: &Aabb,
    config: &BuildConfig,
    shrink: bool,
) {
    let n = boxes.len();
    if n == 0 {
        *bvh = Bvh::default();
        return;
    }
    // Slots are 32 bytes, 32-byte aligned: four codes (or eight indices) a slot.
    let tree_slots = sweep::slots(n);
    let code_slots = n.div_ceil(4);
    bvh.write_in_place(tree_slots + code_slots, n, shrink, |room, prim_indices| {
        let (tree, code_room) = room.split_at_mut(tree_slots);
        let codes = &mut bytemuck::cast_slice_mut::<Node, u64>(code_room)[..n];
        let varying = morton::morton63_into(codes, centroid, bounds);
        let (tmp_code_room, tmp_index_room) = tree.split_at_mut(n.div_ceil(4));
        radix_sort::sort_into(
            codes,
            varying,
            prim_indices,
            &mut bytemuck::cast_slice_mut::<Node, u64>(tmp_code_room)[..n],
            &mut bytemuck::cast_slice_mut::<Node, u32>(tmp_index_room)[..n],
        );
        sweep::build_in(codes, prim_indices, boxes, config, tree)
    });
}

/// The 63-bit Morton codes of the centroids in increasing order, and the primitive of each (ties in
/// index order).
pub(super) fn morton_order(centroids: &[Vec3]) -> (Vec<u64>, Vec<u32>) {
    morton_order_within(centroids, &morton::centroid_bounds(centroids))
}

/// [`morton_order`] with the codes quantised over `bounds` (finite, containing the centroids).
pub(super) fn morton_order_within(centroids: &[Vec3], bounds: &Aabb) -> (Vec<u64>, Vec<u32>) {
    let mut codes = morton::morton63(centroids, bounds);
    let prim_indices = radix_sort::sort(&mut codes);
    (codes, prim_indices)
}

/// `f(i)` for every `i` of `indices`, in order: a random gather, in parallel for long inputs.
pub(super) fn gather_by<T: Send>(indices: &[u32], f: impl Fn(u32) -> T + Sync) -> Vec<T> {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        indices
            .par_iter()
            .with_min_len(1 << 14)
            .map(|&i| f(i))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        indices.iter().map(|&i| f(i)).collect()
    }
}

/// Length of the common prefix of the keys at sorted positions `i` and `j` (code bits, then position
/// bits), or -1 when `j` is outside the array.
#[inline(always)]
fn delta(codes: &[u64], i: usize, j: i64) -> i32 {
    if j < 0 || j as usize >= codes.len() {
        return -1;
    }
    let j = j as usize;
    let (a, b) = (codes[i], codes[j]);
    if a == b {
        64 + ((i as u32) ^ (j as u32)).leading_zeros() as i32
    } else {
        (a ^ b).leading_zeros() as i32
    }
}

/// The `n - 1` internal nodes of the radix tree over `n >= 1` sorted codes; node 0 is the root.
pub(crate) fn hierarchy(codes: &[u64]) -> Vec<Inner> {
    let internal = codes.len().saturating_sub(1);
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        (0..internal)
            .into_par_iter()
            .with_min_len(1 << 12)
            .map(|i| internal_node(codes, i))
            .collect()
    }
    #[cfg(not(feature = "parallel"))]
    {
        (0..internal).map(|i| internal_node(codes, i)).collect()
    }
}

/// Karras's Figure 4: the range and split of internal node `i`, from prefix lengths alone.
fn internal_node(codes: &[u64], i: usize) -> Inner {
    let ii = i as i64;
    // The range grows towards the neighbour sharing the longer prefix (never a tie: keys are distinct).
    let d: i64 = if delta(codes, i, ii + 1) > delta(codes, i, ii - 1) {
        1
    } else {
        -1
    };
    let delta_min = delta(codes, i, ii - d);
    // Upper bound on the range length, then its exact length by binary search.
    let mut l_max: i64 = 2;
    while delta(codes, i, ii + l_max * d) > delta_min {
        l_max *= 2;
    }
    let mut l = 0;
    let mut t = l_max / 2;
    while t >= 1 {
        if delta(codes, i, ii + (l + t) * d) > delta_min {
            l += t;
        }
        t /= 2;
    }
    let j = ii + l * d;
    // The split: the last position sharing more than the range's common prefix with `i`.
    let delta_node = delta(codes, i, j);
    let mut s = 0;
    let mut div = 2;
    loop {
        let t = (l + div - 1) / div;
        if delta(codes, i, ii + (s + t) * d) > delta_node {
            s += t;
        }
        if t <= 1 {
            break;
        }
        div *= 2;
    }
    let gamma = ii + s * d + d.min(0);
    let (lo, hi) = (ii.min(j), ii.max(j));
    let left = if lo == gamma {
        LEAF | gamma as u32
    } else {
        gamma as u32
    };
    let right = if hi == gamma + 1 {
        LEAF | (gamma + 1) as u32
    } else {
        (gamma + 1) as u32
    };
    Inner {
        children: [left, right],
    }
}

/// Subtrees over fewer primitives than this are summarised and laid out by one thread.
const PARALLEL_MIN: usize = 4096;

/// What the bottom-up pass knows of a node. `Zeroable`, so the array of them comes from zeroed pages
/// the kernel maps lazily: filling a fresh array first would double its page faults, a cost that
/// rivals the whole pass.
#[derive(Clone, Copy, Zeroable)]
pub(super) struct Summary {
    min: Vec3,
    max: Vec3,
    /// First sorted position (the first of the subtree's positions where they are a range, as in the
    /// radix tree) and number of primitives below.
    first: u32,
    pub count: u32,
    /// Nodes of the subtree once collapsed subtrees are leaves.
    pub nodes: u32,
    /// SAH cost of the subtree, unnormalised (half areas, not divided by the root's).
    cost: f64,
    /// The subtree becomes one leaf.
    pub collapse: bool,
}

impl Summary {
    pub fn bounds(&self) -> Aabb {
        Aabb::new(self.min, self.max)
    }

    /// The single primitive at sorted position `pos`.
    pub fn leaf(bounds: &Aabb, pos: u32, config: &BuildConfig) -> Summary {
        Summary {
            min: bounds.min,
            max: bounds.max,
            first: pos,
            count: 1,
            nodes: 1,
            cost: config.sah.intersection as f64 * half_area(bounds),
            collapse: true,
        }
    }

    /// The parent of `left` and `right`: one leaf over both if it holds at most `max_leaf_size`
    /// primitives and the SAH says that costs no more than the subtree.
    pub fn parent(left: &Summary, right: &Summary, config: &BuildConfig) -> Summary {
        let (c_t, c_i) = (config.sah.traversal as f64, config.sah.intersection as f64);
        let bounds = left.bounds().union(&right.bounds());
        let count = left.count + right.count;
        let area = half_area(&bounds);
        let split_cost = c_t * area + left.cost + right.cost;
        let leaf_cost = c_i * count as f64 * area;
        let collapse = count <= config.max_leaf_size && leaf_cost <= split_cost;
        Summary {
            min: bounds.min,
            max: bounds.max,
            first: left.first,
            count,
            nodes: if collapse {
                1
            } else {
                1 + left.nodes + right.nodes
            },
            cost: if collapse { leaf_cost } else { split_cost },
            collapse,
        }
    }
}

/// Half surface area in `f64`, which neither overflows nor turns `inf * 0` into NaN for finite boxes.
fn half_area(b: &Aabb) -> f64 {
    let e = b.max.as_dvec3() - b.min.as_dvec3();
    e.x * e.y + e.y * e.z + e.z * e.x
}

struct Context<'a> {
    inner: &'a [Inner],
    sorted_boxes: &'a [Aabb],
    config: &'a BuildConfig,
}

impl Context<'_> {
    fn leaf(&self, pos: u32) -> Summary {
        Summary::leaf(&self.sorted_boxes[pos as usize], pos, self.config)
    }

    /// Summarises internal node `k`, which covers sorted positions `lo ..= hi`, and its descendants.
    ///
    /// The internal nodes below a node over `lo ..= hi` all have indices in `lo ..= hi` (Karras numbers a
    /// node by one end of its range), so the two children's subtrees write the disjoint slices
    /// `lo ..= split` and `split + 1 ..= hi` of `out` (which starts at index `base`), and can run on two
    /// threads without atomics. The result does not depend on which runs first.
    fn summarize(&self, k: u32, lo: usize, hi: usize, base: usize, out: &mut [Summary]) -> Summary {
        let [l, r] = self.inner[k as usize].children;
        let split = (l & !LEAF) as usize;
        let (left_out, right_out) = out.split_at_mut(split + 1 - base);
        let mut left = || {
            if l & LEAF != 0 {
                self.leaf(l & !LEAF)
            } else {
                self.summarize(l, lo, split, base, left_out)
            }
        };
        let mut right = || {
            if r & LEAF != 0 {
                self.leaf(r & !LEAF)
            } else {
                self.summarize(r, split + 1, hi, split + 1, right_out)
            }
        };
        let (ls, rs) = if hi - lo >= PARALLEL_MIN {
            parallel::join(left, right)
        } else {
            (left(), right())
        };
        let s = Summary::parent(&ls, &rs, self.config);
        out[k as usize - base] = s;
        s
    }

    /// The node for child reference `c`, its descendants written depth-first into `slots` (global index
    /// `slot_base` onwards: the children pair, then the left subtree, then the right), and its depth.
    fn place(
        &self,
        summary: &[Summary],
        c: u32,
        slots: &mut [Node],
        slot_base: u32,
    ) -> (Node, u32) {
        if c & LEAF != 0 {
            let pos = c & !LEAF;
            return (Node::leaf(&self.sorted_boxes[pos as usize], pos, 1), 0);
        }
        let s = &summary[c as usize];
        if s.collapse {
            return (Node::leaf(&s.bounds(), s.first, s.count), 0);
        }
        let [l, r] = self.inner[c as usize].children;
        let nodes_of = |c: u32| {
            if c & LEAF != 0 {
                1
            } else {
                summary[c as usize].nodes
            }
        };
        let left_descendants = nodes_of(l) - 1;
        let (pair, descendants) = slots.split_at_mut(2);
        let (left_slots, right_slots) = descendants.split_at_mut(left_descendants as usize);
        let mut left = || self.place(summary, l, left_slots, slot_base + 2);
        let mut right = || self.place(summary, r, right_slots, slot_base + 2 + left_descendants);
        let ((ln, ld), (rn, rd)) = if s.count as usize >= PARALLEL_MIN {
            parallel::join(left, right)
        } else {
            (left(), right())
        };
        pair[0] = ln;
        pair[1] = rn;
        (Node::interior(&s.bounds(), slot_base), 1 + ld.max(rd))
    }
}

/// The canonical node array (depth-first, sibling pairs adjacent, children after parents) and its depth.
///
/// `inner` may be any binary tree over the sorted positions in Karras's numbering (see
/// [`super::relabel`]), not only a radix tree: the layout needs only that numbering.
pub(super) fn layout(
    inner: &[Inner],
    sorted_boxes: &[Aabb],
    config: &BuildConfig,
) -> (Vec<Node>, u32) {
    let ctx = Context {
        inner,
        sorted_boxes,
        config,
    };
    if inner.is_empty() {
        return (vec![Node::leaf(&sorted_boxes[0], 0, 1)], 0);
    }
    let mut summary = bytemuck::zeroed_vec::<Summary>(inner.len());
    let root = ctx.summarize(0, 0, sorted_boxes.len() - 1, 0, &mut summary);
    let mut nodes = bytemuck::zeroed_vec::<Node>(root.nodes as usize);
    let (root_slot, descendants) = nodes.split_at_mut(1);
    let (root_node, depth) = ctx.place(&summary, 0, descendants, 1);
    root_slot[0] = root_node;
    (nodes, depth)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The obvious recursive construction: split each range after the last key sharing more than the
    /// range's common prefix with its first key; the internal node over a range split at `g` has its
    /// children numbered `g` and `g + 1`, as in Karras's numbering.
    fn reference(codes: &[u64]) -> Vec<Inner> {
        fn go(codes: &[u64], first: usize, last: usize, id: usize, out: &mut [Option<Inner>]) {
            let common = delta(codes, first, last as i64);
            let mut g = first;
            while g + 1 < last && delta(codes, first, g as i64 + 1) > common {
                g += 1;
            }
            let child = |lo: usize, hi: usize, at: usize| {
                if lo == hi {
                    LEAF | at as u32
                } else {
                    at as u32
                }
            };
            assert!(out[id].is_none(), "node {id} twice");
            out[id] = Some(Inner {
                children: [child(first, g, g), child(g + 1, last, g + 1)],
            });
            if g > first {
                go(codes, first, g, g, out);
            }
            if last > g + 1 {
                go(codes, g + 1, last, g + 1, out);
            }
        }
        let mut out = vec![None; codes.len() - 1];
        if codes.len() > 1 {
            go(codes, 0, codes.len() - 1, 0, &mut out);
        }
        out.into_iter().map(Option::unwrap).collect()
    }

    fn splitmix(state: &mut u64) -> u64 {
        *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    #[test]
    fn karras_matches_the_recursive_reference() {
        let mut s = 3;
        for n in [1usize, 2, 3, 4, 5, 17, 100, 1000, 5000] {
            for modulus in [u64::MAX >> 1, 1 << 20, 13, 2, 1] {
                let mut codes: Vec<u64> =
                    (0..n).map(|_| (splitmix(&mut s) >> 1) % modulus).collect();
                codes.sort_unstable();
                assert_eq!(
                    hierarchy(&codes),
                    reference(&codes),
                    "n {n} modulus {modulus}"
                );
            }
        }
    }
}
