//! The triangle-mesh accelerator: a BVH with its triangles copied into BVH order.

use std::sync::OnceLock;

use glam::Vec3;

use super::canonical::CanonicalTree;
use super::tree_cost::{area_of, TreeCost};
use super::Layout;
use crate::geometry::{intersect_triangle_along, is_degenerate, TriangleHit, WatertightRay};
use crate::layout::Soa2;
use crate::query::Traverse;
use crate::wide::{Bvh4, Bvh8, PointTree, SimdPath, PACKET_SIZE};
use crate::{Aabb, BuildConfig, Bvh, Error, Ray, TriangleMesh};

/// A ray hit on a triangle mesh: distance, barycentrics (`(1 - u - v) * v0 + u * v1 + v * v2`) and the
/// triangle's index in the mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
}

impl Hit {
    fn new(h: TriangleHit, prim: u32) -> Self {
        Self {
            t: h.t,
            u: h.u,
            v: h.v,
            prim,
        }
    }
}

/// A triangle mesh ready for ray queries.
///
/// It keeps the canonical tree (for [`MeshBvh::bvh`] and [`MeshBvh::refit`]) and one traversal
/// [`Layout`] with its own copy of the triangles: in BVH order for `Bvh2` (a leaf reads one contiguous
/// run of memory), in SoA blocks of four for the wide layouts. Degenerate (zero-area) triangles keep
/// their slot but their corners are stored as NaN, which the watertight test never hits: no test on the
/// hot path.
///
/// ```
/// use boxwood::{BuildConfig, MeshBvh, Ray, TriangleMesh, Vec3};
/// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
/// let ray = Ray::new(Vec3::new(0.1, 0.1, 1.0), -Vec3::Z);
/// assert_eq!(bvh.intersect(&ray).map(|h| h.prim), Some(0));
/// assert!(bvh.occluded(&ray));
/// ```
#[derive(Clone, Debug)]
pub struct MeshBvh {
    /// The canonical tree; with a wide layout its refit waits for a query that reads it.
    canonical: CanonicalTree,
    /// The same tree in the layout the queries traverse.
    traversal: Traversal,
    /// For the wide layouts: where the triangle of each canonical slot lives in the blocks
    /// (`packet * 4 + lane`), for the queries that walk the canonical tree (closest point, every hit,
    /// mesh against mesh). Empty for `Bvh2`, whose triangles are in slot order already.
    slot_lanes: Vec<u32>,
    /// The closest-point queries' own tree, built on first use (see `scene/proximity.rs`).
    point_tree: OnceLock<Option<Box<PointTree<POINT_TREE_WIDTH>>>>,
}

/// The closest-point tree's node width.
pub(super) const POINT_TREE_WIDTH: usize = 8;

/// The layouts' data: only what the chosen one needs.
#[derive(Clone, Debug)]
enum Traversal {
    Bvh2 {
        soa: Soa2,
        triangles: Vec<[Vec3; 3]>,
    },
    Bvh4(Bvh4),
    Bvh8(Bvh8),
}

impl Traversal {
    fn new(mesh: &TriangleMesh, bvh: &Bvh, layout: Layout) -> Result<Self, Error> {
        Ok(match layout.resolve() {
            Layout::Bvh4 => Traversal::Bvh4(Bvh4::from_bvh(bvh, mesh)?),
            Layout::Bvh8 | Layout::Auto => Traversal::Bvh8(Bvh8::from_bvh(bvh, mesh)?),
            Layout::Bvh2 => Traversal::Bvh2 {
                soa: Soa2::from_bvh(bvh),
                triangles: triangles_in_order(mesh, bvh),
            },
        })
    }
}

impl Traversal {
    fn slot_lanes(&self, bvh: &Bvh) -> Vec<u32> {
        match self {
            Traversal::Bvh2 { .. } => Vec::new(),
            Traversal::Bvh4(w) => w.slot_lanes(bvh),
            Traversal::Bvh8(w) => w.slot_lanes(bvh),
        }
    }
}

