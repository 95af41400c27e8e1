//! Proximity queries on a triangle mesh: closest point, nearest triangles, triangles in a sphere, and
//! intersecting triangle pairs with another mesh or within the mesh.
//!
//! Degenerate triangles, stored as NaN by [`MeshBvh`], measure as NaN and are never returned: the
//! queries see only triangles of nonzero area.
//!
//! The closest-point queries walk a tree of their own, built on the first such query and dropped by
//! [`MeshBvh::refit`]: the triangles eight to a block with their barycentric rows precomputed, under
//! 8-wide nodes with a box and a bounding cylinder per child, searched with SIMD bounds and a
//! branch-free SIMD triangle distance (see `wide/point.rs`). The other queries walk the canonical tree.

use glam::{Affine3A, Vec3};

use super::MeshBvh;
use crate::build::morton::morton30;
use crate::geometry::{
    closest_point_on_triangle, triangles_intersect, Sphere, TriangleFeature, TrianglePoint,
};
use crate::parallel;
use crate::query::search_limit;
use crate::wide::SimdPath;

/// Points per run of [`MeshBvh::map_in_morton_order`]: enough to amortise the scheduling, and a
/// thousand runs for a million points, so that two threads share the work evenly.
const MORTON_RUN: usize = 1024;

/// The point of a mesh closest to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    /// The point on the surface.
    pub point: Vec3,
    /// Its distance from the query point.
    pub distance: f32,
    /// The triangle's index in the mesh.
    pub prim: u32,
    /// Barycentrics: `point = (1 - u - v) * v0 + u * v1 + v * v2` of the triangle's corners.
    pub u: f32,
    pub v: f32,
    /// The corner, edge or face of the triangle that `point` lies on.
    pub feature: TriangleFeature,
}

impl MeshBvh {
    /// The closest point of the mesh to `point`; `None` for an empty mesh (or one of degenerate
    /// triangles only) and for a NaN or infinite `point`.
    ///
    /// When several triangles are equally close (the point is nearest to a shared edge or vertex),
    /// any one of them may be reported; the choice is fixed by the tree.
    ///
    /// Distances are compared squared in `f32`, so coordinates and distances should lie between about
    /// `1e-18` and `1e18` in magnitude, where their squares neither underflow nor overflow.
    ///
    /// The first closest-point query builds the search tree these queries share (about half a second
    /// for a million triangles; [`MeshBvh::closest_point_tree_bytes`] tells its size). The SIMD path is
    /// the mesh's ([`MeshBvh::simd`], detected for the `Bvh2` layout); every path gives the same
    /// result.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// let c = bvh.closest_point(Vec3::new(0.25, 0.25, 2.0)).unwrap();
    /// assert_eq!((c.point, c.distance, c.prim), (Vec3::new(0.25, 0.25, 0.0), 2.0, 0));
    /// assert!(bvh.closest_point(Vec3::NAN).is_none());
    /// ```
    #[inline]
    pub fn closest_point(&self, point: Vec3) -> Option<ClosestPoint> {
        self.closest_point_within(point, f32::INFINITY)
    }

    /// [`MeshBvh::closest_point`] among the points within `max_distance` (inclusive) of `point`;
    /// `None` when there is none, or when `max_distance` is negative or NaN. A small radius makes the
    /// query faster: whole subtrees are skipped from the start.
    #[inline]
    pub fn closest_point_within(&self, point: Vec3, max_distance: f32) -> Option<ClosestPoint> {
        self.closest_point_from(point, max_distance, &mut None)
    }

    /// [`MeshBvh::closest_point_within`], the search starting from the closest-point tree's block
    /// `hint` (the answer's block for a point nearby, which it then holds): the same answer, found
    /// with a small radius from the start.
    fn closest_point_from(
        &self,
        point: Vec3,
        max_distance: f32,
        hint: &mut Option<usize>,
    ) -> Option<ClosestPoint> {
        let limit = search_limit(point, max_distance)?;
        let (d2, prim, c) = match self.point_tree() {
            Some(tree) => {
                let simd = self.simd().unwrap_or_else(SimdPath::detect);
                let f = tree.closest_triangle(point, limit, simd, *hint)?;
                *hint = Some(f.block);
                (f.distance_squared, f.prim, f.point)
            }
            None => self.closest_on_canonical_tree(point, max_distance)?,
        };
        Some(ClosestPoint {
            point: c.point,
            distance: d2.sqrt(),
            prim,
            u: c.u,
            v: c.v,
            feature: c.feature,
        })
    }

