//! A packet of up to [`PACKET_SIZE`] coherent rays: each ray's own slab constants in SoA order (so one
//! vector op tests several rays against a box), and interval bounds over the whole packet (so one vector
//! op tests the whole packet against several boxes), plus the rule that says when rays are coherent
//! enough to be traced together.

use glam::{Vec3, Vec3A};

use super::lanes::Simd;
use crate::geometry::WatertightRay;
use crate::{Aabb, Ray};

/// Rays traced together at most: 64, one bit each in a `u64` mask.
pub const PACKET_SIZE: usize = 64;

/// The smallest squared cosine of the angle between a ray's direction and the first ray's: beyond
/// about 10 degrees the interval bounds are too loose to cull much and single rays are faster (64
/// pixels of a 1024-pixel row of a 44-degree camera span under 3 degrees). Squared, so the test takes
/// no square root: `dot(d, d0)^2 >= MIN_COS2 |d|^2 |d0|^2` with `dot(d, d0) > 0`.
const MIN_COS2: f32 = 0.97;

/// The largest extent, per axis, of the packet's origins, as a fraction of the scene box's largest
/// extent: the bounds of rays from scattered surface points enclose most of the scene.
const MAX_ORIGIN_SPREAD: f32 = 1.0 / 4.0;

/// The packet: per-ray constants (lanes past `len` never pass a test) and the packet's bounds. One
/// is filled in place for each run of rays ([`RayPacket::load`]), so nothing of its 6 KiB is copied.
pub(crate) struct RayPacket {
    pub len: usize,
    pub origin: [[f32; PACKET_SIZE]; 3],
    pub inv: [[f32; PACKET_SIZE]; 3],
    pub inv_far: [[f32; PACKET_SIZE]; 3],
    pub t_min: [f32; PACKET_SIZE],
    /// Each ray's limit: its `t_max`, then its closest hit so far.
    pub t_max: [f32; PACKET_SIZE],
    /// Each ray's constants for the triangle test, and the same in columns (`sx`, `sy`, `sz`) with the
    /// rays of each dominant axis ([`WatertightRay::kz`]) as masks, for tests of several rays at once.
    pub watertight: [WatertightRay; PACKET_SIZE],
    pub shear: [[f32; PACKET_SIZE]; 3],
    pub kz_lanes: [u64; 3],
    /// Per axis, the row of a node holding the near and the far plane (the same for every ray).
    pub near: [usize; 3],
    pub far: [usize; 3],
    /// Per axis, the origin bound that gives the smallest near distance (the largest origin for a
    /// positive direction) and the one that gives the largest far distance.
    origin_near: [f32; 3],
    origin_far: [f32; 3],
    inv_bounds: [[f32; 2]; 3],
    inv_far_bounds: [[f32; 2]; 3],
    t_min_low: f32,
}

impl RayPacket {
    /// A packet of no rays, to [`RayPacket::load`] rays into.
    pub fn empty() -> Box<Self> {
        let none = WatertightRay::new(&Ray::new(Vec3::ZERO, Vec3::Z));
        Box::new(Self {
            len: 0,
            origin: [[0.0; PACKET_SIZE]; 3],
            inv: [[1.0; PACKET_SIZE]; 3],
            inv_far: [[1.0; PACKET_SIZE]; 3],
            t_min: [f32::INFINITY; PACKET_SIZE],
            t_max: [f32::NEG_INFINITY; PACKET_SIZE],
            watertight: [none; PACKET_SIZE],
            shear: [[1.0; PACKET_SIZE]; 3],
            kz_lanes: [0; 3],
            near: [0, 1, 2],
            far: [3, 4, 5],
            origin_near: [0.0; 3],
            origin_far: [0.0; 3],
            inv_bounds: [[0.0; 2]; 3],
            inv_far_bounds: [[0.0; 2]; 3],
            t_min_low: f32::INFINITY,
        })
    }

