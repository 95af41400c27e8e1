//! Refitting a wide tree in place: new triangle blocks and node boxes after vertices move, the shape
//! kept. Every lane's box is the union of the boxes of the triangles below it, which is the box of the
//! binary node that lane was collapsed from, so the result equals collapsing the refitted binary tree
//! again, at a fraction of the cost. The pass also measures the refitted tree (its SAH cost and the
//! area of its triangles' boxes), and what it leaves behind (the blocks, and the boxes of the degenerate
//! triangles, which are NaN in the blocks) is enough to refit the canonical tree later, only when a
//! query needs it ([`WideBvh::triangle_box`]).
//!
//! Two passes, each in parallel and each in storage order: the blocks (repacked from the mesh, with the
//! triangles' corners asked for ahead, since the triangles lie in tree order, scattered over the mesh),
//! then the nodes bottom-up, the subtrees below the root's children each a task of their own.

use glam::{Vec3, Vec3A};

use super::collapse::{BLOCK_COST, NODE_COST};
use super::node::WideNode;
use super::packet::TriPacket;
use super::tree::WideBvh;
use crate::geometry::is_degenerate_a;
use crate::parallel::join;
use crate::prefetch::{prefetch, prefetch_at};
use crate::scene::TreeCost;
use crate::{Aabb, TriangleMesh};

/// Blocks per parallel task of the block pass (and per partial sum of the triangles' areas, so the
/// sum does not depend on the number of threads).
const BLOCKS_PER_TASK: usize = 1 << 10;

/// Subtrees of fewer nodes are refitted by one task; larger ones split into one task per child.
const MIN_PARALLEL_NODES: usize = 1 << 10;

/// Blocks ahead of the one repacked next whose triangles' corners, twice as far ahead whose triangles'
/// vertex indices, and four times as far ahead which blocks themselves, are asked for.
const PREFETCH_BLOCKS: usize = 8;

/// Nodes ahead of the one the node pass refits next whose leaves' block boxes, and twice as far ahead
/// which nodes themselves, are asked for: in a profile of a one-thread refit of dragon, a third of the
/// pass's samples were on loads of block boxes and a sixth on loads of nodes.
const NODES_AHEAD: usize = 4;

/// What a refit writes besides the tree, kept from frame to frame so that it allocates nothing.
#[derive(Clone, Debug, Default)]
pub(crate) struct RefitBoxes {
    /// The box of each degenerate triangle, at its block lane (`packet * P + lane`): the blocks store
    /// such triangles as NaN. Written only there (the rest stays zero pages, never mapped), and read
    /// only where the current blocks hold NaN, so entries of earlier frames do no harm.
    degenerate: Vec<[f32; 6]>,
    /// The box of each block.
    blocks: Vec<Aabb>,
    /// The triangles' area, one partial sum per task of the block pass.
    areas: Vec<f64>,
}

impl<const W: usize, const P: usize> WideBvh<W, P> {
    /// Follows `mesh` (the triangles this tree was built over, moved; the caller checks the count), and
    /// returns the refitted tree's cost ([`WideBvh::sah_cost`] and its triangles' area).
    pub(crate) fn refit(&mut self, mesh: &TriangleMesh, boxes: &mut RefitBoxes) -> TreeCost {
        let blocks = self.packets.len();
        if boxes.degenerate.len() != blocks * P {
            boxes.degenerate = bytemuck::zeroed_vec(blocks * P);
        }
        if boxes.blocks.len() != blocks {
            // Zeroed pages: the first refit maps them as its tasks write them, in parallel, rather
            // than one thread filling them first (every entry is written before it is read).
            boxes.blocks = bytemuck::zeroed_vec(blocks);
        }
        let repack_all = |((packets, block_boxes), degenerate): RepackTask<'_, P>| {
            repack_run(packets, block_boxes, degenerate, mesh)
        };
        #[cfg(feature = "parallel")]
        {
            use rayon::prelude::*;
            self.packets
                .par_chunks_mut(BLOCKS_PER_TASK)
                .zip(boxes.blocks.par_chunks_mut(BLOCKS_PER_TASK))
                .zip(boxes.degenerate.par_chunks_mut(BLOCKS_PER_TASK * P))
                .map(repack_all)
                .collect_into_vec(&mut boxes.areas);
        }
        #[cfg(not(feature = "parallel"))]
        {
            let tasks = self
                .packets
                .chunks_mut(BLOCKS_PER_TASK)
                .zip(boxes.blocks.chunks_mut(BLOCKS_PER_TASK))
                .zip(boxes.degenerate.chunks_mut(BLOCKS_PER_TASK * P));
            boxes.areas.clear();
            boxes.areas.extend(tasks.map(repack_all));
        }
        let tree = match self.nodes.split_first_mut() {
            Some((root, below)) => {
                let costs = refit_subtree(root, below, 1, &boxes.blocks);
                costs.below + costs.node + root_cost(root)
            }
            None => 0.0,
        };
        TreeCost {
            tree,
            triangles: boxes.areas.iter().sum(),
        }
    }

    /// The SAH cost of the tree, unnormalised (in half areas), with the weights the collapse chooses its
    /// leaves by: a node test per interior node (the root included), a block test per block of each
    /// leaf, each weighted by the area of the box that leads to it. What a refit returns for the same
    /// boxes, bit for bit (summed in the same order).
    pub(crate) fn sah_cost(&self) -> f64 {
        match self.nodes.split_first() {
            Some((root, below)) => subtree_cost(root, below, 1) + node_cost(root) + root_cost(root),
            None => 0.0,
        }
    }

    /// The box of the triangle at `lane` (`packet * P + lane`) as of the last refit that wrote
    /// `boxes` (or as built, when `boxes` is the refit's first): from its corners in the blocks, or,
    /// for a degenerate triangle (NaN there), from `boxes`. Exactly the box of its corners in the mesh.
    pub(crate) fn triangle_box(&self, boxes: &RefitBoxes, lane: u32) -> Aabb {
        let lane = lane as usize;
        let corners = self.packets[lane / P].corners_of(lane % P);
        if corners[0].x.is_nan() {
            let [x0, y0, z0, x1, y1, z1] = boxes.degenerate[lane];
            Aabb::new(Vec3::new(x0, y0, z0), Vec3::new(x1, y1, z1))
        } else {
            Aabb::from_points(corners)
        }
    }
}

