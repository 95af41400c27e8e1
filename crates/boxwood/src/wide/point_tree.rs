//! The tree the closest-point queries walk: the mesh's non-degenerate triangles packed eight to a
//! block with what a branch-free distance filter needs precomputed, under wide nodes over the blocks.
//!
//! Blocks take whole small subtrees of the canonical tree in depth-first order, neighbours sharing a
//! block where they fit and lie close (see `pack_leaves`); a binned SAH tree with one block per leaf
//! is built over the blocks' boxes and collapsed into `W`-wide nodes, the largest child opened first.
//!
//! Each child also has a bounding cylinder (a flat disc for a patch of surface): its axis is the
//! child's mean normal. For a point off a surface, the box of a patch beside the nearest one is often
//! closer than the nearest triangle (a tilted patch's box reaches out of the surface), while the
//! cylinder is not: the search takes the larger of the two distances as the child's bound.
use glam::{DVec3, Vec3};

use super::node::WideNode;
use crate::{Aabb, BuildConfig, Bvh, Error, Node};

/// Triangles per block: one 8-wide register per row on AVX2, for the cost of one 4-wide test.
pub(crate) const BLOCK_LANES: usize = 8;

/// Up to [`BLOCK_LANES`] triangles SoA (`[row][axis][lane]`): the corners `a, b, c`, the unit normal, and the rows
/// `u_row, v_row` that give the barycentrics of a point's projection, `u = u_row . (p - a)` (the
/// weight of `b`) and `v = v_row . (p - a)` (of `c`). Unused lanes hold NaN, which no filter passes.
///
/// 640 bytes (80 per triangle when full).
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug)]
pub(crate) struct PointBlock {
    pub corners: [[[f32; BLOCK_LANES]; 3]; 3],
    pub normal: [[f32; BLOCK_LANES]; 3],
    pub u_row: [[f32; BLOCK_LANES]; 3],
    pub v_row: [[f32; BLOCK_LANES]; 3],
    /// The triangle of each lane in the mesh; unused lanes repeat lane 0's (never reported).
    pub prims: [u32; BLOCK_LANES],
}

impl PointBlock {
    /// Packs one to [`BLOCK_LANES`] triangles `(mesh index, corners)` of nonzero area.
    fn pack(tris: &[(u32, [Vec3; 3])]) -> Self {
        debug_assert!((1..=BLOCK_LANES).contains(&tris.len()));
        let mut block = Self {
            corners: [[[f32::NAN; BLOCK_LANES]; 3]; 3],
            normal: [[f32::NAN; BLOCK_LANES]; 3],
            u_row: [[f32::NAN; BLOCK_LANES]; 3],
            v_row: [[f32::NAN; BLOCK_LANES]; 3],
            prims: [tris[0].0; BLOCK_LANES],
        };
        for (lane, &(prim, tri)) in tris.iter().enumerate() {
            block.prims[lane] = prim;
            // In f64, so that thin triangles keep an accurate normal and rows.
            let [a, b, c] = tri.map(|v| v.as_dvec3());
            let (ab, ac) = (b - a, c - a);
            let n = ab.cross(ac);
            let n2 = n.length_squared();
            let rows: [DVec3; 3] = [n / n2.sqrt(), ac.cross(n) / n2, n.cross(ab) / n2];
            for axis in 0..3 {
                for (corner, v) in tri.iter().enumerate() {
                    block.corners[corner][axis][lane] = v[axis];
                }
                block.normal[axis][lane] = rows[0][axis] as f32;
                block.u_row[axis][lane] = rows[1][axis] as f32;
                block.v_row[axis][lane] = rows[2][axis] as f32;
            }
        }
        block
    }

    /// The corners of the triangle in `lane`.
    #[inline]
    pub fn corners_of(&self, lane: usize) -> [Vec3; 3] {
        // `each_ref`: mapping the array itself copies it, with 512-bit moves in an AVX-512 entry point.
        self.corners
            .each_ref()
            .map(|c| Vec3::new(c[0][lane], c[1][lane], c[2][lane]))
    }

