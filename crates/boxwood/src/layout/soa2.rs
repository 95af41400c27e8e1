//! The binary BVH with both children's boxes stored in their parent, axis by axis.
//!
//! A node holds `x = [left.min.x, left.max.x, right.min.x, right.max.x]` and likewise `y` and `z`, then
//! the two children's references. One 64-byte load brings everything a traversal step needs, and the two
//! boxes are tested with a handful of 4-wide operations (SSE on x86-64, part of its baseline):
//!
//! - the near and far planes are swapped per axis by the ray's sign, without a branch;
//! - far distances are negated, so one `max` chain yields both `t_near` (even lanes) and `-t_far` (odd
//!   lanes) for both boxes;
//! - the chain runs `max(tx, max(ty, max(tz, limits)))`, whose second operand is never NaN, so a slab whose
//!   plane holds the origin of a parallel ray (`0 * inf = NaN`) adds no constraint, as in [`crate::Ray::slab`].
//!
//! The results are those of the canonical traversal: the same box distances, the same order of visits.

use bytemuck::{Pod, Zeroable};

use crate::query::{any_hit_with, closest_hit_with, Entry, TraversalStack, Traverse};
use crate::{Aabb, Bvh, Node, Ray};

/// One node: the boxes of its two children and what they are.
///
/// A child with `count == 0` is an interior node, `child` being its index in [`Soa2::nodes`]; a child
/// with `count > 0` is a leaf over the primitive slots `child .. child + count`.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Soa2Node {
    pub x: [f32; 4],
    pub y: [f32; 4],
    pub z: [f32; 4],
    pub child: [u32; 2],
    pub count: [u32; 2],
}

impl Soa2Node {
    fn set(&mut self, side: usize, b: &Aabb, child: u32, count: u32) {
        let lanes = 2 * side;
        for (axis, row) in [&mut self.x, &mut self.y, &mut self.z]
            .into_iter()
            .enumerate()
        {
            row[lanes] = b.min[axis];
            row[lanes + 1] = b.max[axis];
        }
        self.child[side] = child;
        self.count[side] = count;
    }
}

/// The two-wide SoA layout of a [`Bvh`] (same primitive slots, same boxes).
///
/// ```
/// use boxwood::{layout::Soa2, Aabb, BuildConfig, Bvh, Ray, Vec3};
/// let boxes: Vec<Aabb> = (0..10).map(|i| Aabb::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))).collect();
/// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
/// let soa = Soa2::from_bvh(&bvh);
/// let ray = Ray::new(Vec3::new(3.25, 3.25, -1.0), Vec3::Z);
/// let hit = soa.closest_hit(&ray, |_, id, t_max| {
///     let (t, _) = ray.intersect_aabb(&boxes[id as usize])?;
///     (t < t_max).then_some((t, id))
/// });
/// assert_eq!(hit.map(|h| h.1), Some(3));
/// ```
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Soa2 {
    nodes: Vec<Soa2Node>,
    prim_indices: Vec<u32>,
    depth: u32,
}

impl Soa2 {
    /// Converts a tree: one node per interior node (a lone leaf gets a node with an empty sibling).
    pub fn from_bvh(bvh: &Bvh) -> Self {
        let src = bvh.nodes();
        let mut nodes = Vec::with_capacity(src.len() / 2 + 1);
        if let Some(root) = src.first() {
            nodes.push(Soa2Node::zeroed());
            if root.is_leaf() {
                nodes[0].set(0, &root.bounds(), root.first, root.count);
                nodes[0].set(1, &Aabb::EMPTY, 0, 0);
            } else {
                // (canonical interior node, its index here), depth first as in the canonical order.
                let mut stack = vec![(root, 0usize)];
                while let Some((node, at)) = stack.pop() {
                    for side in 0..2 {
                        let child: &Node = &src[node.first as usize + side];
                        if child.is_leaf() {
                            nodes[at].set(side, &child.bounds(), child.first, child.count);
                        } else {
                            let index = nodes.len();
                            nodes.push(Soa2Node::zeroed());
                            nodes[at].set(side, &child.bounds(), index as u32, 0);
                            stack.push((child, index));
                        }
                    }
                }
            }
        }
        Self {
            nodes,
            prim_indices: bvh.prim_indices().to_vec(),
            depth: bvh.depth(),
        }
    }

    pub fn nodes(&self) -> &[Soa2Node] {
        &self.nodes
    }