    /// Loads `rays` when they can be traced as one packet over a scene whose box is `scene`, and says
    /// whether they can: 1 to [`PACKET_SIZE`] valid rays with the same direction sign on every axis
    /// (so all enter a box through the same planes), directions within about 10 degrees of the first
    /// ray's ([`MIN_COS2`]) and origins within [`MAX_ORIGIN_SPREAD`] of the scene. A refused packet
    /// holds garbage.
    pub fn load(&mut self, rays: &[Ray], scene: &Aabb) -> bool {
        let Some(first) = rays.first() else {
            return false;
        };
        if rays.len() > PACKET_SIZE {
            return false;
        }
        let signs = first.direction.is_negative_bitmask();
        let (d0, d0_len2) = (first.direction, first.direction.length_squared());
        // Running bounds in `Vec3A` registers (one `minps` or `maxps` each; the values are never NaN,
        // and `Aabb::grow` on `Vec3` took about 50 instructions per ray).
        let start = |v: Vec3| (Vec3A::from(v), Vec3A::from(v));
        let grow = |(lo, hi): &mut (Vec3A, Vec3A), v: Vec3| {
            let v = Vec3A::from(v);
            (*lo, *hi) = (lo.min(v), hi.max(v));
        };
        let mut origins = start(first.origin);
        let (mut inv, mut inv_far) = (
            start(first.inv_direction()),
            start(first.inv_direction_far()),
        );
        let mut t_min_low = f32::INFINITY;
        self.kz_lanes = [0; 3];
        for (i, ray) in rays.iter().enumerate() {
            let (d, cos) = (ray.direction, ray.direction.dot(d0));
            if !ray.is_valid()
                || d.is_negative_bitmask() != signs
                || cos * cos < MIN_COS2 * d.length_squared() * d0_len2
            {
                return false;
            }
            let (i_near, i_far) = (ray.inv_direction(), ray.inv_direction_far());
            grow(&mut origins, ray.origin);
            grow(&mut inv, i_near);
            grow(&mut inv_far, i_far);
            for axis in 0..3 {
                self.origin[axis][i] = ray.origin[axis];
                self.inv[axis][i] = i_near[axis];
                self.inv_far[axis][i] = i_far[axis];
            }
            self.t_min[i] = ray.t_min;
            self.t_max[i] = ray.t_max;
            t_min_low = t_min_low.min(ray.t_min);
            let w = WatertightRay::new(ray);
            self.watertight[i] = w;
            [self.shear[0][i], self.shear[1][i], self.shear[2][i]] = [w.sx, w.sy, w.sz];
            self.kz_lanes[w.kz] |= 1 << i;
        }
        let bounds = |(lo, hi): (Vec3A, Vec3A)| Aabb::new(lo.into(), hi.into());
        let (origins, inv, inv_far) = (bounds(origins), bounds(inv), bounds(inv_far));
        if origins.extent().max_element() > MAX_ORIGIN_SPREAD * scene.extent().max_element() {
            return false;
        }
        // Unused lanes: a box test gives `t_near = +inf > t_far = -inf`.
        for i in rays.len()..PACKET_SIZE {
            for axis in 0..3 {
                (
                    self.origin[axis][i],
                    self.inv[axis][i],
                    self.inv_far[axis][i],
                ) = (0.0, 1.0, 1.0);
            }
            (self.t_min[i], self.t_max[i]) = (f32::INFINITY, f32::NEG_INFINITY);
        }
        self.len = rays.len();
        self.t_min_low = t_min_low;
        for axis in 0..3 {
            let negative = ((signs >> axis) & 1) as usize;
            self.near[axis] = axis + 3 * negative;
            self.far[axis] = axis + 3 * (1 - negative);
            self.inv_bounds[axis] = [inv.min[axis], inv.max[axis]];
            self.inv_far_bounds[axis] = [inv_far.min[axis], inv_far.max[axis]];
            (self.origin_near[axis], self.origin_far[axis]) = if negative == 0 {
                (origins.max[axis], origins.min[axis])
            } else {
                (origins.min[axis], origins.max[axis])
            };
        }
        true
    }