/// The cost of a subtree's descendants and of its own node's lanes, apart, so that callers add them
/// in the same order whether the subtree was split into tasks or not.
struct SubtreeCost {
    below: f64,
    node: f64,
}

/// Refits the subtree at `node`, whose descendants are `below` (global index `base`: the collapse
/// gives every subtree's descendants one contiguous run, its interior children first, then the run of
/// the last child's subtree, then the previous child's, and so on), children before parents.
fn refit_subtree<const W: usize>(
    node: &mut WideNode<W>,
    below: &mut [WideNode<W>],
    base: usize,
    blocks: &[Aabb],
) -> SubtreeCost {
    let (_, kid_count) = interior_children(node);
    let below_cost = if below.len() < MIN_PARALLEL_NODES || kid_count == 0 {
        // Reverse order visits children first, as every node's children come after it.
        let mut cost = 0.0;
        for i in (0..below.len()).rev() {
            if let Some(ahead) = i.checked_sub(NODES_AHEAD) {
                prefetch_leaves(&below[ahead], blocks);
            }
            if let Some(far) = i.checked_sub(2 * NODES_AHEAD) {
                prefetch(below, far);
            }
            let (head, tail) = below.split_at_mut(i + 1);
            refit_node(&mut head[i], tail, base + i + 1, blocks);
            cost += node_cost(&head[i]);
        }
        cost
    } else {
        let end = base + below.len();
        let (kids, mut runs) = below.split_at_mut(kid_count);
        let ends = run_ends(kids, end);
        let mut run_base = base + kid_count;
        // The children's subtrees, last child's first as laid out, each with its run.
        let mut tasks = Vec::with_capacity(kid_count);
        for (kid, &next) in kids.iter_mut().zip(&ends[..kid_count]).rev() {
            let (own, rest) = std::mem::take(&mut runs).split_at_mut(next - run_base);
            tasks.push((kid, own, run_base));
            (runs, run_base) = (rest, next);
        }
        let costs = refit_all(&mut tasks, blocks);
        // Summed as the sequential pass would: every node of a run before the run's root, the roots
        // (the children) last, from the last child to the first.
        let runs = costs.iter().fold(0.0, |sum, c| sum + c.below);
        costs.iter().fold(runs, |sum, c| sum + c.node)
    };
    refit_node(node, below, base, blocks);
    SubtreeCost {
        below: below_cost,
        node: node_cost(node),
    }
}

/// [`refit_subtree`] of every task, in parallel; the costs in task order.
fn refit_all<const W: usize>(
    tasks: &mut [(&mut WideNode<W>, &mut [WideNode<W>], usize)],
    blocks: &[Aabb],
) -> Vec<SubtreeCost> {
    match tasks {
        [] => Vec::new(),
        [(node, below, base)] => vec![refit_subtree(node, below, *base, blocks)],
        _ => {
            let (a, b) = tasks.split_at_mut(tasks.len() / 2);
            let (mut a, b) = join(|| refit_all(a, blocks), || refit_all(b, blocks));
            a.extend(b);
            a
        }
    }
}