    fn bounds(tris: &[(u32, [Vec3; 3])]) -> Aabb {
        Aabb::from_points(tris.iter().flat_map(|(_, t)| *t))
    }
}

/// A node of the closest-point tree: the children's boxes and references (`boxes`), and per lane a
/// cylinder holding the child's triangles, SoA: its centre, unit axis, radius and half height. The
/// cylinder is `{x : |axis . (x - centre)| <= half_height, |lateral part of x - centre| <= radius}`;
/// empty lanes hold zeros (their boxes exclude them).
///
/// 512 bytes for `W = 8`.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug)]
pub(crate) struct PointNode<const W: usize> {
    pub boxes: WideNode<W>,
    pub centre: [[f32; W]; 3],
    pub axis: [[f32; W]; 3],
    pub radius: [f32; W],
    pub half_height: [f32; W],
}

impl<const W: usize> PointNode<W> {
    fn empty() -> Self {
        Self {
            boxes: WideNode::empty(),
            centre: [[0.0; W]; 3],
            axis: [[0.0; W]; 3],
            radius: [0.0; W],
            half_height: [0.0; W],
        }
    }

    fn set(&mut self, lane: usize, bounds: &Aabb, child: u32, count: u32, cylinder: &Cylinder) {
        self.boxes.set(lane, bounds, child, count);
        for axis in 0..3 {
            self.centre[axis][lane] = cylinder.centre[axis];
            self.axis[axis][lane] = cylinder.axis[axis];
        }
        self.radius[lane] = cylinder.radius;
        self.half_height[lane] = cylinder.half_height;
    }
}

/// A cylinder around a set of triangles, as [`PointNode`] stores it: the `f32` centre and axis, and
/// the radius and half height that hold every corner measured with exactly those (rounded up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Cylinder {
    pub centre: Vec3,
    pub axis: Vec3,
    pub radius: f32,
    pub half_height: f32,
}

impl Cylinder {
    /// The cylinder around `blocks`' triangles, about their area-weighted mean normal (the axis of
    /// the box's smallest extent where the normals cancel) through the centre of their box.
    fn around<'a>(blocks: impl Iterator<Item = &'a PointBlock> + Clone, bounds: &Aabb) -> Self {
        let triangles = || {
            blocks.clone().flat_map(|block| {
                (0..BLOCK_LANES)
                    .filter(|&lane| !block.corners[0][0][lane].is_nan())
                    .map(|lane| block.corners_of(lane).map(|v| v.as_dvec3()))
            })
        };
        let normal: DVec3 = triangles().map(|[a, b, c]| (b - a).cross(c - a)).sum();
        let axis = if normal.length() > 0.0 {
            normal.normalize()
        } else {
            let extent = bounds.max - bounds.min;
            let smallest = extent.min_position();
            DVec3::AXES[smallest]
        };
        let (centre, axis) = (bounds.centroid(), axis.as_vec3());
        let (c, n) = (centre.as_dvec3(), axis.as_dvec3());
        let (mut radius, mut half_height) = (0.0f64, 0.0f64);
        for v in triangles().flatten() {
            let q = v - c;
            let h = n.dot(q);
            half_height = half_height.max(h.abs());
            radius = radius.max((q - n * h).length());
        }
        // Rounded up, so that the stored cylinder still holds every corner.
        let up = |x: f64| (x * (1.0 + 1e-6)) as f32;
        Self {
            centre,
            axis,
            radius: up(radius),
            half_height: up(half_height),
        }
    }
}

/// The closest-point tree: `W`-wide nodes (root at 0; a lane with `count > 0` is a leaf of the blocks
/// `child .. child + count`) over [`PointBlock`]s. Empty when the mesh has no triangle of nonzero area.
#[derive(Clone, Debug)]
pub(crate) struct PointTree<const W: usize> {
    pub nodes: Vec<PointNode<W>>,
    pub blocks: Vec<PointBlock>,
    /// Wide levels from the root to the deepest leaf.
    pub depth: u32,
    /// The largest magnitude of a corner's coordinate: it scales the rounding slack of the search.
    pub magnitude: f32,
}