impl MeshBvh {
    /// Builds the BVH over the mesh's triangles, in the [`Layout::Auto`] layout.
    pub fn new(mesh: &TriangleMesh, config: &BuildConfig) -> Result<Self, Error> {
        Self::with_layout(mesh, config, Layout::Auto)
    }

    /// Builds the BVH over the mesh's triangles and converts it to `layout`. The wide layouts run the
    /// SIMD path of [`SimdPath::from_env`] (an error when `BOXWOOD_SIMD` names a path this CPU lacks).
    ///
    /// ```
    /// use boxwood::{BuildConfig, Layout, MeshBvh, Ray, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let ray = Ray::new(Vec3::new(0.1, 0.1, 1.0), -Vec3::Z);
    /// for layout in Layout::ALL {
    ///     let bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), layout).unwrap();
    ///     assert_eq!(bvh.layout(), layout.resolve());
    ///     assert_eq!(bvh.intersect(&ray).map(|h| h.prim), Some(0));
    /// }
    /// ```
    pub fn with_layout(
        mesh: &TriangleMesh,
        config: &BuildConfig,
        layout: Layout,
    ) -> Result<Self, Error> {
        let bvh = Bvh::build(&mesh.triangle_bounds(), config)?;
        Self::from_bvh_with_layout(mesh, bvh, layout)
    }

    /// Wraps a BVH built over `mesh`'s triangle boxes by any builder, in the [`Layout::Auto`] layout; an
    /// error when the BVH covers a different number of primitives than the mesh has triangles.
    pub fn from_bvh(mesh: &TriangleMesh, bvh: Bvh) -> Result<Self, Error> {
        Self::from_bvh_with_layout(mesh, bvh, Layout::Auto)
    }

    /// [`MeshBvh::from_bvh`] in the given layout.
    pub fn from_bvh_with_layout(
        mesh: &TriangleMesh,
        bvh: Bvh,
        layout: Layout,
    ) -> Result<Self, Error> {
        if bvh.primitive_count() != mesh.triangle_count() {
            return Err(Error::PrimitiveCountMismatch {
                primitives: bvh.primitive_count(),
                triangles: mesh.triangle_count(),
            });
        }
        let traversal = Traversal::new(mesh, &bvh, layout)?;
        Ok(Self {
            slot_lanes: traversal.slot_lanes(&bvh),
            traversal,
            canonical: CanonicalTree::new(bvh),
            point_tree: OnceLock::new(),
        })
    }

    /// The concrete layout the queries traverse (never [`Layout::Auto`]).
    pub fn layout(&self) -> Layout {
        match self.traversal {
            Traversal::Bvh2 { .. } => Layout::Bvh2,
            Traversal::Bvh4(_) => Layout::Bvh4,
            Traversal::Bvh8(_) => Layout::Bvh8,
        }
    }

    /// The SIMD path of a wide layout; `None` for `Bvh2`, whose step is always SSE on x86-64.
    pub fn simd(&self) -> Option<SimdPath> {
        match &self.traversal {
            Traversal::Bvh2 { .. } => None,
            Traversal::Bvh4(w) => Some(w.simd()),
            Traversal::Bvh8(w) => Some(w.simd()),
        }
    }

    /// Forces the SIMD path of a wide layout (every path gives the same results; tests and CI compare
    /// them). An error, changing nothing, when this CPU lacks the path; `Bvh2` ignores it.
    pub fn set_simd(&mut self, path: SimdPath) -> Result<(), Error> {
        match &mut self.traversal {
            Traversal::Bvh2 { .. } => path.checked().map(|_| ()),
            Traversal::Bvh4(w) => w.set_simd(path),
            Traversal::Bvh8(w) => w.set_simd(path),
        }
    }

