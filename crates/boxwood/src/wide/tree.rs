//! The wide triangle BVH and the choice of SIMD path for its queries.

use glam::Vec3;

use super::collapse::collapse;
use super::lanes::{Lanes, Scalar, Width};
use super::node::WideNode;
use super::packet::TriPacket;
use super::simd::SimdPath;
use super::traverse;
use crate::geometry::TriangleHit;
use crate::{Bvh, Error, Ray, TriangleMesh};

/// A `W`-wide BVH over a triangle mesh, its leaves blocks of `P` triangles: a converter from the
/// canonical [`Bvh`] that owns its data (nodes and triangle copies; it keeps no reference to the tree
/// or the mesh).
///
/// Queries run the SIMD path chosen when it was built ([`SimdPath::from_env`]) or set by
/// [`WideBvh::set_simd`]; every path gives the same results.
///
/// ```
/// use boxwood::wide::{Bvh8, SimdPath};
/// use boxwood::{BuildConfig, Bvh, Ray, TriangleMesh, Vec3};
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// let bvh = Bvh::build(&mesh.triangle_bounds(), &BuildConfig::default()).unwrap();
/// let mut wide = Bvh8::from_bvh(&bvh, &mesh).unwrap();
/// let ray = Ray::new(Vec3::new(0.25, 0.25, 1.0), -Vec3::Z);
/// for path in SimdPath::available() {
///     wide.set_simd(path).unwrap();
///     let (hit, prim) = wide.intersect(&ray).unwrap();
///     assert_eq!((hit.t, prim), (1.0, 0));
///     assert!(wide.occluded(&ray));
/// }
/// ```
#[derive(Clone, Debug)]
pub struct WideBvh<const W: usize, const P: usize = 4> {
    pub(super) nodes: Vec<WideNode<W>>,
    pub(super) packets: Vec<TriPacket<P>>,
    depth: u32,
    simd: SimdPath,
}

/// 4-wide nodes, blocks of 4 triangles.
pub type Bvh4 = WideBvh<4, 4>;
/// 8-wide nodes, blocks of 4 triangles (as Embree's default BVH8 with Triangle4 leaves).
pub type Bvh8 = WideBvh<8, 4>;

// The bounds only say that `W` and `P` are lane counts with SIMD paths (4 or 8); callers name `Bvh4` or
// `Bvh8` and never see them.
#[allow(private_bounds)]
impl<const W: usize, const P: usize> WideBvh<W, P>
where
    Width<W>: Lanes<W>,
    Width<P>: Lanes<P>,
{
    /// Collapses `bvh`, built over `mesh`'s triangle boxes by any builder. Errors when the tree covers
    /// another number of primitives than the mesh has triangles, or when [`crate::wide::SIMD_ENV`] names a
    /// path this CPU lacks.
    pub fn from_bvh(bvh: &Bvh, mesh: &TriangleMesh) -> Result<Self, Error> {
        if bvh.primitive_count() != mesh.triangle_count() {
            return Err(Error::PrimitiveCountMismatch {
                primitives: bvh.primitive_count(),
                triangles: mesh.triangle_count(),
            });
        }
        let simd = SimdPath::from_env()?;
        let wide = collapse::<W, P>(bvh, mesh);
        Ok(Self {
            nodes: wide.nodes,
            packets: wide.packets,
            depth: wide.depth,
            simd,
        })
    }

    /// Runs the queries on `path` from now on; an error (changing nothing) when this CPU lacks it.
    pub fn set_simd(&mut self, path: SimdPath) -> Result<(), Error> {
        self.simd = path.checked()?;
        Ok(())
    }

    pub fn simd(&self) -> SimdPath {
        self.simd
    }

    /// The nodes, root first (none for an empty mesh).
    pub fn nodes(&self) -> &[WideNode<W>] {
        &self.nodes
    }

    /// The triangle blocks the leaves refer to.
    pub fn packets(&self) -> &[TriPacket<P>] {
        &self.packets
    }

    /// Where each slot of `bvh` (the canonical tree this one was collapsed from) lives: `packet * P +
    /// lane`, so queries that walk the canonical tree can read triangles from the blocks
    /// ([`WideBvh::triangle_at`]) without a second copy of them.
    pub(crate) fn slot_lanes(&self, bvh: &Bvh) -> Vec<u32> {
        let mut slot_of_prim = vec![0u32; bvh.primitive_count()];
        for (slot, &prim) in bvh.prim_indices().iter().enumerate() {
            slot_of_prim[prim as usize] = slot as u32;
        }
        let mut lanes = vec![0u32; bvh.primitive_count()];
        for (p, packet) in self.packets.iter().enumerate() {
            for (lane, &prim) in packet.prims.iter().enumerate().take(packet.len()) {
                lanes[slot_of_prim[prim as usize] as usize] = (p * P + lane) as u32;
            }
        }
        lanes
    }

    /// The corners of the triangle at `packet * P + lane` (NaN for a degenerate one).
    #[inline]
    pub(crate) fn triangle_at(&self, lane: u32) -> [Vec3; 3] {
        let lane = lane as usize;
        self.packets[lane / P].corners_of(lane % P)
    }

    /// Edges from the root to the deepest node.
    pub fn depth(&self) -> u32 {
        self.depth
    }

    /// Bytes of the nodes and the triangle blocks.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.nodes.as_slice())
            + std::mem::size_of_val(self.packets.as_slice())
    }

    /// The closest hit strictly between `ray.t_min` and `ray.t_max` (both faces count) and the mesh
    /// index of the triangle hit; `None` on a miss or an invalid ray.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<(TriangleHit, u32)> {
        let (hit, lane) = self.intersect_lane(ray)?;
        Some((hit, self.prim_at(lane)))
    }

    /// The mesh index of the triangle at block lane `lane` (`packet * P + lane`).
    #[inline]
    pub(crate) fn prim_at(&self, lane: u32) -> u32 {
        let lane = lane as usize;
        self.packets[lane / P].prims[lane % P]
    }

    /// [`WideBvh::intersect`] with the block lane of the triangle hit (`packet * P + lane`) in place
    /// of its mesh index: [`WideBvh::triangle_at`] reads its corners from the block the hit came
    /// from, which is still in cache.
    #[inline]
    pub(crate) fn intersect_lane(&self, ray: &Ray) -> Option<(TriangleHit, u32)> {
        // SAFETY: `self.simd` passed `SimdPath::checked` (or `from_env`, which checks too).
        unsafe {
            match self.simd {
                SimdPath::Scalar => entry::closest_scalar(self, ray),
                SimdPath::Sse => entry::closest_sse(self, ray),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => entry::closest_avx2(self, ray),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => entry::closest_avx512(self, ray),
                #[cfg(not(target_arch = "x86_64"))]
                _ => entry::closest_scalar(self, ray),
            }
        }
    }

    /// True when any triangle is hit strictly between `ray.t_min` and `ray.t_max`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        // SAFETY: as in `intersect`.
        unsafe {
            match self.simd {
                SimdPath::Scalar => entry::any_scalar(self, ray),
                SimdPath::Sse => entry::any_sse(self, ray),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => entry::any_avx2(self, ray),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => entry::any_avx512(self, ray),
                #[cfg(not(target_arch = "x86_64"))]
                _ => entry::any_scalar(self, ray),
            }
        }
    }

    /// The whole closest-hit query on node lanes `NS` and block lanes `TS`: the checks, the ray's
    /// constants, the traversal; the hit's block lane.
    ///
    /// # Safety
    /// The CPU must support `NS` and `TS`.
    #[inline(always)]
    unsafe fn closest<NS: super::lanes::Simd<W>, TS: super::lanes::Simd<P>>(
        &self,
        ray: &Ray,
    ) -> Option<(TriangleHit, u32)> {
        if self.nodes.is_empty() || !ray.is_valid() {
            return None;
        }
        traverse::closest::<NS, TS, W, P>(&self.nodes, &self.packets, self.depth, ray)
    }

    /// The whole any-hit query, as [`WideBvh::closest`].
    ///
    /// # Safety
    /// The CPU must support `NS` and `TS`.
    #[inline(always)]
    unsafe fn any<NS: super::lanes::Simd<W>, TS: super::lanes::Simd<P>>(&self, ray: &Ray) -> bool {
        if self.nodes.is_empty() || !ray.is_valid() {
            return false;
        }
        traverse::any::<NS, TS, W, P>(&self.nodes, &self.packets, self.depth, ray)
    }
}

