//! Ray traversal: iterative, near child first, far children culled by the closest hit so far.

use super::stack::{Entry, TraversalStack};
use crate::{Bvh, Node, Ray};

/// The leaf test of a ray query: how one primitive meets a ray.
///
/// `slot` is the primitive's position in BVH order and `id` its original index (`bvh.prim_indices()[slot]`):
/// a structure that stores its primitives in BVH order reads `slot`, one that keeps the caller's order
/// reads `id`. Closures `FnMut(u32, u32, &Ray, f32) -> Option<(f32, H)>` implement it.
///
/// ```
/// use boxwood::{query::PrimitiveIntersector, Aabb, BuildConfig, Bvh, Ray, Vec3};
/// // Spheres as custom primitives.
/// let centres = [Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.0, 0.0, 10.0)];
/// let boxes: Vec<Aabb> = centres.iter().map(|&c| Aabb::new(c - 1.0, c + 1.0)).collect();
/// let bvh = Bvh::build(&boxes, &BuildConfig::default()).unwrap();
/// let sphere = |_slot: u32, id: u32, ray: &Ray, t_max: f32| {
///     let oc = ray.origin - centres[id as usize];
///     let b = oc.dot(ray.direction);
///     let disc = b * b - (oc.length_squared() - 1.0);
///     let t = -b - disc.max(0.0).sqrt();
///     (disc >= 0.0 && t > ray.t_min && t < t_max).then_some((t, id))
/// };
/// let hit = bvh.closest_hit(&Ray::new(Vec3::ZERO, Vec3::Z), sphere);
/// assert_eq!(hit, Some((4.0, 0)));
/// ```
pub trait PrimitiveIntersector {
    type Hit;
    /// The hit of primitive `slot`/`id` with `ray` at a distance below `t_max`, if any.
    fn intersect(&mut self, slot: u32, id: u32, ray: &Ray, t_max: f32) -> Option<(f32, Self::Hit)>;
}

impl<H, F: FnMut(u32, u32, &Ray, f32) -> Option<(f32, H)>> PrimitiveIntersector for F {
    type Hit = H;
    #[inline(always)]
    fn intersect(&mut self, slot: u32, id: u32, ray: &Ray, t_max: f32) -> Option<(f32, H)> {
        self(slot, id, ray, t_max)
    }
}

/// The closest hit: its distance and what the intersector reported.
pub type ClosestHit<H> = Option<(f32, H)>;

#[inline(always)]
fn slab(ray: &Ray, node: &Node, t_max: f32) -> Option<f32> {
    ray.slab(&[node.min, node.max], t_max)
        .map(|(t_near, _)| t_near)
}

impl Bvh {
    /// The closest hit along the ray within `[ray.t_min, ray.t_max]`. An invalid ray (see
    /// [`Ray::is_valid`]) and an empty tree give `None`.
    #[inline]
    pub fn closest_hit<P: PrimitiveIntersector>(
        &self,
        ray: &Ray,
        mut prims: P,
    ) -> ClosestHit<P::Hit> {
        let nodes = self.nodes();
        let ids = self.prim_indices();
        if nodes.is_empty() || !ray.is_valid() {
            return None;
        }
        let mut t_max = ray.t_max;
        let mut best = None;
        let t_root = slab(ray, &nodes[0], t_max)?;
        let mut stack = TraversalStack::new(self.depth());
        let mut current = Entry {
            node: 0,
            t_near: t_root,
        };
        loop {
            if current.t_near <= t_max {
                let node = &nodes[current.node as usize];
                if node.is_leaf() {
                    for slot in node.first..node.first + node.count {
                        if let Some((t, hit)) =
                            prims.intersect(slot, ids[slot as usize], ray, t_max)
                        {
                            t_max = t;
                            best = Some((t, hit));
                        }
                    }
                } else {
                    let left = node.first;
                    let right = left + 1;
                    let tl = slab(ray, &nodes[left as usize], t_max);
                    let tr = slab(ray, &nodes[right as usize], t_max);
                    match (tl, tr) {
                        (Some(a), Some(b)) => {
                            let (near, far) = if a <= b {
                                ((left, a), (right, b))
                            } else {
                                ((right, b), (left, a))
                            };
                            stack.push(Entry {
                                node: far.0,
                                t_near: far.1,
                            });
                            current = Entry {
                                node: near.0,
                                t_near: near.1,
                            };
                            continue;
                        }
                        (Some(a), None) => {
                            current = Entry {
                                node: left,
                                t_near: a,
                            };
                            continue;
                        }
                        (None, Some(b)) => {
                            current = Entry {
                                node: right,
                                t_near: b,
                            };
                            continue;
                        }
                        (None, None) => {}
                    }
                }
            }
            match stack.pop() {
                Some(e) => current = e,
                None => return best,
            }
        }
    }

    /// True when anything is hit within `[ray.t_min, ray.t_max]`; stops at the first hit found.
    /// `hits(slot, id, ray)` tests one primitive over the ray's whole range.
    #[inline]
    pub fn any_hit(&self, ray: &Ray, mut hits: impl FnMut(u32, u32, &Ray) -> bool) -> bool {
        let nodes = self.nodes();
        let ids = self.prim_indices();
        if nodes.is_empty() || !ray.is_valid() || slab(ray, &nodes[0], ray.t_max).is_none() {
            return false;
        }
        let mut stack = TraversalStack::new(self.depth());
        let mut current = 0u32;
        loop {
            let node = &nodes[current as usize];
            if node.is_leaf() {
                for slot in node.first..node.first + node.count {
                    if hits(slot, ids[slot as usize], ray) {
                        return true;
                    }
                }
            } else {
                let left = node.first;
                let right = left + 1;
                let tl = slab(ray, &nodes[left as usize], ray.t_max);
                let tr = slab(ray, &nodes[right as usize], ray.t_max);
                match (tl, tr) {
                    (Some(a), Some(b)) => {
                        let (near, far) = if a <= b { (left, right) } else { (right, left) };
                        stack.push(Entry {
                            node: far,
                            t_near: 0.0,
                        });
                        current = near;
                        continue;
                    }
                    (Some(_), None) => {
                        current = left;
                        continue;
                    }
                    (None, Some(_)) => {
                        current = right;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            match stack.pop() {
                Some(e) => current = e.node,
                None => return false,
            }
        }
    }
}