    /// Follows moved vertices: refits the tree to `mesh` (the same triangles with new positions; see
    /// [`Bvh::refit`]) and the traversal layout with it: new triangle copies and boxes, in place. The tree keeps its
    /// shape, so queries stay exact but may slow down as the mesh moves away from the one built over.
    ///
    /// Fails, changing nothing, when `mesh` has another number of triangles.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, Ray, TriangleMesh, Vec3};
    /// let at = |z: f32| {
    ///     let corners = [Vec3::ZERO, Vec3::X, Vec3::Y].map(|p| p + Vec3::Z * z);
    ///     TriangleMesh::new(corners.to_vec(), vec![[0, 1, 2]]).unwrap()
    /// };
    /// let mut bvh = MeshBvh::new(&at(0.0), &BuildConfig::default()).unwrap();
    /// bvh.refit(&at(5.0)).unwrap();
    /// let hit = bvh.intersect(&Ray::new(Vec3::new(0.1, 0.1, -1.0), Vec3::Z)).unwrap();
    /// assert!((hit.t - 6.0).abs() < 1e-5); // the triangle moved from z = 0 to z = 5
    /// ```
    pub fn refit(&mut self, mesh: &TriangleMesh) -> Result<(), Error> {
        self.refit_measured(mesh).map(|_| ())
    }

    /// [`MeshBvh::refit`], returning the cost of the refitted tree the queries traverse (see
    /// [`MeshBvh::cost`]). The wide layouts refit their own nodes and blocks straight from the mesh and
    /// leave the canonical tree to be refitted when a query first reads it.
    pub(crate) fn refit_measured(&mut self, mesh: &TriangleMesh) -> Result<TreeCost, Error> {
        if mesh.triangle_count() != self.triangle_count() {
            return Err(Error::PrimitiveCountMismatch {
                primitives: self.triangle_count(),
                triangles: mesh.triangle_count(),
            });
        }
        self.point_tree = OnceLock::new();
        // The shape is unchanged: the wide trees refit in place, the slot index stays.
        Ok(match &mut self.traversal {
            Traversal::Bvh2 { soa, triangles } => {
                let boxes = mesh.triangle_bounds();
                let bvh = self.canonical.fresh_mut();
                bvh.refit(&boxes)?;
                *soa = Soa2::from_bvh(bvh);
                *triangles = triangles_in_order(mesh, bvh);
                TreeCost::of_binary(bvh, &boxes)
            }
            Traversal::Bvh4(w) => w.refit(mesh, self.canonical.defer_refit()),
            Traversal::Bvh8(w) => w.refit(mesh, self.canonical.defer_refit()),
        })
    }

    /// The SAH cost of the tree the queries traverse (the canonical tree for `Bvh2`, the wide tree
    /// otherwise) and the area of `boxes`, its triangles' boxes.
    pub(crate) fn cost(&self, boxes: &[Aabb]) -> TreeCost {
        match &self.traversal {
            Traversal::Bvh2 { .. } => TreeCost::of_binary(self.bvh(), boxes),
            Traversal::Bvh4(w) => TreeCost {
                tree: w.sah_cost(),
                triangles: area_of(boxes),
            },
            Traversal::Bvh8(w) => TreeCost {
                tree: w.sah_cost(),
                triangles: area_of(boxes),
            },
        }
    }

    /// The canonical tree (refitted first if a wide layout's refit left it stale).
    pub fn bvh(&self) -> &Bvh {
        self.canonical.get(|boxes, slot| {
            let lane = self.slot_lanes[slot];
            match &self.traversal {
                Traversal::Bvh4(w) => w.triangle_box(boxes, lane),
                Traversal::Bvh8(w) => w.triangle_box(boxes, lane),
                Traversal::Bvh2 { .. } => unreachable!("Bvh2 refits its canonical tree at once"),
            }
        })
    }