    /// The closest triangle by the canonical tree (the `Bvh2` layout's path, and the reference the
    /// wide layouts' SIMD search is tested against): squared distance, triangle, closest point.
    fn closest_on_canonical_tree(
        &self,
        point: Vec3,
        max_distance: f32,
    ) -> Option<(f32, u32, TrianglePoint)> {
        let (d2, (prim, c)) =
            self.bvh()
                .closest_primitive(point, max_distance, |slot, id, _| {
                    let c = closest_point_on_triangle(point, &self.triangle_at_slot(slot));
                    Some(((point - c.point).length_squared(), (id, c)))
                })?;
        Some((d2, prim, c))
    }

    /// Bytes of the closest-point queries' own tree (nodes and triangle blocks: 134 per triangle on
    /// dragon), or 0 before the first closest-point query has built it.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// assert_eq!(bvh.closest_point_tree_bytes(), 0);
    /// bvh.closest_point(Vec3::Z);
    /// assert!(bvh.closest_point_tree_bytes() > 0);
    /// ```
    pub fn closest_point_tree_bytes(&self) -> usize {
        self.built_point_tree().map_or(0, |t| t.bytes())
    }

    /// [`MeshBvh::closest_point`] of every point, in parallel (with the `parallel` feature). The
    /// points are queried in Morton order, so that neighbouring queries share the tree's cache lines
    /// (twice as fast on scattered points), and the results are put back in input order; each result
    /// is exactly that of [`MeshBvh::closest_point`], whatever the thread count.
    pub fn closest_points(&self, points: &[Vec3]) -> Vec<Option<ClosestPoint>> {
        self.closest_points_within(points, f32::INFINITY)
    }

    /// [`MeshBvh::closest_points`] within `max_distance`: each result is exactly that of
    /// [`MeshBvh::closest_point_within`].
    pub fn closest_points_within(
        &self,
        points: &[Vec3],
        max_distance: f32,
    ) -> Vec<Option<ClosestPoint>> {
        // Each query starts from the block of the one before it in Morton order, usually next to
        // its own answer.
        self.map_in_morton_order(points, |run| {
            let mut hint = None;
            run.map(|p| self.closest_point_from(p, max_distance, &mut hint))
                .collect()
        })
    }

    /// `query` of every point, run in the Morton order of the points within the tree's box, returned in
    /// input order: `query` gets runs of consecutive points in that order and answers each in turn.
    fn map_in_morton_order<R: Send + Sync + Copy>(
        &self,
        points: &[Vec3],
        query: impl Fn(&mut dyn Iterator<Item = Vec3>) -> Vec<R> + Sync,
    ) -> Vec<R> {
        let root = match self.bvh().nodes().first() {
            Some(root) if points.len() <= u32::MAX as usize => root,
            _ => {
                let runs =
                    parallel::map_chunks(points, MORTON_RUN, |run| query(&mut run.iter().copied()));
                return runs.into_iter().flatten().collect();
            }
        };
        // Code in the high half, index in the low half: sorting the words sorts by code, stably.
        let codes = morton30(points, &root.bounds());
        let mut order: Vec<u64> = codes
            .iter()
            .enumerate()
            .map(|(i, &c)| (c as u64) << 32 | i as u64)
            .collect();
        parallel::sort_unstable(&mut order);
        let runs = parallel::map_chunks(&order, MORTON_RUN, |run| {
            query(&mut run.iter().map(|&w| points[w as u32 as usize]))
        });
        // Each point's place in Morton order, then the results gathered in parallel: the one serial
        // pass writes 4-byte places, not whole results.
        let mut place = vec![0u32; points.len()];
        for (k, &w) in order.iter().enumerate() {
            place[w as u32 as usize] = k as u32;
        }
        parallel::map_indices(points.len(), MORTON_RUN, |i| {
            let k = place[i] as usize;
            runs[k / MORTON_RUN][k % MORTON_RUN]
        })
    }

    /// The `k` triangles nearest to `point`, by the distance of their closest points, as
    /// `(distance, triangle)` sorted by distance then triangle index. Fewer when the mesh has fewer
    /// non-degenerate triangles; empty for a NaN or infinite point.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// let tri = |x: f32| [Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.5, 0.0, 0.0), Vec3::new(x, 0.5, 0.0)];
    /// let positions: Vec<Vec3> = (0..10).flat_map(|i| tri(i as f32)).collect();
    /// let indices = (0..10).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    /// let bvh = MeshBvh::new(&TriangleMesh::new(positions, indices).unwrap(), &BuildConfig::default()).unwrap();
    /// let near = bvh.nearest_triangles(Vec3::new(4.2, 0.0, 0.0), 2);
    /// assert_eq!(near.iter().map(|n| n.1).collect::<Vec<_>>(), [4, 3]);
    /// ```
    pub fn nearest_triangles(&self, point: Vec3, k: usize) -> Vec<(f32, u32)> {
        let mut near = self
            .bvh()
            .nearest_primitives(point, k, f32::INFINITY, |slot, _, _| {
                let c = closest_point_on_triangle(point, &self.triangle_at_slot(slot));
                Some((point - c.point).length_squared())
            });
        for n in &mut near {
            n.0 = n.0.sqrt();
        }
        near
    }

