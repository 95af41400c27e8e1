//! The primitives nearest to a point, for any kind of primitive (three-mesh-bvh's
//! `closestPointToPoint`, parry's point projection): near child first, with a search radius that
//! shrinks as closer primitives are found.
//!
//! All distances are squared, so that neither the boxes nor the primitives need a square root.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use glam::{BVec4A, Vec3, Vec4};

use super::top_down::traverse_top_down;
use crate::{Bvh, Node};

/// A query point as the node test reads it: `w = 0`.
#[derive(Clone, Copy)]
struct QueryPoint(Vec4);

impl QueryPoint {
    fn new(p: Vec3) -> Self {
        Self(p.extend(0.0))
    }

    /// The squared distance to a node's box, from the node's two 16-byte halves (`min, first` and
    /// `max, count`) with the integer lanes masked to zero first, so they never take part (as NaN or
    /// slow subnormal floats).
    #[inline(always)]
    fn distance_squared(self, node: &Node) -> f32 {
        let words: &[f32; 8] = bytemuck::cast_ref(node);
        let xyz = BVec4A::new(true, true, true, false);
        let min = Vec4::select(xyz, Vec4::from_slice(&words[..4]), Vec4::ZERO);
        let max = Vec4::select(xyz, Vec4::from_slice(&words[4..]), Vec4::ZERO);
        let gap = (min - self.0).max(self.0 - max).max(Vec4::ZERO);
        gap.dot(gap)
    }

    /// A node's key: the squared distance to its box, `+inf` beyond the limit.
    #[inline(always)]
    fn key(self, node: &Node, limit: f32) -> f32 {
        let d = self.distance_squared(node);
        if d <= limit {
            d
        } else {
            f32::INFINITY
        }
    }

    /// Both children's keys, nearer box first.
    #[inline(always)]
    fn child_keys(self, pair: &[Node], limit: f32) -> (f32, f32, bool) {
        let (kl, kr) = (self.key(&pair[0], limit), self.key(&pair[1], limit));
        (kl, kr, kr < kl)
    }
}

/// The squared search radius for `max_distance`, `None` for a query that can find nothing (a NaN or
/// infinite point, a NaN or negative radius).
pub(crate) fn search_limit(point: Vec3, max_distance: f32) -> Option<f32> {
    (point.is_finite() && max_distance >= 0.0).then_some(max_distance * max_distance)
}

impl Bvh {
    /// The primitive nearest to `point` within `max_distance` (inclusive; `f32::INFINITY` for no
    /// limit): its squared distance and what `distance_squared` reported for it.
    ///
    /// `distance_squared(slot, id, limit)` measures one primitive (`slot`, `id` as in
    /// [`Bvh::closest_hit`]): it returns the squared distance from `point` and any payload, or `None`
    /// when the primitive is farther than the squared `limit` (returning a farther one is allowed and
    /// ignored). Among primitives at the same distance the first one visited wins; the visit order is
    /// fixed by the tree, so results do not depend on threads. A NaN or infinite point, or a negative
    /// or NaN `max_distance`, gives `None`; so does a primitive whose distance is NaN.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let points: Vec<Vec3> = (0..50).map(|i| Vec3::new(i as f32, (i % 7) as f32, 0.0)).collect();
    /// let boxes: Vec<Aabb> = points.iter().map(|&p| Aabb::from_point(p)).collect();
    /// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    /// let q = Vec3::new(20.2, 6.0, 0.0);
    /// let nearest = bvh.closest_primitive(q, f32::INFINITY, |_, id, _| {
    ///     Some(((points[id as usize] - q).length_squared(), id))
    /// });
    /// assert_eq!(nearest.map(|(_, id)| id), Some(20));
    /// assert!(bvh.closest_primitive(q, 0.1, |_, id, _| Some(((points[id as usize] - q).length_squared(), id))).is_none());
    /// ```
    #[inline]
    pub fn closest_primitive<H>(
        &self,
        point: Vec3,
        max_distance: f32,
        mut distance_squared: impl FnMut(u32, u32, f32) -> Option<(f32, H)>,
    ) -> Option<(f32, H)> {
        let mut limit = search_limit(point, max_distance)?;
        let q = QueryPoint::new(point);
        let root_key = self
            .nodes()
            .first()
            .map_or(f32::INFINITY, |n| q.key(n, limit));
        let mut best = None;
        traverse_top_down(
            self,
            root_key,
            limit,
            |pair, limit| q.child_keys(pair, limit),
            |slot, id| {
                if let Some((d, payload)) = distance_squared(slot, id, limit) {
                    // Strictly closer (or within the radius for the first): ties keep the first.
                    if d < limit || (best.is_none() && d <= limit) {
                        limit = d;
                        best = Some((d, payload));
                    }
                }
                (false, limit)
            },
            (),
        );
        best
    }

