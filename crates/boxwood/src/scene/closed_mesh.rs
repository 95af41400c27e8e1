//! Signed distance and inside tests for closed meshes.
//!
//! The sign comes from the angle-weighted pseudo-normal at the closest point (Bærentzen and Aanæs,
//! *Signed distance computation using the angle weighted pseudonormal*, 2005): the face normal when the
//! closest point is inside a face, the sum of the two face normals at an edge, and at a vertex the
//! normals of the faces around it weighted by their angles there. For a closed, consistently oriented
//! mesh, `p - closest` points along that normal's side exactly when `p` is outside. Unlike counting
//! ray crossings, this needs no second traversal and has no trouble with rays through edges or
//! vertices: it costs one closest-point query and one dot product.

use std::collections::HashMap;

use glam::Vec3;

use super::MeshBvh;
use crate::geometry::{is_degenerate, TriangleFeature};
use crate::{BuildConfig, Error, TriangleMesh};

/// A closed triangle mesh ready for signed-distance and inside queries.
///
/// Sign convention: **negative inside**, positive outside, as in most SDF literature (trimesh's
/// `signed_distance` uses the opposite sign: positive inside).
///
/// ```
/// use boxwood::{scene::ClosedMesh, BuildConfig, TriangleMesh, Vec3};
/// // A tetrahedron.
/// let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
/// let mesh = TriangleMesh::new(positions, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).unwrap();
/// let closed = ClosedMesh::new(&mesh, &BuildConfig::default()).unwrap();
/// assert!(closed.contains(Vec3::splat(0.1)));
/// assert!((closed.signed_distance(Vec3::splat(0.1)).unwrap() + 0.1).abs() < 1e-6);
/// assert_eq!(closed.signed_distance(Vec3::new(0.0, 0.0, -2.0)), Some(2.0));
/// // An open mesh is refused.
/// let open = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
/// assert!(ClosedMesh::new(&open, &BuildConfig::default()).is_err());
/// ```
#[derive(Clone, Debug)]
pub struct ClosedMesh {
    bvh: MeshBvh,
    corners: Vec<[u32; 3]>,
    face_normals: Vec<Vec3>,
    /// Per triangle, edge `k` (corners `k`, `k + 1`): the sum of the unit normals of both faces.
    edge_normals: Vec<[Vec3; 3]>,
    vertex_normals: Vec<Vec3>,
    /// +1 for outward-facing triangles (positive volume), -1 for inward ones.
    orientation: f32,
}

impl ClosedMesh {
    /// Builds the BVH and the pseudo-normals. Fails with [`Error::NotClosed`] unless every edge of a
    /// triangle with three distinct corners is used by exactly one other such triangle, in the opposite
    /// direction (closed, manifold, consistently oriented). Either orientation works: the sign follows
    /// the enclosed volume.
    ///
    /// Degenerate (zero-area) triangles count for the closedness check but add no normal; near an edge
    /// whose other face is degenerate the sign rests on the one face that has a normal.
    pub fn new(mesh: &TriangleMesh, config: &BuildConfig) -> Result<Self, Error> {
        Self::with_bvh(mesh, || MeshBvh::new(mesh, config))
    }

    /// [`ClosedMesh::new`] over a BVH already built over `mesh` (in any layout), which it keeps:
    /// no second build. An error when `bvh` covers a different number of triangles than `mesh` has.
    ///
    /// ```
    /// use boxwood::{scene::ClosedMesh, BuildConfig, Layout, MeshBvh, TriangleMesh, Vec3};
    /// let positions = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    /// let mesh = TriangleMesh::new(positions, vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).unwrap();
    /// let bvh = MeshBvh::with_layout(&mesh, &BuildConfig::default(), Layout::Bvh2).unwrap();
    /// let closed = ClosedMesh::from_mesh_bvh(&mesh, bvh.clone()).unwrap();
    /// assert_eq!(closed.mesh_bvh().layout(), Layout::Bvh2);
    /// assert!(closed.contains(Vec3::splat(0.1)));
    /// // A BVH over another mesh is refused.
    /// let one = TriangleMesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
    /// assert!(ClosedMesh::from_mesh_bvh(&one, bvh).is_err());
    /// ```
    pub fn from_mesh_bvh(mesh: &TriangleMesh, bvh: MeshBvh) -> Result<Self, Error> {
        if bvh.triangle_count() != mesh.triangle_count() {
            return Err(Error::PrimitiveCountMismatch {
                primitives: bvh.triangle_count(),
                triangles: mesh.triangle_count(),
            });
        }
        Self::with_bvh(mesh, || Ok(bvh))
    }