/// The cost [`refit_subtree`] returns, of the tree as it is.
fn subtree_cost<const W: usize>(node: &WideNode<W>, below: &[WideNode<W>], base: usize) -> f64 {
    let (_, kid_count) = interior_children(node);
    if below.len() < MIN_PARALLEL_NODES || kid_count == 0 {
        return below.iter().rev().fold(0.0, |sum, n| sum + node_cost(n));
    }
    let kids = &below[..kid_count];
    let ends = run_ends(kids, base + below.len());
    let mut run_start = base + kid_count;
    let mut runs = 0.0;
    for (kid, &next) in kids.iter().zip(&ends[..kid_count]).rev() {
        let run = &below[run_start - base..next - base];
        runs += subtree_cost(kid, run, run_start);
        run_start = next;
    }
    kids.iter()
        .rev()
        .fold(runs, |sum, kid| sum + node_cost(kid))
}

/// Where the run of each interior child's subtree ends (global index), given the children (`kids`)
/// and where their parent's run ends. The runs follow the children, the last child's first, so the
/// first child's run ends with its parent's and every other child's where the previous child's starts:
/// at that child's first interior child, or, for a child with none (an empty run), where it ends.
fn run_ends<const W: usize>(kids: &[WideNode<W>], end: usize) -> [usize; W] {
    let mut ends = [end; W];
    let mut end = end;
    for (kid, e) in kids.iter().zip(&mut ends) {
        *e = end;
        let (children, len) = interior_children(kid);
        if len > 0 {
            end = children[0] as usize;
        }
    }
    ends
}

/// The interior children of a node, in lane order (which is their index order), and how many.
fn interior_children<const W: usize>(node: &WideNode<W>) -> ([u32; W], usize) {
    let mut children = [0; W];
    let mut len = 0;
    for lane in 0..W {
        if node.count[lane] == 0 && node.child[lane] != 0 {
            children[len] = node.child[lane];
            len += 1;
        }
    }
    (children, len)
}

/// Asks for the block boxes of `node`'s leaves.
fn prefetch_leaves<const W: usize>(node: &WideNode<W>, blocks: &[Aabb]) {
    for lane in 0..W {
        if node.count[lane] > 0 {
            prefetch(blocks, node.child[lane] as usize);
        }
    }
}

/// New boxes for `node`'s lanes: a leaf's from its blocks' boxes, an interior child's from that
/// child's lanes (in `after`, which starts at global index `base`, refitted already).
#[inline]
fn refit_node<const W: usize>(
    node: &mut WideNode<W>,
    after: &[WideNode<W>],
    base: usize,
    blocks: &[Aabb],
) {
    for lane in 0..W {
        let (child, count) = (node.child[lane] as usize, node.count[lane] as usize);
        let b = if count == 1 {
            // Most leaves: the union of one box is that box, bit for bit.
            blocks[child]
        } else if count > 0 {
            let (lo, hi) = blocks[child..child + count]
                .iter()
                .fold((Vec3A::INFINITY, Vec3A::NEG_INFINITY), |(lo, hi), b| {
                    (lo.min(b.min.into()), hi.max(b.max.into()))
                });
            Aabb::new(lo.into(), hi.into())
        } else if child != 0 {
            node_bounds(&after[child - base])
        } else {
            // An empty lane points nowhere (no node but the root has index 0).
            continue;
        };
        for axis in 0..3 {
            node.bounds[axis][lane] = b.min[axis];
            node.bounds[axis + 3][lane] = b.max[axis];
        }
    }
}