    /// The `k` primitives nearest to `point` within `max_distance` (inclusive), as
    /// `(squared distance, id)` sorted by distance, then id. Fewer when fewer are in range.
    /// `distance_squared(slot, id, limit)` is as in [`Bvh::closest_primitive`] without a payload.
    ///
    /// Among primitives tied with the `k`-th distance, which ones make the list depends on the
    /// (fixed) visit order. Invalid points or radii give an empty list.
    ///
    /// ```
    /// use boxwood::{Aabb, BuildConfig, Bvh, Vec3};
    /// let points: Vec<Vec3> = (0..50).map(|i| Vec3::new(i as f32, 0.0, 0.0)).collect();
    /// let boxes: Vec<Aabb> = points.iter().map(|&p| Aabb::from_point(p)).collect();
    /// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
    /// let q = Vec3::new(10.4, 0.0, 0.0);
    /// let near = bvh.nearest_primitives(q, 3, f32::INFINITY, |_, id, _| {
    ///     Some((points[id as usize] - q).length_squared())
    /// });
    /// assert_eq!(near.iter().map(|&(_, id)| id).collect::<Vec<_>>(), [10, 11, 9]);
    /// ```
    pub fn nearest_primitives(
        &self,
        point: Vec3,
        k: usize,
        max_distance: f32,
        mut distance_squared: impl FnMut(u32, u32, f32) -> Option<f32>,
    ) -> Vec<(f32, u32)> {
        let Some(radius) = search_limit(point, max_distance) else {
            return Vec::new();
        };
        if k == 0 {
            return Vec::new();
        }
        let q = QueryPoint::new(point);
        let root_key = self
            .nodes()
            .first()
            .map_or(f32::INFINITY, |n| q.key(n, radius));
        // A max-heap of the best `k` so far: its top is the one to drop next.
        let mut heap = BinaryHeap::with_capacity(k + 1);
        traverse_top_down(
            self,
            root_key,
            radius,
            |pair, limit| q.child_keys(pair, limit),
            |slot, id| {
                let limit = kth_limit(&heap, k, radius);
                if let Some(d) = distance_squared(slot, id, limit) {
                    if d <= limit {
                        heap.push(Candidate(d, id));
                        if heap.len() > k {
                            heap.pop();
                        }
                    }
                }
                (false, kth_limit(&heap, k, radius))
            },
            (),
        );
        let mut found: Vec<(f32, u32)> = heap.into_iter().map(|c| (c.0, c.1)).collect();
        found.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        found
    }
}

/// The squared radius still worth searching: the `k`-th best distance once `k` are found.
fn kth_limit(heap: &BinaryHeap<Candidate>, k: usize, radius: f32) -> f32 {
    if heap.len() == k {
        heap.peek().map_or(radius, |c| c.0)
    } else {
        radius
    }
}

/// A squared distance and an id, ordered by distance then id (distances are never NaN here).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Candidate(f32, u32);

impl Eq for Candidate {}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(self.1.cmp(&other.1))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