    /// The corners of the triangle at `slot` of the canonical tree (triangle
    /// `bvh().prim_indices()[slot]`), NaN for a degenerate one.
    #[inline]
    pub(crate) fn triangle_at_slot(&self, slot: u32) -> [Vec3; 3] {
        match &self.traversal {
            Traversal::Bvh2 { triangles, .. } => triangles[slot as usize],
            Traversal::Bvh4(w) => w.triangle_at(self.slot_lanes[slot as usize]),
            Traversal::Bvh8(w) => w.triangle_at(self.slot_lanes[slot as usize]),
        }
    }

    /// The closest-point tree, built on the first call (`None` where it cannot be built, which
    /// leaves the closest-point queries on the canonical tree).
    pub(super) fn point_tree(&self) -> Option<&PointTree<POINT_TREE_WIDTH>> {
        self.point_tree
            .get_or_init(|| {
                PointTree::new(self.bvh(), |slot| self.triangle_at_slot(slot))
                    .ok()
                    .map(Box::new)
            })
            .as_deref()
    }

    /// The closest-point tree when a query has built it.
    pub(super) fn built_point_tree(&self) -> Option<&PointTree<POINT_TREE_WIDTH>> {
        self.point_tree.get().and_then(Option::as_deref)
    }

    /// Visits every triangle of every leaf the ray reaches, as `visit(prim, corners)`, which returns
    /// whether to stop and the distance limit to cull with: for queries in other files of this module.
    /// The wide layouts walk the canonical tree.
    #[inline]
    pub(super) fn for_each_candidate(
        &self,
        ray: &Ray,
        mut visit: impl FnMut(u32, &[Vec3; 3]) -> (bool, f32),
    ) {
        match &self.traversal {
            Traversal::Bvh2 { soa, triangles } => {
                soa.traverse(ray, |slot, id| visit(id, &triangles[slot as usize]))
            }
            _ => self
                .bvh()
                .traverse(ray, |slot, id| visit(id, &self.triangle_at_slot(slot))),
        }
    }

    pub fn triangle_count(&self) -> usize {
        self.canonical.primitive_count()
    }

    /// Bytes of the trees (canonical and traversal layout), the triangle copies and, for the wide
    /// layouts, the slot index of the canonical-tree queries.
    pub fn bytes(&self) -> usize {
        self.bvh().stats().bytes
            + self.layout_bytes()
            + std::mem::size_of_val(self.slot_lanes.as_slice())
    }

    /// Bytes of the traversal layout alone (its nodes and triangle copies), without the canonical tree.
    pub fn layout_bytes(&self) -> usize {
        match &self.traversal {
            Traversal::Bvh2 { soa, triangles } => {
                soa.bytes() + std::mem::size_of_val(triangles.as_slice())
            }
            Traversal::Bvh4(w) => w.bytes(),
            Traversal::Bvh8(w) => w.bytes(),
        }
    }

