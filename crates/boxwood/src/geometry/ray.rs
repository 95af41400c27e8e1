//! Rays with the per-ray constants that box tests need.

use glam::{Vec3, Vec3A};

use crate::float::{max_num, min_num};
use crate::Aabb;

/// A ray `origin + t * direction` for `t` in `[t_min, t_max]`.
///
/// Construction precomputes the reciprocal direction and the direction's octant, so a slab test reads the
/// near and far planes without branching. A direction component of `+0.0` or `-0.0` has a reciprocal of
/// `+inf` or `-inf`: a slab the ray runs parallel to then gives `±inf` distances (outside it: miss; inside
/// it: no constraint), and one whose plane holds the origin gives `0 * inf = NaN`, which the slab test's
/// `min`/`max` ignore, so a ray lying in a box's face counts as inside that slab (boxes are closed).
///
/// ```
/// use boxwood::{Aabb, Ray, Vec3};
/// let ray = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::Z);
/// let unit = Aabb::new(Vec3::ZERO, Vec3::ONE);
/// let (t_near, t_far) = ray.intersect_aabb(&unit).unwrap();
/// assert_eq!(t_near, 1.0);
/// assert!((t_far - 2.0).abs() < 1e-6); // the far distance is widened by a few ulps, see `Ray::slab`
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Set by the constructors; build a new ray rather than changing it.
    pub origin: Vec3,
    /// Set by the constructors; build a new ray rather than changing it. Need not be unit length: `t`
    /// is then in units of its length.
    pub direction: Vec3,
    pub t_min: f32,
    pub t_max: f32,
    inv_direction: Vec3,
    /// `inv_direction * FAR_SLACK`, for the far planes.
    inv_direction_far: Vec3,
    /// Per axis, the index in a node's `[min.x, min.y, min.z, _, max.x, max.y, max.z, _]` of the near
    /// plane (`min` for a non-negative direction, `max` for a negative one, `-0.0` included) and the far
    /// plane.
    near: [usize; 3],
    far: [usize; 3],
}

/// Slack on the far distance of a box, `1 + 2 * gamma(3)` (PBRT, Ize 2013): the rounding of the slab
/// test can then never cull a box that a watertight triangle test would hit.
const FAR_SLACK: f32 = 1.0 + 2.0 * (3.0 * f32::EPSILON * 0.5) / (1.0 - 3.0 * f32::EPSILON * 0.5);

impl Ray {
    /// A ray over `[0, +inf]`.
    pub fn new(origin: Vec3, direction: Vec3) -> Self {
        Self::with_range(origin, direction, 0.0, f32::INFINITY)
    }

    /// A ray over `[t_min, t_max]`.
    pub fn with_range(origin: Vec3, direction: Vec3, t_min: f32, t_max: f32) -> Self {
        let inv_direction = direction.recip();
        let octant = [
            direction.x.is_sign_negative() as usize,
            direction.y.is_sign_negative() as usize,
            direction.z.is_sign_negative() as usize,
        ];
        Self {
            origin,
            direction,
            t_min,
            t_max,
            inv_direction,
            inv_direction_far: inv_direction * FAR_SLACK,
            near: [octant[0] * 4, 1 + octant[1] * 4, 2 + octant[2] * 4],
            far: [
                (1 - octant[0]) * 4,
                1 + (1 - octant[1]) * 4,
                2 + (1 - octant[2]) * 4,
            ],
        }
    }

    /// `1 / direction`, `±inf` for zero components.
    pub fn inv_direction(&self) -> Vec3 {
        self.inv_direction
    }

    /// `1 / direction` widened by `1 + 2 gamma(3)`, for the far planes of boxes.
    pub fn inv_direction_far(&self) -> Vec3 {
        self.inv_direction_far
    }

    /// Per axis, 1 when the direction's sign bit is set (negative, including `-0.0`), else 0.
    pub fn octant(&self) -> [usize; 3] {
        self.near.map(|i| i / 4)
    }

    /// The axis (0, 1, 2) along which the direction is largest in magnitude, the first of equals (the
    /// watertight triangle test's `kz`). Written with `&` rather than `&&`, so the compiler may select
    /// rather than branch (the wide traversal dispatches on the result anyway).
    #[inline(always)]
    pub(crate) fn dominant_axis(&self) -> usize {
        let a = self.direction.abs();
        let x = (a.x >= a.y) & (a.x >= a.z);
        let y = a.y >= a.z;
        if x {
            0
        } else {
            2 - y as usize
        }
    }