    /// Bytes of the nodes and the primitive permutation.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes.as_slice())
            + std::mem::size_of_val(self.prim_indices.as_slice())
    }

    /// As [`Bvh::closest_hit`].
    #[inline]
    pub fn closest_hit<H>(
        &self,
        ray: &Ray,
        intersect: impl FnMut(u32, u32, f32) -> Option<(f32, H)>,
    ) -> Option<(f32, H)> {
        closest_hit_with(self, ray, intersect)
    }

    /// As [`Bvh::any_hit`].
    #[inline]
    pub fn any_hit(&self, ray: &Ray, hits: impl FnMut(u32, u32) -> bool) -> bool {
        any_hit_with(self, ray, hits)
    }
}

/// Near child first, as the canonical traversal.
impl Traverse for Soa2 {
    #[inline(always)]
    fn traverse(&self, ray: &Ray, mut leaf: impl FnMut(u32, u32) -> (bool, f32)) {
        if self.nodes.is_empty() || !ray.is_valid() {
            return;
        }
        let ids = &self.prim_indices;
        let pair_ray = step::SoaRay::new(ray);
        let mut t_max = ray.t_max;
        let mut stack = TraversalStack::new(self.depth + 1);
        // `node` is an interior node here; `count > 0` entries on the stack are leaves.
        let mut node = 0u32;
        'nodes: loop {
            let n = &self.nodes[node as usize];
            let (t_left, t_right) = pair_ray.test(n, ray.t_min, t_max);
            let mut next = None;
            if t_left < f32::INFINITY || t_right < f32::INFINITY {
                let right_first = t_right < t_left;
                let (near, far) = if right_first { (1, 0) } else { (0, 1) };
                let (t_near, t_far) = if right_first {
                    (t_right, t_left)
                } else {
                    (t_left, t_right)
                };
                stack.push_if(
                    Entry {
                        node: n.child[far],
                        count: n.count[far],
                        t_near: t_far,
                    },
                    t_far < f32::INFINITY,
                );
                next = Some(Entry {
                    node: n.child[near],
                    count: n.count[near],
                    t_near,
                });
            }
            loop {
                let entry = match next.take() {
                    Some(e) => e,
                    None => match stack.pop() {
                        Some(e) if e.t_near <= t_max => e,
                        Some(_) => continue,
                        None => return,
                    },
                };
                if entry.count == 0 {
                    node = entry.node;
                    continue 'nodes;
                }
                for slot in entry.node..entry.node + entry.count {
                    let (stop, limit) = leaf(slot, ids[slot as usize]);
                    if stop {
                        return;
                    }
                    t_max = limit;
                }
            }
        }
    }
}

mod step {
    //! One traversal step: both children's entry distances.

    use super::Soa2Node;
    use crate::Ray;

    /// The ray's constants for the step. Lanes are `[near, far, near, far]` of the left and right box.
    pub(super) struct SoaRay {
        /// Per axis: the origin, the per-lane reciprocal (`inv` on near lanes, `-inv_far` on far lanes:
        /// far distances come out negated), and all ones when the direction is negative (near and far
        /// planes swap).
        origin: [f32; 3],
        scale: [[f32; 4]; 3],
        negative: [bool; 3],
    }

    impl SoaRay {
        #[inline(always)]
        pub fn new(ray: &Ray) -> Self {
            let inv = ray.inv_direction();
            let far = ray.inv_direction_far();
            let scale = |axis: usize| [inv[axis], -far[axis], inv[axis], -far[axis]];
            Self {
                origin: ray.origin.to_array(),
                scale: [scale(0), scale(1), scale(2)],
                negative: ray.octant().map(|o| o == 1),
            }
        }

        /// Entry distances into the two boxes, `+inf` for a box missed or entered after `t_limit`.
        #[inline(always)]
        pub fn test(&self, node: &Soa2Node, t_min: f32, t_limit: f32) -> (f32, f32) {
            #[cfg(target_arch = "x86_64")]
            {
                sse::test(self, node, t_min, t_limit)
            }
            #[cfg(not(target_arch = "x86_64"))]
            {
                scalar_test(self, node, t_min, t_limit)
            }
        }
    }

    /// The reference, lane by lane, in the same operation order as the SSE code.
    #[cfg(any(test, not(target_arch = "x86_64")))]
    pub(super) fn scalar_test(r: &SoaRay, node: &Soa2Node, t_min: f32, t_limit: f32) -> (f32, f32) {
        use crate::float::max_num;
        let limits = [t_min, -t_limit, t_min, -t_limit];
        let t = |axis: usize, lane: usize| {
            let row = [node.x, node.y, node.z][axis];
            // Swap min and max of each box for a negative direction.
            let plane = if r.negative[axis] {
                row[lane ^ 1]
            } else {
                row[lane]
            };
            (plane - r.origin[axis]) * r.scale[axis][lane]
        };
        let m: [f32; 4] = std::array::from_fn(|lane| {
            max_num(
                t(0, lane),
                max_num(t(1, lane), max_num(t(2, lane), limits[lane])),
            )
        });
        let entry = |near: f32, neg_far: f32| {
            if near <= -neg_far {
                near
            } else {
                f32::INFINITY
            }
        };
        (entry(m[0], m[1]), entry(m[2], m[3]))
    }