    /// The closedness check and the pseudo-normals, then `bvh` (only once the mesh passed).
    fn with_bvh(
        mesh: &TriangleMesh,
        bvh: impl FnOnce() -> Result<MeshBvh, Error>,
    ) -> Result<Self, Error> {
        let corners = mesh.indices().to_vec();
        let distinct = |t: &[u32; 3]| t[0] != t[1] && t[1] != t[2] && t[2] != t[0];
        let mut across: HashMap<(u32, u32), u32> = HashMap::with_capacity(corners.len() * 3);
        for (i, t) in corners.iter().enumerate().filter(|(_, t)| distinct(t)) {
            for k in 0..3 {
                let edge = (t[k], t[(k + 1) % 3]);
                if across.insert(edge, i as u32).is_some() {
                    return Err(Error::NotClosed {
                        edge: [edge.0, edge.1],
                        reason: "used twice in the same direction",
                    });
                }
            }
        }
        let face_normals: Vec<Vec3> = (0..mesh.triangle_count())
            .map(|i| {
                let tri = mesh.triangle(i);
                if is_degenerate(tri) {
                    Vec3::ZERO
                } else {
                    (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize_or_zero()
                }
            })
            .collect();
        let mut edge_normals = vec![[Vec3::ZERO; 3]; corners.len()];
        let mut vertex_normals = vec![Vec3::ZERO; mesh.vertex_count()];
        let mut volume = 0.0f64;
        for (i, t) in corners.iter().enumerate().filter(|(_, t)| distinct(t)) {
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                let Some(&other) = across.get(&(b, a)) else {
                    return Err(Error::NotClosed {
                        edge: [a, b],
                        reason: "has no opposite triangle",
                    });
                };
                edge_normals[i][k] = face_normals[i] + face_normals[other as usize];
            }
            let tri = mesh.triangle(i);
            for k in 0..3 {
                let (e1, e2) = (tri[(k + 1) % 3] - tri[k], tri[(k + 2) % 3] - tri[k]);
                vertex_normals[t[k] as usize] += face_normals[i] * e1.angle_between(e2);
            }
            let [p, q, r] = tri.map(|v| v.as_dvec3());
            volume += p.dot(q.cross(r));
        }
        Ok(Self {
            bvh: bvh()?,
            corners,
            face_normals,
            edge_normals,
            vertex_normals,
            orientation: if volume < 0.0 { -1.0 } else { 1.0 },
        })
    }

    pub fn mesh_bvh(&self) -> &MeshBvh {
        &self.bvh
    }

    /// The distance to the surface, negative inside; `None` for a NaN or infinite point or a mesh
    /// without a triangle of nonzero area. Points on the surface (within rounding) may get either sign.
    pub fn signed_distance(&self, point: Vec3) -> Option<f32> {
        let c = self.bvh.closest_point(point)?;
        let t = c.prim as usize;
        let normal = match c.feature {
            TriangleFeature::Face => self.face_normals[t],
            TriangleFeature::Edge(k) => self.edge_normals[t][k as usize],
            TriangleFeature::Vertex(k) => self.vertex_normals[self.corners[t][k as usize] as usize],
        };
        let outside = (point - c.point).dot(normal) * self.orientation >= 0.0;
        Some(if outside { c.distance } else { -c.distance })
    }

    /// True when `point` is strictly inside the mesh (negative signed distance); false for invalid
    /// points.
    pub fn contains(&self, point: Vec3) -> bool {
        self.signed_distance(point).is_some_and(|d| d < 0.0)
    }

    /// [`ClosedMesh::signed_distance`] of every point, in parallel (with the `parallel` feature);
    /// independent of the thread count.
    pub fn signed_distances(&self, points: &[Vec3]) -> Vec<Option<f32>> {
        crate::parallel::map(points, |&p| self.signed_distance(p))
    }
}