    /// The triangles that share a point with the closed ball `sphere`, ascending; empty for an
    /// invalid sphere (see [`Sphere`]).
    ///
    /// ```
    /// use boxwood::{geometry::Sphere, BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// assert_eq!(bvh.triangles_in_sphere(&Sphere::new(Vec3::new(0.5, 0.5, 0.5), 0.5)), [0]);
    /// assert!(bvh.triangles_in_sphere(&Sphere::new(Vec3::new(0.5, 0.5, 0.5), 0.4)).is_empty());
    /// ```
    pub fn triangles_in_sphere(&self, sphere: &Sphere) -> Vec<u32> {
        self.bvh().overlapping(sphere, |slot, _| {
            let c = closest_point_on_triangle(sphere.center, &self.triangle_at_slot(slot));
            (sphere.center - c.point).length_squared() <= sphere.radius * sphere.radius
        })
    }

    /// The pairs `(triangle of self, triangle of other)` that intersect (touching counts; see
    /// [`triangles_intersect`]) once `other` is placed by `transform`, which maps `other`'s
    /// coordinates into this mesh's. Sorted. Mesh-vs-mesh contact: the candidates come from both
    /// trees at once, the test runs on `other`'s triangles mapped by `transform`.
    ///
    /// ```
    /// use boxwood::{glam::Affine3A, BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// let mesh = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// let upright = Affine3A::from_rotation_x(std::f32::consts::FRAC_PI_2) * Affine3A::from_translation(Vec3::new(0.1, -0.5, 0.0));
    /// assert_eq!(bvh.intersecting_triangle_pairs(&bvh, &upright), [(0, 0)]);
    /// let away = Affine3A::from_translation(Vec3::Z);
    /// assert!(bvh.intersecting_triangle_pairs(&bvh, &away).is_empty());
    /// ```
    pub fn intersecting_triangle_pairs(
        &self,
        other: &MeshBvh,
        transform: &Affine3A,
    ) -> Vec<(u32, u32)> {
        self.bvh()
            .pairs_with(other.bvh(), transform, |(sa, _), (sb, _)| {
                let placed = other
                    .triangle_at_slot(sb)
                    .map(|p| transform.transform_point3(p));
                triangles_intersect(&self.triangle_at_slot(sa), &placed)
            })
    }

    /// The pairs `(i, j)`, `i < j`, of triangles of this mesh that intersect, sorted. Neighbours always
    /// touch; with `skip_neighbours`, pairs that share a corner (the same position) are left out, which
    /// leaves the pairs that cut through each other or touch elsewhere.
    ///
    /// ```
    /// use boxwood::{BuildConfig, MeshBvh, TriangleMesh, Vec3};
    /// // Two triangles sharing an edge, and one that pierces both.
    /// let positions = vec![
    ///     Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0),
    ///     Vec3::new(0.4, 0.4, -1.0), Vec3::new(0.6, 0.6, -1.0), Vec3::new(0.5, 0.5, 1.0),
    /// ];
    /// let mesh = TriangleMesh::new(positions, vec![[0, 1, 2], [1, 3, 2], [4, 5, 6]]).unwrap();
    /// let bvh = MeshBvh::new(&mesh, &BuildConfig::default()).unwrap();
    /// assert_eq!(bvh.self_intersecting_triangle_pairs(false), [(0, 1), (0, 2), (1, 2)]);
    /// assert_eq!(bvh.self_intersecting_triangle_pairs(true), [(0, 2), (1, 2)]);
    /// ```
    pub fn self_intersecting_triangle_pairs(&self, skip_neighbours: bool) -> Vec<(u32, u32)> {
        self.bvh().self_pairs(|(sa, _), (sb, _)| {
            let (a, b) = (&self.triangle_at_slot(sa), &self.triangle_at_slot(sb));
            let neighbours = skip_neighbours && a.iter().any(|p| b.contains(p));
            !neighbours && triangles_intersect(a, b)
        })
    }
}
