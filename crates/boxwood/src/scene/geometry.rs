//! The bottom level: one BVH per unique geometry (a triangle mesh or custom primitives), and how a
//! deforming mesh's BVH follows it.

use glam::{Affine3A, Vec3};

use super::custom::CustomPrimitives;
use super::{DeformingMeshBvh, Update, UpdatePolicy};
use crate::geometry::{normal_through, winding_normal_through};
use crate::{Aabb, BuildConfig, Bvh, Error, Ray, TriangleMesh};

/// A geometry of a [`Scene`](super::Scene): what instances refer to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct GeometryId(pub(crate) u32);

impl GeometryId {
    /// The geometry's number: its position in the order geometries were added.
    pub fn index(self) -> u32 {
        self.0
    }
}

/// A hit in one BLAS, in its object space.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlasHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub prim: u32,
    /// The custom primitive's normal; unused for triangles, whose normal is computed once, for the
    /// final hit only.
    pub custom_normal: Vec3,
}

/// One bottom-level acceleration structure.
// A scene holds one per geometry, so the triangle variant's size (a whole `MeshBvh`) costs nothing
// worth a box and its indirection on the trace path.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Blas {
    Triangles(TriangleBlas),
    Custom(CustomBlas),
}

pub(crate) struct TriangleBlas {
    bvh: DeformingMeshBvh,
    /// The mesh in its own order: the hit's normal and [`Scene::mesh`](super::Scene::mesh) read it.
    mesh: TriangleMesh,
}

pub(crate) struct CustomBlas {
    bvh: Bvh,
    prims: Box<dyn CustomPrimitives>,
}

impl TriangleBlas {
    pub fn new(mesh: &TriangleMesh, config: &BuildConfig) -> Result<Self, Error> {
        Ok(Self {
            bvh: DeformingMeshBvh::new(mesh, config)?,
            mesh: mesh.clone(),
        })
    }

    pub fn mesh(&self) -> &TriangleMesh {
        &self.mesh
    }

    /// Checks that `policy` can follow `mesh`, before the update is staged.
    pub fn check_update(&self, mesh: &TriangleMesh, policy: UpdatePolicy) -> Result<(), Error> {
        if mesh.triangle_count() >= u32::MAX as usize / 2 {
            return Err(Error::TooLarge {
                count: mesh.triangle_count(),
            });
        }
        self.bvh.check(mesh, policy)
    }

    /// Follows `mesh` as `policy` says (checked by [`TriangleBlas::check_update`]).
    pub fn update(&mut self, mesh: TriangleMesh, policy: UpdatePolicy) -> Result<Update, Error> {
        let update = self.bvh.update(&mesh, policy)?;
        self.mesh = mesh;
        Ok(update)
    }
}

impl CustomBlas {
    pub fn new(
        boxes: &[Aabb],
        prims: Box<dyn CustomPrimitives>,
        config: &BuildConfig,
    ) -> Result<Self, Error> {
        Ok(Self {
            bvh: Bvh::build(boxes, config)?,
            prims,
        })
    }
}

impl Blas {
    /// The object-space box of everything in it (empty for an empty geometry).
    pub fn bounds(&self) -> Aabb {
        let bvh = match self {
            Blas::Triangles(t) => t.bvh.bvh().bvh(),
            Blas::Custom(c) => &c.bvh,
        };
        bvh.nodes()
            .first()
            .map_or(Aabb::EMPTY, |root| root.bounds())
    }

    /// Bytes of the trees, the triangle copies and the mesh kept for normals; a custom geometry's
    /// primitives are the caller's and not counted.
    pub fn bytes(&self) -> usize {
        match self {
            Blas::Triangles(t) => {
                t.bvh.bvh().bytes()
                    + std::mem::size_of_val(t.mesh.positions())
                    + std::mem::size_of_val(t.mesh.indices())
            }
            Blas::Custom(c) => c.bvh.stats().bytes,
        }
    }

    /// The closest hit of an object-space ray.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<BlasHit> {
        match self {
            Blas::Triangles(t) => t.bvh.bvh().intersect(ray).map(|h| BlasHit {
                t: h.t,
                u: h.u,
                v: h.v,
                prim: h.prim,
                custom_normal: Vec3::ZERO,
            }),
            Blas::Custom(c) => c
                .bvh
                .closest_hit(ray, |_, id, t_max| {
                    let h = c.prims.intersect(id, ray, t_max)?;
                    // A callback that strays outside the range would break the closest-hit order.
                    (h.t > ray.t_min && h.t < t_max).then_some((
                        h.t,
                        BlasHit {
                            t: h.t,
                            u: h.u,
                            v: h.v,
                            prim: id,
                            custom_normal: h.normal,
                        },
                    ))
                })
                .map(|(_, hit)| hit),
        }
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        match self {
            Blas::Triangles(t) => t.bvh.bvh().occluded(ray),
            Blas::Custom(c) => c.bvh.any_hit(ray, |_, id| c.prims.occludes(id, ray)),
        }
    }

    /// The world-space unit normal of a hit of this geometry seen through `object_from_world`.
    pub fn world_normal(&self, hit: &BlasHit, object_from_world: &Affine3A) -> Vec3 {
        match self {
            Blas::Triangles(t) => {
                let [a, b, c] = t.mesh.triangle(hit.prim as usize);
                winding_normal_through(object_from_world, (b - a).cross(c - a))
            }
            Blas::Custom(_) => normal_through(object_from_world, hit.custom_normal),
        }
    }
}