    /// The closest hit at a distance strictly between `ray.t_min` and `ray.t_max` (both faces count);
    /// `None` on a miss or an invalid ray.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let (soa, triangles) = match &self.traversal {
            Traversal::Bvh2 { soa, triangles } => (soa, triangles),
            Traversal::Bvh4(w) => return w.intersect(ray).map(|(h, prim)| Hit::new(h, prim)),
            Traversal::Bvh8(w) => return w.intersect(ray).map(|(h, prim)| Hit::new(h, prim)),
        };
        intersect_bvh2(soa, triangles, ray).map(|(hit, _)| hit)
    }

    /// [`MeshBvh::intersect`] with the unit geometric normal of the triangle hit, `(v1 - v0) x (v2 -
    /// v0)` normalised (the mesh's winding, not turned towards the ray). The corners come from the
    /// tree's own copy of the triangle, which the hit has just brought into cache, rather than from the
    /// mesh, where they lie at random: the normal costs a few nanoseconds, not a cache miss or four.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, Ray, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// let (hit, normal) = bvh
    ///     .intersect_with_normal(&Ray::new(Vec3::new(0.2, 0.2, -1.0), Vec3::Z))
    ///     .unwrap();
    /// assert_eq!((hit.prim, normal), (0, Vec3::Z));
    /// ```
    #[inline]
    pub fn intersect_with_normal(&self, ray: &Ray) -> Option<(Hit, Vec3)> {
        let (hit, [a, b, c]) = match &self.traversal {
            Traversal::Bvh2 { soa, triangles } => {
                let (hit, slot) = intersect_bvh2(soa, triangles, ray)?;
                (hit, triangles[slot as usize])
            }
            Traversal::Bvh4(w) => {
                let (h, lane) = w.intersect_lane(ray)?;
                (Hit::new(h, w.prim_at(lane)), w.triangle_at(lane))
            }
            Traversal::Bvh8(w) => {
                let (h, lane) = w.intersect_lane(ray)?;
                (Hit::new(h, w.prim_at(lane)), w.triangle_at(lane))
            }
        };
        Some((hit, (b - a).cross(c - a).normalize_or_zero()))
    }

    /// True when any triangle is hit strictly between `ray.t_min` and `ray.t_max`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let (soa, triangles) = match &self.traversal {
            Traversal::Bvh2 { soa, triangles } => (soa, triangles),
            Traversal::Bvh4(w) => return w.occluded(ray),
            Traversal::Bvh8(w) => return w.occluded(ray),
        };
        let wray = WatertightRay::new(ray);
        match wray.kz {
            0 => occluded_along::<0>(soa, triangles, ray, &wray),
            1 => occluded_along::<1>(soa, triangles, ray, &wray),
            _ => occluded_along::<2>(soa, triangles, ray, &wray),
        }
    }
}

impl MeshBvh {
    /// [`MeshBvh::intersect`] for every ray, on this thread, in packets: on the wide layouts each run of
    /// [`PACKET_SIZE`] consecutive rays that [`MeshBvh::is_packet_coherent`] accepts (camera rays in
    /// scanline or tile order, rays from one point toward a small region) is traced together, any
    /// other run ray by ray; `Bvh2` traces ray by ray. Opt-in: packets win on meshes of large
    /// triangles (crytek_sponza, bunny) and lose on fine ones (dragon), see docs/BENCHMARKS.md, so
    /// [`MeshBvh::intersect_batch`] stays on single rays until a measured rule picks per chunk.
    ///
    /// The results are [`MeshBvh::intersect`]'s: the same `t` bit for bit, and the same triangle, `u`
    /// and `v` unless two triangles are hit at exactly the same `t` (a ray through a shared edge or
    /// vertex), where the order of the visits picks one of them.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, Ray, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// // A row of 64 camera rays from one eye.
    /// let eye = Vec3::new(0.5, 0.3, 2.0);
    /// let rays: Vec<Ray> = (0..64)
    ///     .map(|i| Ray::new(eye, Vec3::new(-0.2 + i as f32 / 1000.0, -0.1, -1.0)))
    ///     .collect();
    /// assert!(bvh.is_packet_coherent(&rays));
    /// let mut hits = vec![None; rays.len()];
    /// bvh.intersect_coherent(&rays, &mut hits);
    /// for (ray, hit) in rays.iter().zip(&hits) {
    ///     assert_eq!(*hit, bvh.intersect(ray));
    /// }
    /// assert!(hits.iter().all(Option::is_some));
    /// ```
    pub fn intersect_coherent(&self, rays: &[Ray], out: &mut [Option<Hit>]) {
        assert_eq!(rays.len(), out.len(), "one output per ray");
        let mut wide_hits = [None; PACKET_SIZE];
        for (rays, out) in rays.chunks(PACKET_SIZE).zip(out.chunks_mut(PACKET_SIZE)) {
            let wide_hits = &mut wide_hits[..rays.len()];
            match &self.traversal {
                Traversal::Bvh2 { .. } => {
                    for (ray, o) in rays.iter().zip(out) {
                        *o = self.intersect(ray);
                    }
                    continue;
                }
                Traversal::Bvh4(w) => w.intersect_coherent(rays, wide_hits),
                Traversal::Bvh8(w) => w.intersect_coherent(rays, wide_hits),
            }
            for (o, h) in out.iter_mut().zip(wide_hits.iter()) {
                *o = h.map(|(h, prim)| Hit::new(h, prim));
            }
        }
    }