    /// The point at distance parameter `t`.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.direction * t
    }

    /// True when every query on this ray is well defined: finite origin, finite non-zero direction, and a
    /// `t` range that is not NaN. Queries on other rays report a miss; batch front-ends reject them.
    #[inline]
    pub fn is_valid(&self) -> bool {
        // Every query pays this once: on vector registers (one compare per condition for all three
        // components), and `&` rather than `&&`, so no branch per test.
        let (o, d) = (Vec3A::from(self.origin), Vec3A::from(self.direction));
        let finite = o.abs().cmplt(Vec3A::INFINITY) & d.abs().cmplt(Vec3A::INFINITY);
        finite.all() & d.cmpne(Vec3A::ZERO).any() & !(self.t_min.is_nan() | self.t_max.is_nan())
    }

    /// The octant as a mask: bit `a` set when the direction's component `a` has its sign bit set
    /// (as [`Ray::octant`]).
    #[inline(always)]
    pub(crate) fn octant_mask(&self) -> usize {
        Vec3A::from(self.direction).is_negative_bitmask() as usize
    }

    /// Entry and exit distances of the ray through a box, clipped to `[t_min, t_max]`, or `None`.
    /// The exit distance is conservative (see [`Ray::slab`]).
    #[inline]
    pub fn intersect_aabb(&self, b: &Aabb) -> Option<(f32, f32)> {
        let [x0, y0, z0] = b.min.to_array();
        let [x1, y1, z1] = b.max.to_array();
        self.slab(&[x0, y0, z0, 0.0, x1, y1, z1, 0.0], self.t_max)
    }

    /// The slab test on bounds laid out as `[min.x, min.y, min.z, _, max.x, max.y, max.z, _]` (the layout
    /// of a BVH node), culling at `t_far_limit` (the closest hit so far).
    ///
    /// Returns the clipped `(t_near, t_far)`; only meaningful for a ray that [`Ray::is_valid`] accepts.
    /// The exit distance is widened by `1 + 2 gamma(3)` so that rounding never culls a box that holds a
    /// hit. A slab whose plane holds the origin of a ray parallel to it gives `0 * inf = NaN`, which
    /// `max_num` and `min_num` drop: the ray counts as inside that slab.
    #[inline(always)]
    pub fn slab(&self, b: &[f32; 8], t_far_limit: f32) -> Option<(f32, f32)> {
        let o = self.origin;
        let (inv, inv_far) = (self.inv_direction, self.inv_direction_far);
        let (n, f) = (self.near, self.far);
        // `& 7` proves the indices in range, so no bounds checks are emitted.
        let tx0 = (b[n[0] & 7] - o.x) * inv.x;
        let ty0 = (b[n[1] & 7] - o.y) * inv.y;
        let tz0 = (b[n[2] & 7] - o.z) * inv.z;
        let tx1 = (b[f[0] & 7] - o.x) * inv_far.x;
        let ty1 = (b[f[1] & 7] - o.y) * inv_far.y;
        let tz1 = (b[f[2] & 7] - o.z) * inv_far.z;
        let t_near = max_num(tx0, max_num(ty0, max_num(tz0, self.t_min)));
        let t_far = min_num(tx1, min_num(ty1, min_num(tz1, t_far_limit)));
        if t_near <= t_far {
            Some((t_near, t_far))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb {
        Aabb::new(Vec3::ZERO, Vec3::ONE)
    }

    #[test]
    fn zero_and_negative_zero_components() {
        for dz in [0.0f32, -0.0] {
            // Parallel to the z planes, inside the z slab: hits.
            let r = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::new(1.0, 0.0, dz));
            assert_eq!(r.intersect_aabb(&unit()).map(|t| t.0), Some(1.0), "dz={dz}");
            // Parallel, outside the z slab: misses.
            let r = Ray::new(Vec3::new(-1.0, 0.5, 1.5), Vec3::new(1.0, 0.0, dz));
            assert_eq!(r.intersect_aabb(&unit()), None);
            // Parallel and exactly on a z plane: the box is closed, so it hits.
            for z in [0.0, 1.0] {
                let r = Ray::new(Vec3::new(-1.0, 0.5, z), Vec3::new(1.0, 0.0, dz));
                assert!(r.intersect_aabb(&unit()).is_some(), "z={z} dz={dz}");
            }
        }
        assert_eq!(
            Ray::new(Vec3::ZERO, Vec3::new(1.0, -0.0, 0.0)).octant(),
            [0, 1, 0]
        );
    }

    #[test]
    fn axis_parallel_rays_all_directions() {
        let b = unit();
        let c = Vec3::splat(0.5);
        for axis in 0..3 {
            for sign in [1.0f32, -1.0] {
                let mut d = Vec3::ZERO;
                d[axis] = sign;
                let r = Ray::new(c - d * 2.0, d);
                let (t0, t1) = r.intersect_aabb(&b).expect("hit");
                assert_eq!(t0, 1.5);
                assert!((t1 - 2.5).abs() < 1e-5);
            }
        }
    }

    #[test]
    fn origin_inside_box_starts_at_t_min() {
        let r = Ray::new(Vec3::splat(0.5), Vec3::new(0.3, -0.2, 0.9).normalize());
        let (t0, t1) = r.intersect_aabb(&unit()).unwrap();
        assert_eq!(t0, 0.0);
        assert!(t1 > 0.0);
    }

    #[test]
    fn t_range_clips() {
        let r = Ray::with_range(Vec3::new(0.5, 0.5, -1.0), Vec3::Z, 0.0, 0.5);
        assert_eq!(r.intersect_aabb(&unit()), None);
        let r = Ray::with_range(Vec3::new(0.5, 0.5, -1.0), Vec3::Z, 3.0, 10.0);
        assert_eq!(r.intersect_aabb(&unit()), None);
        let behind = Ray::new(Vec3::new(0.5, 0.5, 2.0), Vec3::Z);
        assert_eq!(behind.intersect_aabb(&unit()), None);
    }

    #[test]
    fn nan_and_zero_directions_are_invalid_and_miss() {
        let nan = Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 1.0));
        assert!(!nan.is_valid());
        assert!(!Ray::with_range(Vec3::ZERO, Vec3::X, f32::NAN, 1.0).is_valid());
        assert!(!Ray::new(Vec3::new(f32::INFINITY, 0.0, 0.0), Vec3::X).is_valid());
        assert!(!Ray::new(Vec3::ZERO, Vec3::ZERO).is_valid());
        assert!(Ray::new(Vec3::ZERO, Vec3::X).is_valid());
    }

    #[test]
    fn validity_edge_cases() {
        // Finite however large (a sum of the components would overflow), infinite `t` limits.
        assert!(Ray::new(Vec3::splat(3e38), Vec3::new(3e38, -3e38, 0.0)).is_valid());
        assert!(Ray::with_range(Vec3::ZERO, -Vec3::Z, f32::NEG_INFINITY, f32::INFINITY).is_valid());
        assert!(Ray::new(Vec3::ZERO, Vec3::new(-0.0, 0.0, 1e-30)).is_valid());
        assert!(!Ray::new(Vec3::ZERO, Vec3::new(-0.0, 0.0, -0.0)).is_valid());
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for axis in 0..3 {
                let mut v = Vec3::X;
                v[axis] = bad;
                assert!(!Ray::new(v, Vec3::X).is_valid(), "origin {v}");
                assert!(!Ray::new(Vec3::ZERO, v).is_valid(), "direction {v}");
            }
        }
        assert!(!Ray::with_range(Vec3::ZERO, Vec3::X, 0.0, f32::NAN).is_valid());
    }

    /// The first axis of largest magnitude (the watertight test's choice, spelt as an `if` chain
    /// here), on ties, zeros and signs.
    #[test]
    fn dominant_axis_is_the_first_of_the_largest() {
        let reference = |d: Vec3| {
            let a = d.abs();
            if a.x >= a.y && a.x >= a.z {
                0
            } else if a.y >= a.z {
                1
            } else {
                2
            }
        };
        let mut rng = crate::test_rng::TestRng(3);
        let values = [0.0, -0.0, 1.0, -1.0, 0.5, -2.0];
        for x in values {
            for y in values {
                for z in values {
                    let d = Vec3::new(x, y, z);
                    assert_eq!(Ray::new(Vec3::ZERO, d).dominant_axis(), reference(d), "{d}");
                }
            }
        }
        for _ in 0..10_000 {
            let d = rng.vec3();
            let ray = Ray::new(Vec3::ZERO, d);
            assert_eq!(ray.dominant_axis(), reference(d), "{d}");
            let octant = ray.octant();
            assert_eq!(
                ray.octant_mask(),
                octant[0] | octant[1] << 1 | octant[2] << 2
            );
        }
    }

    #[test]
    fn huge_and_tiny_coordinates() {
        let big = Aabb::new(Vec3::splat(1e30), Vec3::splat(2e30));
        let r = Ray::new(Vec3::new(1.5e30, 1.5e30, 0.0), Vec3::Z);
        let (t0, _) = r.intersect_aabb(&big).unwrap();
        assert_eq!(t0, 1e30);
        let tiny = Aabb::new(Vec3::splat(1e-30), Vec3::splat(2e-30));
        let r = Ray::new(Vec3::new(1.5e-30, 1.5e-30, 0.0), Vec3::Z);
        assert!(r.intersect_aabb(&tiny).is_some());
    }
}
