//! [`WideBvh`]'s many-ray queries: rays grouped [`PACKET_SIZE`] at a time, each coherent group traced as
//! one packet (`packet_traverse.rs`) on the tree's SIMD path, the others one by one.

use super::lanes::{Lanes, Scalar, Width};
use super::packet_traverse::{any_packet, closest_packet};
use super::ray_packet::{RayPacket, PACKET_SIZE};
use super::simd::SimdPath;
use super::tree::WideBvh;
use crate::geometry::TriangleHit;
use crate::{Aabb, Ray};

#[allow(private_bounds)]
impl<const W: usize, const P: usize> WideBvh<W, P>
where
    Width<W>: Lanes<W>,
    Width<P>: Lanes<P>,
{
    /// [`WideBvh::intersect`] for every ray, into `out`: each run of [`PACKET_SIZE`] consecutive rays
    /// that [`WideBvh::is_packet_coherent`] accepts is traced as one packet, any other run one ray at a
    /// time. The results are those of [`WideBvh::intersect`] ray by ray: the same `t` bit for bit, and
    /// the same triangle, `u` and `v` unless two triangles are hit at exactly the same `t` (then either
    /// may be reported, as the visiting order decides).
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    ///
    /// ```
    /// use boxwood::wide::Bvh8;
    /// use boxwood::{BuildConfig, Bvh, Ray, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = Bvh::build(&mesh.triangle_bounds(), &BuildConfig::default()).unwrap();
    /// let wide = Bvh8::from_bvh(&bvh, &mesh).unwrap();
    /// // An 8 x 8 tile of parallel rays looking down at a corner of the triangle.
    /// let rays: Vec<Ray> = (0..64)
    ///     .map(|i| Vec3::new((i % 8) as f32 / 64.0, (i / 8) as f32 / 64.0, 1.0))
    ///     .map(|o| Ray::new(o, -Vec3::Z))
    ///     .collect();
    /// assert!(wide.is_packet_coherent(&rays));
    /// let mut hits = vec![None; rays.len()];
    /// wide.intersect_coherent(&rays, &mut hits);
    /// for (ray, hit) in rays.iter().zip(&hits) {
    ///     assert_eq!(*hit, wide.intersect(ray));
    /// }
    /// ```
    pub fn intersect_coherent(&self, rays: &[Ray], out: &mut [Option<(TriangleHit, u32)>]) {
        assert_eq!(rays.len(), out.len(), "one output per ray");
        let scene = self.root_bounds();
        let mut packet = RayPacket::empty();
        for (rays, out) in rays.chunks(PACKET_SIZE).zip(out.chunks_mut(PACKET_SIZE)) {
            if packet.load(rays, &scene) {
                self.closest_packet(&mut packet, out);
            } else {
                for (ray, o) in rays.iter().zip(out) {
                    *o = self.intersect(ray);
                }
            }
        }
    }

    /// [`WideBvh::occluded`] for every ray, into `out`, in packets as [`WideBvh::intersect_coherent`];
    /// the same answers ray by ray.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn occluded_coherent(&self, rays: &[Ray], out: &mut [bool]) {
        assert_eq!(rays.len(), out.len(), "one output per ray");
        let scene = self.root_bounds();
        let mut packet = RayPacket::empty();
        for (rays, out) in rays.chunks(PACKET_SIZE).zip(out.chunks_mut(PACKET_SIZE)) {
            if packet.load(rays, &scene) {
                self.any_packet(&mut packet, out);
            } else {
                for (ray, o) in rays.iter().zip(out) {
                    *o = self.occluded(ray);
                }
            }
        }
    }

    /// True when `rays` would be traced as one packet: 1 to [`PACKET_SIZE`] valid rays whose directions
    /// have the same sign on every axis, within about 10 degrees of the first ray's, with origins no further
    /// apart than a quarter of the tree's box. Other rays are faster one by one.
    pub fn is_packet_coherent(&self, rays: &[Ray]) -> bool {
        !self.nodes.is_empty() && RayPacket::empty().load(rays, &self.root_bounds())
    }

    /// The box of the whole tree (empty for an empty mesh).
    fn root_bounds(&self) -> Aabb {
        self.nodes.first().map_or(Aabb::EMPTY, |root| {
            (0..W).fold(Aabb::EMPTY, |b, lane| b.union(&root.lane_bounds(lane)))
        })
    }

    fn closest_packet(&self, packet: &mut RayPacket, out: &mut [Option<(TriangleHit, u32)>]) {
        let (n, b, d) = (&self.nodes[..], &self.packets[..], self.depth());
        // SAFETY: `self.simd()` passed `SimdPath::checked` (or `from_env`, which checks too).
        unsafe {
            match self.simd() {
                SimdPath::Scalar => closest_packet::<Scalar, Scalar, W, P>(n, b, d, packet, out),
                SimdPath::Sse => closest_packet::<Sse<W>, Sse<P>, W, P>(n, b, d, packet, out),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => x86::closest_avx2(n, b, d, packet, out),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => x86::closest_avx512(n, b, d, packet, out),
                #[cfg(not(target_arch = "x86_64"))]
                _ => closest_packet::<Scalar, Scalar, W, P>(n, b, d, packet, out),
            }
        }
    }

    fn any_packet(&self, packet: &mut RayPacket, out: &mut [bool]) {
        let (n, b, d) = (&self.nodes[..], &self.packets[..], self.depth());
        // SAFETY: as in `closest_packet`.
        unsafe {
            match self.simd() {
                SimdPath::Scalar => any_packet::<Scalar, Scalar, W, P>(n, b, d, packet, out),
                SimdPath::Sse => any_packet::<Sse<W>, Sse<P>, W, P>(n, b, d, packet, out),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx2 => x86::any_avx2(n, b, d, packet, out),
                #[cfg(target_arch = "x86_64")]
                SimdPath::Avx512 => x86::any_avx512(n, b, d, packet, out),
                #[cfg(not(target_arch = "x86_64"))]
                _ => any_packet::<Scalar, Scalar, W, P>(n, b, d, packet, out),
            }
        }
    }
}