impl<const W: usize> PointTree<W> {
    /// The tree over the triangles of `bvh`'s leaves; `triangle(slot)` gives the corners at a slot,
    /// NaN for a degenerate triangle (left out).
    pub fn new(bvh: &Bvh, triangle: impl Fn(u32) -> [Vec3; 3]) -> Result<Self, Error> {
        let (blocks, boxes) = pack_leaves(bvh, triangle);
        let mut tree = Self {
            nodes: Vec::new(),
            blocks: Vec::new(),
            depth: 0,
            magnitude: 0.0,
        };
        if boxes.is_empty() {
            return Ok(tree);
        }
        let config = BuildConfig {
            max_leaf_size: 1,
            ..BuildConfig::default()
        };
        let over_blocks = Bvh::build(&boxes, &config)?;
        tree.blocks = over_blocks
            .prim_indices()
            .iter()
            .map(|&b| blocks[b as usize])
            .collect();
        tree.magnitude = boxes
            .iter()
            .map(|b| b.min.abs().max(b.max.abs()).max_element())
            .fold(0.0, f32::max);
        tree.collapse(&over_blocks);
        Ok(tree)
    }

    /// Wide nodes from the binary tree over the blocks (slots = positions in `self.blocks`).
    fn collapse(&mut self, bvh: &Bvh) {
        let bin = bvh.nodes();
        self.nodes.push(PointNode::empty());
        // (binary node, wide node it opens into, that node's depth)
        let mut work = vec![(0u32, 0usize, 1u32)];
        while let Some((root, wide, depth)) = work.pop() {
            self.depth = self.depth.max(depth);
            let mut children = if bin[root as usize].is_leaf() {
                vec![root]
            } else {
                let first = bin[root as usize].first;
                vec![first, first + 1]
            };
            // Open the interior child of largest area until the node is full.
            while children.len() < W {
                let largest = children
                    .iter()
                    .enumerate()
                    .filter(|(_, &c)| !bin[c as usize].is_leaf())
                    .max_by(|(_, &x), (_, &y)| {
                        let area = |c: u32| bin[c as usize].bounds().half_area();
                        area(x).total_cmp(&area(y))
                    })
                    .map(|(i, _)| i);
                let Some(i) = largest else { break };
                let first = bin[children[i] as usize].first;
                children[i] = first;
                children.push(first + 1);
            }
            for (lane, &c) in children.iter().enumerate() {
                let node = &bin[c as usize];
                let under = leaves_under(bin, c)
                    .flat_map(|leaf| &self.blocks[leaf.first as usize..][..leaf.count as usize]);
                let cylinder = Cylinder::around(under, &node.bounds());
                if node.is_leaf() {
                    self.nodes[wide].set(lane, &node.bounds(), node.first, node.count, &cylinder);
                } else {
                    let index = self.nodes.len();
                    self.nodes.push(PointNode::empty());
                    self.nodes[wide].set(lane, &node.bounds(), index as u32, 0, &cylinder);
                    work.push((c, index, depth + 1));
                }
            }
        }
    }

    /// Bytes of the nodes and the blocks.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes.as_slice()) + std::mem::size_of_val(self.blocks.as_slice())
    }
}

/// The leaves of the binary subtree at `root`.
fn leaves_under(nodes: &[Node], root: u32) -> impl Iterator<Item = &Node> + Clone {
    let mut stack = vec![root];
    std::iter::from_fn(move || loop {
        let node = &nodes[stack.pop()? as usize];
        if node.is_leaf() {
            return Some(node);
        }
        stack.extend([node.first + 1, node.first]);
    })
}