    /// The largest limit of the rays, `W` at a time: no box beyond it can hold their hits (the unused
    /// lanes' limit is `-inf`). Called after every leaf that shrank a limit, so in vector registers: a
    /// loop over the rays took a tenth of a camera packet's time on crytek_sponza.
    ///
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn t_max_high<S: Simd<W>, const W: usize>(&self) -> f32 {
        let mut high = ray_lanes::<S, W>(&self.t_max, 0);
        for first in (W..PACKET_SIZE).step_by(W) {
            high = S::max(high, ray_lanes::<S, W>(&self.t_max, first));
        }
        S::store(high).into_iter().fold(f32::NEG_INFINITY, f32::max)
    }

    /// The mask of the lanes in use.
    pub fn lanes(&self) -> u64 {
        if self.len == PACKET_SIZE {
            u64::MAX
        } else {
            (1u64 << self.len) - 1
        }
    }
}

/// The packet's bounds broadcast for the node test.
pub(crate) struct PacketBounds<F> {
    origin_near: [F; 3],
    origin_far: [F; 3],
    inv: [[F; 2]; 3],
    inv_far: [[F; 2]; 3],
    t_min: F,
    neg_inf: F,
    pos_inf: F,
}

impl<F: Copy> PacketBounds<F> {
    /// # Safety
    /// The CPU must support `S`.
    #[inline(always)]
    pub unsafe fn new<S: Simd<W, F = F>, const W: usize>(p: &RayPacket) -> Self {
        Self {
            origin_near: p.origin_near.map(|x| S::splat(x)),
            origin_far: p.origin_far.map(|x| S::splat(x)),
            inv: p.inv_bounds.map(|b| b.map(|x| S::splat(x))),
            inv_far: p.inv_far_bounds.map(|b| b.map(|x| S::splat(x))),
            t_min: S::splat(p.t_min_low),
            neg_inf: S::splat(f32::NEG_INFINITY),
            pos_inf: S::splat(f32::INFINITY),
        }
    }
}

/// The packet against the `W` boxes of a node (`bounds` rows as in [`super::WideNode`]) with interval
/// arithmetic: per lane a lower bound of every ray's entry distance and an upper bound of every ray's
/// exit distance, so a lane is culled only when no ray of the packet passes its own slab test
/// ([`Ray::slab`]) with a limit up to `t_max`.
///
/// Why it is conservative in floating point: all rays share their direction signs, so each ray's near
/// distance is `(plane - origin) * inv` with the same plane, and rounding is monotonic: the origin bound
/// that makes `plane - origin` smallest, times the inverse bound that makes the product smallest, rounds
/// to no more than any ray's own product. A product `0 * inf` (a ray parallel to a slab, its origin on
/// the plane) is NaN, which a ray's own test ignores: here it becomes `-inf` for the entry and `+inf`
/// for the exit bound, no constraint either. Returns the lanes kept and their entry bounds.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn test_node_packet<S: Simd<W>, const W: usize>(
    bounds: &[[f32; W]; 6],
    packet: &PacketBounds<S::F>,
    near: &[usize; 3],
    far: &[usize; 3],
    t_max: f32,
) -> (u32, S::F) {
    // Calls, not closures: a closure would not inherit the entry point's CPU features.
    let t_near = S::max(
        entry_bound::<S, W>(&bounds[near[0]], packet, 0),
        S::max(
            entry_bound::<S, W>(&bounds[near[1]], packet, 1),
            S::max(
                entry_bound::<S, W>(&bounds[near[2]], packet, 2),
                packet.t_min,
            ),
        ),
    );
    let t_far = S::min(
        exit_bound::<S, W>(&bounds[far[0]], packet, 0),
        S::min(
            exit_bound::<S, W>(&bounds[far[1]], packet, 1),
            S::min(
                exit_bound::<S, W>(&bounds[far[2]], packet, 2),
                S::splat(t_max),
            ),
        ),
    );
    (S::le(t_near, t_far), t_near)
}