/// One entry point per (path, query), each the whole query compiled for the path's CPU features, and
/// never inlined into `intersect`/`occluded`: those become a jump to the path, with no frame of their
/// own (a frame that holds the inlined scalar and SSE paths costs every query its prologue, and the
/// ray's constants a round trip through memory).
mod entry {
    use super::*;

    type SseLanes<const W: usize> = <Width<W> as Lanes<W>>::Sse;
    #[cfg(target_arch = "x86_64")]
    type Avx2Lanes<const W: usize> = <Width<W> as Lanes<W>>::Avx2;
    #[cfg(target_arch = "x86_64")]
    type Avx512Lanes<const W: usize> = <Width<W> as Lanes<W>>::Avx512;
    type ScalarLanes<const W: usize> = Scalar;

    macro_rules! entry_point {
        ($name:ident, [$($features:literal)?], $lanes:ident, $query:ident -> $out:ty) => {
            $(#[target_feature(enable = $features)])?
            #[inline(never)]
            pub(super) unsafe fn $name<const W: usize, const P: usize>(
                t: &WideBvh<W, P>,
                ray: &Ray,
            ) -> $out
            where
                Width<W>: Lanes<W>,
                Width<P>: Lanes<P>,
            {
                t.$query::<$lanes<W>, $lanes<P>>(ray)
            }
        };
    }

    type Closest = Option<(TriangleHit, u32)>;
    entry_point!(closest_scalar, [], ScalarLanes, closest -> Closest);
    entry_point!(any_scalar, [], ScalarLanes, any -> bool);
    entry_point!(closest_sse, [], SseLanes, closest -> Closest);
    entry_point!(any_sse, [], SseLanes, any -> bool);
    #[cfg(target_arch = "x86_64")]
    entry_point!(closest_avx2, ["avx2,fma"], Avx2Lanes, closest -> Closest);
    #[cfg(target_arch = "x86_64")]
    entry_point!(any_avx2, ["avx2,fma"], Avx2Lanes, any -> bool);
    #[cfg(target_arch = "x86_64")]
    entry_point!(closest_avx512, ["avx2,fma,avx512f,avx512vl"], Avx512Lanes, closest -> Closest);
    #[cfg(target_arch = "x86_64")]
    entry_point!(any_avx512, ["avx2,fma,avx512f,avx512vl"], Avx512Lanes, any -> bool);
}
