//! The ray test of both children of a node at once, the inner loop of every ray traversal.
//!
//! Siblings are adjacent and share a cache line, so both boxes arrive together. On x86-64 the two boxes
//! are tested with SSE (part of the x86-64 baseline, so no runtime detection is needed): the near and far
//! planes are picked per lane by the ray's sign mask, and the four distances of each box reduce to one
//! with two shuffles. Elsewhere the scalar [`Ray::slab`] does the same. Both give identical results:
//! every step is an exact `min`/`max` of the same sums and products.

use crate::prefetch::prefetch;
use crate::{Node, Ray};

/// A ray in the form the pair test reads.
pub(crate) struct PairRay<'a> {
    ray: &'a Ray,
    #[cfg(target_arch = "x86_64")]
    simd: sse::SseRay,
}

impl<'a> PairRay<'a> {
    #[inline(always)]
    pub fn new(ray: &'a Ray) -> Self {
        Self {
            ray,
            #[cfg(target_arch = "x86_64")]
            simd: sse::SseRay::new(ray),
        }
    }

    /// Entry distances of the ray into the two boxes, each `+inf` when the ray misses it or enters
    /// after `t_limit`.
    #[inline(always)]
    pub fn test(&self, pair: &[Node], t_limit: f32) -> (f32, f32) {
        #[cfg(target_arch = "x86_64")]
        {
            self.simd.test(pair, self.ray.t_min, t_limit)
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            scalar_test(self.ray, pair, t_limit)
        }
    }
}

/// Asks for the cache line of a node's children ahead of use: the traversal knows the children of both
/// boxes it just tested one step before it reads them, which hides much of the memory latency of a deep
/// binary tree. A no-op for leaves and on other architectures.
#[inline(always)]
pub(crate) fn prefetch_children(nodes: &[Node], node: &Node) {
    if !node.is_leaf() {
        prefetch(nodes, node.first as usize);
    }
}

/// The reference: [`Ray::slab`] on each box.
#[cfg(any(test, not(target_arch = "x86_64")))]
#[inline(always)]
pub(crate) fn scalar_test(ray: &Ray, pair: &[Node], t_limit: f32) -> (f32, f32) {
    let entry = |n: &Node| {
        ray.slab(bytemuck::cast_ref(n), t_limit)
            .map_or(f32::INFINITY, |(t, _)| t)
    };
    (entry(&pair[0]), entry(&pair[1]))
}

#[cfg(target_arch = "x86_64")]
mod sse {
    use std::arch::x86_64::*;

    use glam::Vec4;

    use crate::{Node, Ray};

    /// The ray's constants in SSE registers. Lane 3 has origin `+inf` and reciprocal 0, so it computes
    /// `(anything - inf) * 0 = NaN`, which the clamp to `[t_min, t_limit]` replaces: the node's
    /// `first`/`count` words that share the box's registers never count.
    pub(super) struct SseRay {
        origin: __m128,
        inv: __m128,
        inv_far: __m128,
        /// All ones in the lanes whose direction is negative (sign bit set).
        negative: __m128,
    }

    #[inline(always)]
    fn load(v: [f32; 4]) -> __m128 {
        Vec4::from_array(v).into()
    }

    impl SseRay {
        #[inline(always)]
        pub fn new(ray: &Ray) -> Self {
            let o = ray.origin;
            let inv = ray.inv_direction();
            let far = ray.inv_direction_far();
            let [sx, sy, sz] = ray.octant().map(|s| {
                if s == 1 {
                    f32::from_bits(u32::MAX)
                } else {
                    0.0
                }
            });
            Self {
                origin: load([o.x, o.y, o.z, f32::INFINITY]),
                inv: load([inv.x, inv.y, inv.z, 0.0]),
                inv_far: load([far.x, far.y, far.z, 0.0]),
                negative: load([sx, sy, sz, 0.0]),
            }
        }

        /// Near and far distances of one box, per lane, clamped to `[t_min, t_limit]`.
        #[inline(always)]
        fn distances(&self, node: &Node, t_min: __m128, t_limit: __m128) -> (__m128, __m128) {
            let words: &[f32; 8] = bytemuck::cast_ref(node);
            let lo = load([words[0], words[1], words[2], words[3]]);
            let hi = load([words[4], words[5], words[6], words[7]]);
            // SAFETY: SSE and SSE2 are part of the x86-64 baseline; these intrinsics touch no memory.
            unsafe {
                // Swap min and max in the negative lanes: near = lo ^ ((lo ^ hi) & negative).
                let swap = _mm_and_ps(_mm_xor_ps(lo, hi), self.negative);
                let near = _mm_xor_ps(lo, swap);
                let far = _mm_xor_ps(hi, swap);
                let t_near = _mm_mul_ps(_mm_sub_ps(near, self.origin), self.inv);
                let t_far = _mm_mul_ps(_mm_sub_ps(far, self.origin), self.inv_far);
                // maxps/minps return the second operand when the first is NaN: NaN lanes become the clamp.
                (_mm_max_ps(t_near, t_min), _mm_min_ps(t_far, t_limit))
            }
        }

        #[inline(always)]
        pub fn test(&self, pair: &[Node], t_min: f32, t_limit: f32) -> (f32, f32) {
            let (t_min, t_limit) = (load([t_min; 4]), load([t_limit; 4]));
            let (left_near, left_far) = self.distances(&pair[0], t_min, t_limit);
            let (right_near, right_far) = self.distances(&pair[1], t_min, t_limit);
            let near = reduce::<true>(left_near, right_near);
            let far = reduce::<false>(left_far, right_far);
            // SAFETY: as in `distances`.
            let (hit, left, right) = unsafe {
                (
                    _mm_movemask_ps(_mm_cmple_ps(near, far)),
                    _mm_cvtss_f32(near),
                    _mm_cvtss_f32(_mm_movehl_ps(near, near)),
                )
            };
            let miss = f32::INFINITY;
            (
                if hit & 1 != 0 { left } else { miss },
                if hit & 4 != 0 { right } else { miss },
            )
        }
    }

    /// `_MM_SHUFFLE(z, y, x, w)`, which is not yet usable in constants on stable Rust.
    const fn shuffle(z: i32, y: i32, x: i32, w: i32) -> i32 {
        (z << 6) | (y << 4) | (x << 2) | w
    }

    /// Lanes `[l, l, r, r]`: the maximum (or minimum) over the four lanes of `left` and of `right`.
    #[inline(always)]
    fn reduce<const MAX: bool>(left: __m128, right: __m128) -> __m128 {
        // SAFETY: as in `SseRay::distances`.
        unsafe {
            let op = |a, b| {
                if MAX {
                    _mm_max_ps(a, b)
                } else {
                    _mm_min_ps(a, b)
                }
            };
            let low = _mm_shuffle_ps::<{ shuffle(1, 0, 1, 0) }>(left, right);
            let high = _mm_shuffle_ps::<{ shuffle(3, 2, 3, 2) }>(left, right);
            let m = op(low, high);
            op(m, _mm_shuffle_ps::<{ shuffle(2, 3, 0, 1) }>(m, m))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::slab_cases;

    #[test]
    fn pair_test_equals_scalar_slabs() {
        for (i, (ray, a, b, limit)) in slab_cases(7, 20_000).enumerate() {
            let pair = [Node::leaf(&a, 0, 1), Node::leaf(&b, u32::MAX - 5, u32::MAX)];
            let expected = scalar_test(&ray, &pair, limit);
            assert_eq!(
                PairRay::new(&ray).test(&pair, limit),
                expected,
                "case {i}: {ray:?} {a:?} {b:?}"
            );
        }
    }
}