/// The lower bound of every ray's distance to the near planes `plane` on `axis` (NaN as `-inf`).
#[inline(always)]
unsafe fn entry_bound<S: Simd<W>, const W: usize>(
    plane: &[f32; W],
    packet: &PacketBounds<S::F>,
    axis: usize,
) -> S::F {
    let d = S::sub(S::load(plane), packet.origin_near[axis]);
    let [low, high] = packet.inv[axis];
    S::min(
        S::max(S::mul(d, low), packet.neg_inf),
        S::max(S::mul(d, high), packet.neg_inf),
    )
}

/// The upper bound of every ray's distance to the far planes `plane` on `axis` (NaN as `+inf`).
#[inline(always)]
unsafe fn exit_bound<S: Simd<W>, const W: usize>(
    plane: &[f32; W],
    packet: &PacketBounds<S::F>,
    axis: usize,
) -> S::F {
    let d = S::sub(S::load(plane), packet.origin_far[axis]);
    let [low, high] = packet.inv_far[axis];
    S::max(
        S::min(S::mul(d, low), packet.pos_inf),
        S::min(S::mul(d, high), packet.pos_inf),
    )
}

/// Each ray of `rays` (a mask) against one box with its own slab test, `W` rays per vector op, with the
/// operations of the single-ray node test: the rays that enter the box before their own limit.
///
/// # Safety
/// The CPU must support `S`.
#[inline(always)]
pub(crate) unsafe fn rays_entering<S: Simd<W>, const W: usize>(
    packet: &RayPacket,
    rays: u64,
    b: &Aabb,
) -> u64 {
    let plane = |row: usize| if row < 3 { b.min[row] } else { b.max[row - 3] };
    let (near, far) = (packet.near.map(plane), packet.far.map(plane));
    const { assert!(PACKET_SIZE.is_multiple_of(W)) };
    let mut hit = 0u64;
    for i in 0..PACKET_SIZE / W {
        if (rays >> (i * W)) & ((1u64 << W) - 1) == 0 {
            continue;
        }
        let group = i * W;
        let t_near = S::max(
            ray_distance::<S, W>(near[0], &packet.origin[0], &packet.inv[0], group),
            S::max(
                ray_distance::<S, W>(near[1], &packet.origin[1], &packet.inv[1], group),
                S::max(
                    ray_distance::<S, W>(near[2], &packet.origin[2], &packet.inv[2], group),
                    ray_lanes::<S, W>(&packet.t_min, group),
                ),
            ),
        );
        let t_far = S::min(
            ray_distance::<S, W>(far[0], &packet.origin[0], &packet.inv_far[0], group),
            S::min(
                ray_distance::<S, W>(far[1], &packet.origin[1], &packet.inv_far[1], group),
                S::min(
                    ray_distance::<S, W>(far[2], &packet.origin[2], &packet.inv_far[2], group),
                    ray_lanes::<S, W>(&packet.t_max, group),
                ),
            ),
        );
        hit |= (S::le(t_near, t_far) as u64) << group;
    }
    hit & rays
}

/// The `W` rays from `first` of a per-ray array.
#[inline(always)]
pub(crate) unsafe fn ray_lanes<S: Simd<W>, const W: usize>(
    a: &[f32; PACKET_SIZE],
    first: usize,
) -> S::F {
    debug_assert!(first + W <= PACKET_SIZE);
    // SAFETY: `first + W <= PACKET_SIZE`: the `W` floats lie in the array.
    S::load(&*a.as_ptr().add(first).cast::<[f32; W]>())
}

/// `(plane - origin) * scale` for the `W` rays from `first`, as the single-ray node test computes it.
#[inline(always)]
unsafe fn ray_distance<S: Simd<W>, const W: usize>(
    plane: f32,
    origin: &[f32; PACKET_SIZE],
    scale: &[f32; PACKET_SIZE],
    first: usize,
) -> S::F {
    S::mul(
        S::sub(S::splat(plane), ray_lanes::<S, W>(origin, first)),
        ray_lanes::<S, W>(scale, first),
    )
}