/// The blocks and their boxes. A block takes whole subtrees of the canonical tree of at most
/// [`BLOCK_LANES`] slots (a larger leaf fills blocks of its own), in depth-first order; the next
/// subtree joins the open block when it fits and lies near it (their joint box at most twice as long as
/// the longer of theirs), so that no block spans distant parts of the mesh, whose box and cylinder would
/// reach far off the surface.
fn pack_leaves(bvh: &Bvh, triangle: impl Fn(u32) -> [Vec3; 3]) -> (Vec<PointBlock>, Vec<Aabb>) {
    let (nodes, ids) = (bvh.nodes(), bvh.prim_indices());
    let sizes = subtree_sizes(nodes);
    let mut blocks = Vec::new();
    let mut boxes = Vec::new();
    let mut open: Vec<(u32, [Vec3; 3])> = Vec::with_capacity(BLOCK_LANES);
    let mut stack = if nodes.is_empty() { vec![] } else { vec![0u32] };
    while let Some(n) = stack.pop() {
        let node = &nodes[n as usize];
        if !node.is_leaf() && sizes[n as usize] > BLOCK_LANES as u32 {
            stack.extend([node.first + 1, node.first]);
            continue;
        }
        let group: Vec<(u32, [Vec3; 3])> = leaves_under(nodes, n)
            .flat_map(|leaf| leaf.first..leaf.first + leaf.count)
            .map(|slot| (ids[slot as usize], triangle(slot)))
            .filter(|(_, t)| t.iter().all(|v| v.is_finite()))
            .collect();
        for part in group.chunks(BLOCK_LANES) {
            let longest =
                |tris: &[(u32, [Vec3; 3])]| PointBlock::bounds(tris).extent().max_element();
            let joint = PointBlock::bounds(&[&open[..], part].concat())
                .extent()
                .max_element();
            let near = joint <= 2.0 * longest(&open).max(longest(part));
            if !open.is_empty() && (open.len() + part.len() > BLOCK_LANES || !near) {
                blocks.push(PointBlock::pack(&open));
                boxes.push(PointBlock::bounds(&open));
                open.clear();
            }
            open.extend_from_slice(part);
        }
    }
    if !open.is_empty() {
        blocks.push(PointBlock::pack(&open));
        boxes.push(PointBlock::bounds(&open));
    }
    (blocks, boxes)
}