/// One task of the block pass: blocks, their boxes, their lanes' degenerate-triangle boxes.
type RepackTask<'a, const P: usize> =
    ((&'a mut [TriPacket<P>], &'a mut [Aabb]), &'a mut [[f32; 6]]);

/// Repacks a run of blocks in order (see [`repack`]), asking for the triangles ahead; returns the area
/// of their triangles' boxes.
fn repack_run<const P: usize>(
    packets: &mut [TriPacket<P>],
    block_boxes: &mut [Aabb],
    degenerate: &mut [[f32; 6]],
    mesh: &TriangleMesh,
) -> f64 {
    let mut area = 0.0;
    for (i, (block_box, degenerate)) in block_boxes
        .iter_mut()
        .zip(degenerate.chunks_exact_mut(P))
        .enumerate()
    {
        prefetch_ahead(packets, i, mesh);
        *block_box = repack(&mut packets[i], mesh, degenerate, &mut area);
    }
    area
}

/// Asks for what repacking `packets[i + PREFETCH_BLOCKS]` and `packets[i + 2 * PREFETCH_BLOCKS]` will
/// read (the indices of the nearer block were asked for that many blocks ago, so reading them is cheap),
/// and for the block `4 * PREFETCH_BLOCKS` ahead itself: the stream of blocks stalled on reading the
/// triangle numbers of the farther one (15 % of a one-thread refit of dragon) before it was asked for.
fn prefetch_ahead<const P: usize>(packets: &[TriPacket<P>], i: usize, mesh: &TriangleMesh) {
    let (indices, positions) = (mesh.indices(), mesh.positions());
    prefetch(packets, i + 4 * PREFETCH_BLOCKS);
    if let Some(far) = packets.get(i + 2 * PREFETCH_BLOCKS) {
        for &p in &far.prims {
            prefetch(indices, p as usize);
        }
    }
    if let Some(near) = packets.get(i + PREFETCH_BLOCKS) {
        for &p in &near.prims {
            if let Some(tri) = indices.get(p as usize) {
                for &v in tri {
                    // A mesh's indices are in range (`TriangleMesh::new`): no check needed.
                    prefetch_at(positions.as_ptr().wrapping_add(v as usize));
                }
            }
        }
    }
}

/// Repacks `packet` from the mesh's corners in place (its triangles and unused lanes stay), adds its
/// triangles' box areas to `area`, and keeps the boxes of its degenerate triangles in `degenerate` (one
/// entry per lane). Returns the block's box. Degenerate triangles are NaN in the blocks but have a box
/// in the binary tree, so they count here as they do there.
fn repack<const P: usize>(
    packet: &mut TriPacket<P>,
    mesh: &TriangleMesh,
    degenerate: &mut [[f32; 6]],
    area: &mut f64,
) -> Aabb {
    let (mut lo, mut hi) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    for (lane, degenerate) in degenerate.iter_mut().enumerate().take(packet.len()) {
        let corners = mesh.triangle(packet.prims[lane] as usize);
        // In vector registers: the same minima and maxima as `Aabb::from_points` (the corners are
        // finite), and the same half area as `Aabb::half_area`, operation for operation.
        // Indexed rather than `corners.map(Vec3A::from)`, which builds the array through memory:
        // 11 M more instructions a frame on dragon.
        let [a, b, c] = [0, 1, 2].map(|k| Vec3A::from(corners[k]));
        let (min, max) = (a.min(b).min(c), a.max(b).max(c));
        let e = max - min;
        *area += (e.x * e.y + e.y * e.z + e.z * e.x) as f64;
        (lo, hi) = (lo.min(min), hi.max(max));
        if is_degenerate_a([a, b, c]) {
            packet.store_corners(lane, [Vec3::NAN; 3]);
            *degenerate = [min.x, min.y, min.z, max.x, max.y, max.z];
        } else {
            packet.store_corners(lane, corners);
        }
    }
    Aabb::new(lo.into(), hi.into())
}

/// The union of a node's lanes.
fn node_bounds<const W: usize>(node: &WideNode<W>) -> Aabb {
    // Comparisons rather than `f32::min`, which also orders NaN (there is none here): one vector
    // instruction per row.
    let row_min = |r: &[f32; W]| {
        r.iter()
            .fold(f32::INFINITY, |m, &x| if x < m { x } else { m })
    };
    let row_max = |r: &[f32; W]| {
        r.iter()
            .fold(f32::NEG_INFINITY, |m, &x| if x > m { x } else { m })
    };
    let [x0, y0, z0, x1, y1, z1] = &node.bounds;
    Aabb::new(
        Vec3::new(row_min(x0), row_min(y0), row_min(z0)),
        Vec3::new(row_max(x1), row_max(y1), row_max(z1)),
    )
}

/// What a node's lanes add to the SAH cost: each child node's test, each leaf's blocks.
fn node_cost<const W: usize>(node: &WideNode<W>) -> f64 {
    (0..W).fold(0.0, |sum, lane| {
        let (child, count) = (node.child[lane], node.count[lane]);
        let weight = if count > 0 {
            BLOCK_COST * count as f32
        } else if child != 0 {
            NODE_COST
        } else {
            return sum;
        };
        // A child's box is never empty: its extent is plain `max - min`, as in `Aabb::half_area`.
        let e = |axis: usize| node.bounds[axis + 3][lane] - node.bounds[axis][lane];
        let (x, y, z) = (e(0), e(1), e(2));
        sum + (x * y + y * z + z * x) as f64 * weight as f64
    })
}

/// The root's own test.
fn root_cost<const W: usize>(root: &WideNode<W>) -> f64 {
    node_bounds(root).half_area() as f64 * NODE_COST as f64
}