type Sse<const W: usize> = <Width<W> as Lanes<W>>::Sse;

/// The packet entry points of the paths beyond the x86-64 baseline, each compiled for its features.
#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::*;
    use crate::wide::node::WideNode;
    use crate::wide::packet::TriPacket;

    type Avx2Lanes<const W: usize> = <Width<W> as Lanes<W>>::Avx2;
    type Avx512Lanes<const W: usize> = <Width<W> as Lanes<W>>::Avx512;

    macro_rules! packet_entry_point {
        ($name:ident, $features:literal, $lanes:ident, $query:ident, $out:ty) => {
            #[target_feature(enable = $features)]
            pub(super) unsafe fn $name<const W: usize, const P: usize>(
                nodes: &[WideNode<W>],
                blocks: &[TriPacket<P>],
                depth: u32,
                packet: &mut RayPacket,
                out: &mut [$out],
            ) where
                Width<W>: Lanes<W>,
                Width<P>: Lanes<P>,
            {
                $query::<$lanes<W>, $lanes<P>, W, P>(nodes, blocks, depth, packet, out)
            }
        };
    }

    packet_entry_point!(
        closest_avx2,
        "avx2,fma",
        Avx2Lanes,
        closest_packet,
        Option<(TriangleHit, u32)>
    );
    packet_entry_point!(any_avx2, "avx2,fma", Avx2Lanes, any_packet, bool);
    packet_entry_point!(
        closest_avx512,
        "avx2,fma,avx512f,avx512vl",
        Avx512Lanes,
        closest_packet,
        Option<(TriangleHit, u32)>
    );
    packet_entry_point!(
        any_avx512,
        "avx2,fma,avx512f,avx512vl",
        Avx512Lanes,
        any_packet,
        bool
    );
}