/// The number of slots under each node of a binary tree.
fn subtree_sizes(nodes: &[Node]) -> Vec<u32> {
    let mut order = Vec::with_capacity(nodes.len());
    let mut stack = if nodes.is_empty() { vec![] } else { vec![0u32] };
    while let Some(n) = stack.pop() {
        order.push(n);
        let node = &nodes[n as usize];
        if !node.is_leaf() {
            stack.extend([node.first, node.first + 1]);
        }
    }
    // Children come after their parent in `order`: sizes fill in from the back.
    let mut sizes = vec![0u32; nodes.len()];
    for &n in order.iter().rev() {
        let node = &nodes[n as usize];
        sizes[n as usize] = if node.is_leaf() {
            node.count
        } else {
            sizes[node.first as usize] + sizes[node.first as usize + 1]
        };
    }
    sizes
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;
    use crate::geometry::is_degenerate;
    use crate::test_rng::TestRng;

    impl<const W: usize> PointNode<W> {
        pub fn cylinder(&self, lane: usize) -> Cylinder {
            let row = |r: &[[f32; W]; 3]| Vec3::new(r[0][lane], r[1][lane], r[2][lane]);
            Cylinder {
                centre: row(&self.centre),
                axis: row(&self.axis),
                radius: self.radius[lane],
                half_height: self.half_height[lane],
            }
        }
    }

    impl Cylinder {
        /// Whether `v` lies inside, measured exactly (in `f64`) with the stored values.
        fn holds(&self, v: Vec3) -> bool {
            let (q, n) = (v.as_dvec3() - self.centre.as_dvec3(), self.axis.as_dvec3());
            let h = n.dot(q);
            h.abs() <= self.half_height as f64 && (q - n * h).length() <= self.radius as f64
        }
    }

    /// Random triangles, every fifth one degenerate (a repeated corner).
    pub fn soup(n: usize) -> Vec<[Vec3; 3]> {
        let mut r = TestRng(31);
        (0..n)
            .map(|i| {
                let a = r.vec3() * 10.0;
                let b = a + r.vec3() - 0.5;
                [a, b, if i % 5 == 0 { b } else { a + r.vec3() - 0.5 }]
            })
            .collect()
    }

    pub fn tree_of(tris: &[[Vec3; 3]]) -> PointTree<8> {
        let boxes: Vec<Aabb> = tris.iter().map(|t| Aabb::from_points(*t)).collect();
        let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
        let ids = bvh.prim_indices().to_vec();
        PointTree::new(&bvh, |slot| {
            let t = tris[ids[slot as usize] as usize];
            if is_degenerate(t) {
                [Vec3::NAN; 3]
            } else {
                t
            }
        })
        .unwrap()
    }

    #[test]
    fn every_triangle_of_nonzero_area_is_in_one_lane_inside_its_boxes() {
        for n in [0, 1, 3, 4, 5, 17, 1000] {
            let tris = soup(n);
            let tree = tree_of(&tris);
            let mut seen = vec![0; n];
            // (node, the box it lies in, the cylinders of its ancestors' lanes)
            let mut work = if tree.nodes.is_empty() {
                vec![]
            } else {
                let everywhere = Aabb::new(Vec3::splat(-1e30), Vec3::splat(1e30));
                vec![(0usize, everywhere, Vec::new())]
            };
            while let Some((index, outer, cylinders)) = work.pop() {
                let node = &tree.nodes[index];
                for lane in (0..8).filter(|&l| !node.boxes.is_empty_lane(l)) {
                    let b = node.boxes.lane_bounds(lane);
                    assert!(
                        outer.contains_aabb(&b),
                        "n = {n}: a child box outside its parent"
                    );
                    let mut cylinders = cylinders.clone();
                    cylinders.push(node.cylinder(lane));
                    let (child, count) = (node.boxes.child[lane], node.boxes.count[lane]);
                    if count == 0 {
                        work.push((child as usize, b, cylinders));
                        continue;
                    }
                    for block in &tree.blocks[child as usize..][..count as usize] {
                        for lane in (0..BLOCK_LANES).filter(|&l| !block.corners[0][0][l].is_nan()) {
                            let prim = block.prims[lane] as usize;
                            assert_eq!(block.corners_of(lane), tris[prim]);
                            for v in block.corners_of(lane) {
                                assert!(b.contains_point(v));
                                for c in &cylinders {
                                    assert!(c.holds(v), "n = {n}: {v} outside {c:?}");
                                }
                            }
                            seen[prim] += 1;
                        }
                    }
                }
            }
            for (i, t) in tris.iter().enumerate() {
                assert_eq!(
                    seen[i],
                    usize::from(!is_degenerate(*t)),
                    "n = {n}, triangle {i}"
                );
            }
        }
    }

    #[test]
    fn blocks_are_nearly_full_and_rows_give_barycentrics() {
        let tris = soup(1000);
        let tree = tree_of(&tris);
        let good = tris.iter().filter(|t| !is_degenerate(**t)).count();
        // Whole leaves go together, so a few lanes stay empty; most blocks are full.
        assert!(
            tree.blocks.len() * BLOCK_LANES < good * 3 / 2,
            "{} blocks",
            tree.blocks.len()
        );
        let block = &tree.blocks[0];
        let [a, b, c] = block.corners_of(0);
        let p = a + (b - a) * 0.25 + (c - a) * 0.5 + (b - a).cross(c - a);
        let row = |r: &[[f32; BLOCK_LANES]; 3]| Vec3::new(r[0][0], r[1][0], r[2][0]);
        assert!((row(&block.u_row).dot(p - a) - 0.25).abs() < 1e-4);
        assert!((row(&block.v_row).dot(p - a) - 0.5).abs() < 1e-4);
    }
}