    /// [`MeshBvh::occluded`] for every ray, on this thread, in packets as
    /// [`MeshBvh::intersect_coherent`] (each ray of a packet stops at its first hit, the packet when all
    /// have); the same answers ray by ray.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn occluded_coherent(&self, rays: &[Ray], out: &mut [bool]) {
        match &self.traversal {
            Traversal::Bvh2 { .. } => {
                assert_eq!(rays.len(), out.len(), "one output per ray");
                for (ray, o) in rays.iter().zip(out) {
                    *o = self.occluded(ray);
                }
            }
            Traversal::Bvh4(w) => w.occluded_coherent(rays, out),
            Traversal::Bvh8(w) => w.occluded_coherent(rays, out),
        }
    }

    /// True when [`MeshBvh::intersect_coherent`] would trace `rays` (1 to [`PACKET_SIZE`]) as one
    /// packet: a wide layout, valid rays with the same direction sign on every axis, directions within
    /// about 10 degrees of the first ray's and origins within a quarter of the mesh's box.
    pub fn is_packet_coherent(&self, rays: &[Ray]) -> bool {
        match &self.traversal {
            Traversal::Bvh2 { .. } => false,
            Traversal::Bvh4(w) => w.is_packet_coherent(rays),
            Traversal::Bvh8(w) => w.is_packet_coherent(rays),
        }
    }
}

/// The closest hit in the `Bvh2` layout, and the slot of the triangle hit in `triangles`.
#[inline]
fn intersect_bvh2(soa: &Soa2, triangles: &[[Vec3; 3]], ray: &Ray) -> Option<(Hit, u32)> {
    let wray = WatertightRay::new(ray);
    match wray.kz {
        0 => intersect_along::<0>(soa, triangles, ray, &wray),
        1 => intersect_along::<1>(soa, triangles, ray, &wray),
        _ => intersect_along::<2>(soa, triangles, ray, &wray),
    }
}

/// `Bvh2` traversal with the triangle test specialised for the ray's dominant axis.
#[inline(always)]
fn intersect_along<const KZ: usize>(
    soa: &Soa2,
    triangles: &[[Vec3; 3]],
    ray: &Ray,
    wray: &WatertightRay,
) -> Option<(Hit, u32)> {
    let t_min = ray.t_min;
    soa.closest_hit(ray, |slot, id, t_max| {
        let h = intersect_triangle_along::<KZ>(wray, &triangles[slot as usize], t_min, t_max)?;
        Some((h.t, (Hit::new(h, id), slot)))
    })
    .map(|(_, hit)| hit)
}

#[inline(always)]
fn occluded_along<const KZ: usize>(
    soa: &Soa2,
    triangles: &[[Vec3; 3]],
    ray: &Ray,
    wray: &WatertightRay,
) -> bool {
    let (t_min, t_max) = (ray.t_min, ray.t_max);
    soa.any_hit(ray, |slot, _| {
        intersect_triangle_along::<KZ>(wray, &triangles[slot as usize], t_min, t_max).is_some()
    })
}

/// The mesh's triangles in BVH order, degenerate ones as NaN (which the triangle test never hits).
fn triangles_in_order(mesh: &TriangleMesh, bvh: &Bvh) -> Vec<[Vec3; 3]> {
    bvh.prim_indices()
        .iter()
        .map(|&id| {
            let tri = mesh.triangle(id as usize);
            if is_degenerate(tri) {
                [Vec3::NAN; 3]
            } else {
                tri
            }
        })
        .collect()
}