    #[cfg(target_arch = "x86_64")]
    mod sse {
        use std::arch::x86_64::*;

        use glam::Vec4;

        use super::{Soa2Node, SoaRay};

        #[inline(always)]
        fn load(v: [f32; 4]) -> __m128 {
            Vec4::from_array(v).into()
        }

        #[inline(always)]
        pub(super) fn test(r: &SoaRay, node: &Soa2Node, t_min: f32, t_limit: f32) -> (f32, f32) {
            let limits = load([t_min, -t_limit, t_min, -t_limit]);
            let rows = [node.x, node.y, node.z];
            // SAFETY: SSE and SSE2 are part of the x86-64 baseline; these intrinsics touch no memory.
            unsafe {
                let t = |axis: usize| {
                    let row = load(rows[axis]);
                    // [min, max, min, max] -> [max, min, max, min] for a negative direction.
                    let row = if r.negative[axis] {
                        _mm_shuffle_ps::<0b10_11_00_01>(row, row)
                    } else {
                        row
                    };
                    _mm_mul_ps(
                        _mm_sub_ps(row, _mm_set1_ps(r.origin[axis])),
                        load(r.scale[axis]),
                    )
                };
                // The second operand of maxps wins over a NaN first one: the accumulator is never NaN.
                let m = _mm_max_ps(t(0), _mm_max_ps(t(1), _mm_max_ps(t(2), limits)));
                // Lanes [near_l, far_l, near_r, far_r] against [far_l, near_l, far_r, near_r]: hit where
                // near <= far, i.e. m <= -(m swapped).
                let neg_swapped =
                    _mm_sub_ps(_mm_setzero_ps(), _mm_shuffle_ps::<0b10_11_00_01>(m, m));
                let hit = _mm_movemask_ps(_mm_cmple_ps(m, neg_swapped));
                let near_left = _mm_cvtss_f32(m);
                let near_right = _mm_cvtss_f32(_mm_movehl_ps(m, m));
                let miss = f32::INFINITY;
                (
                    if hit & 1 != 0 { near_left } else { miss },
                    if hit & 4 != 0 { near_right } else { miss },
                )
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::{slab_cases, TestRng};
    use crate::BuildConfig;

    #[test]
    fn simd_step_equals_scalar_step_and_canonical_slabs() {
        for (i, (ray, a, b, limit)) in slab_cases(3, 20_000).enumerate() {
            let mut node = Soa2Node::zeroed();
            node.set(0, &a, 0, 1);
            node.set(1, &b, 0, 1);
            let r = step::SoaRay::new(&ray);
            let got = r.test(&node, ray.t_min, limit);
            assert_eq!(
                got,
                step::scalar_test(&r, &node, ray.t_min, limit),
                "case {i}"
            );
            let canonical = |b: &Aabb| {
                ray.slab(bytemuck::cast_ref(&Node::leaf(b, 0, 1)), limit)
                    .map_or(f32::INFINITY, |t| t.0)
            };
            assert_eq!(got, (canonical(&a), canonical(&b)), "case {i}: {ray:?}");
        }
    }

    #[test]
    fn same_hits_as_the_canonical_tree() {
        let mut r = TestRng(5);
        let boxes: Vec<Aabb> = (0..3000)
            .map(|_| {
                let c = r.vec3() * 10.0;
                Aabb::new(c, c + crate::Vec3::splat(0.2))
            })
            .collect();
        for n in [0usize, 1, 2, 3000] {
            let bvh = Bvh::build(&boxes[..n], &BuildConfig::default()).unwrap();
            let soa = Soa2::from_bvh(&bvh);
            let expected_nodes = if n == 0 {
                0
            } else {
                bvh.nodes().len() / 2 + (n == 1) as usize
            };
            assert_eq!(soa.nodes().len(), expected_nodes);
            for _ in 0..500 {
                let ray = Ray::new(r.vec3() * 12.0, r.vec3().normalize());
                let test = |_: u32, id: u32, t_max: f32| {
                    let (t, _) = ray.intersect_aabb(&boxes[id as usize])?;
                    (t < t_max).then_some((t, id))
                };
                assert_eq!(soa.closest_hit(&ray, test), bvh.closest_hit(&ray, test));
                let any = |_: u32, id: u32| ray.intersect_aabb(&boxes[id as usize]).is_some();
                assert_eq!(soa.any_hit(&ray, any), bvh.any_hit(&ray, any));
            }
        }
    }
}
