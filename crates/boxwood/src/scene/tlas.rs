//! The top level: a BVH over the instances' world-space boxes; at a leaf, the ray moves into the
//! instance's object space and continues in its geometry's BVH.

use glam::{Affine3A, Vec3};

use super::geometry::{Blas, BlasHit};
use super::{GeometryId, InstanceId};
use crate::geometry::ray_through;
use crate::{parallel, Aabb, BuildConfig, BuilderKind, Bvh, Error, Ray};

/// What a ray reports of the closest instance hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneHit {
    /// The world-space ray parameter (object-space rays are not renormalised, so it is the same there).
    pub t: f32,
    /// Barycentrics of a triangle hit (`(1 - u - v) * v0 + u * v1 + v * v2`), or what a custom
    /// primitive reported.
    pub u: f32,
    pub v: f32,
    /// The triangle's index in its mesh, or the custom primitive's index.
    pub prim: u32,
    pub instance: InstanceId,
    pub user_id: u32,
    pub geometry: GeometryId,
    /// The unit world-space geometric normal: for a triangle, that of its winding in the world, `(v1 -
    /// v0) x (v2 - v0)` (mirroring instances flip it, as they flip windings); for a custom primitive,
    /// its normal moved by the inverse transpose. Not turned towards the ray.
    pub normal: Vec3,
}

/// Per TLAS leaf, in BVH order, what the traversal needs of an instance as it was committed.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TlasEntry {
    pub object_from_world: Affine3A,
    pub geometry: u32,
    pub instance: u32,
    pub user_id: u32,
    pub mask: u32,
}

/// Instances' leaves hold one instance each: overlapping instance boxes are the rule, and every
/// instance in a leaf costs a BLAS traversal, which the SAH's unit intersection cost underrates.
const TLAS_LEAF_SIZE: u32 = 1;

#[derive(Default)]
pub(crate) struct Tlas {
    bvh: Bvh,
    entries: Vec<TlasEntry>,
}

impl Tlas {
    /// Builds over the instances' world boxes (finite, non-empty) and their centroids; `entry(i)`
    /// describes the instance of box `i`, asked for in the tree's leaf order.
    pub fn build(
        boxes: &[Aabb],
        centroids: &[Vec3],
        builder: BuilderKind,
        entry: impl Fn(u32) -> TlasEntry + Sync,
    ) -> Result<Self, Error> {
        let config = BuildConfig {
            max_leaf_size: TLAS_LEAF_SIZE,
            ..BuildConfig::new(builder)
        };
        let bvh = Bvh::build_valid(boxes, centroids, &config)?;
        let entries = parallel::map(bvh.prim_indices(), |&i| entry(i));
        Ok(Self { bvh, entries })
    }

    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    pub fn bytes(&self) -> usize {
        self.bvh.stats().bytes + std::mem::size_of_val(self.entries.as_slice())
    }

    pub fn bounds(&self) -> Aabb {
        self.bvh
            .nodes()
            .first()
            .map_or(Aabb::EMPTY, |root| root.bounds())
    }

    /// The closest hit over instances whose mask shares a bit with `mask`.
    #[inline]
    pub fn intersect(&self, blases: &[Blas], ray: &Ray, mask: u32) -> Option<SceneHit> {
        let (_, (slot, hit)) = self.bvh.closest_hit(ray, |slot, _, t_max| {
            let e = &self.entries[slot as usize];
            if e.mask & mask == 0 {
                return None;
            }
            // The closest hit so far bounds the search in the instance.
            let local = ray_through(&e.object_from_world, ray, t_max);
            let hit = blases[e.geometry as usize].intersect(&local)?;
            Some((hit.t, (slot, hit)))
        })?;
        Some(self.finish(blases, slot, &hit))
    }

    /// Whether any instance whose mask shares a bit with `mask` is hit.
    #[inline]
    pub fn occluded(&self, blases: &[Blas], ray: &Ray, mask: u32) -> bool {
        self.bvh.any_hit(ray, |slot, _| {
            let e = &self.entries[slot as usize];
            e.mask & mask != 0
                && blases[e.geometry as usize].occluded(&ray_through(
                    &e.object_from_world,
                    ray,
                    ray.t_max,
                ))
        })
    }

    /// The reported hit, its normal computed once for the winner.
    fn finish(&self, blases: &[Blas], slot: u32, hit: &BlasHit) -> SceneHit {
        let e = &self.entries[slot as usize];
        SceneHit {
            t: hit.t,
            u: hit.u,
            v: hit.v,
            prim: hit.prim,
            instance: InstanceId(e.instance),
            user_id: e.user_id,
            geometry: GeometryId(e.geometry),
            normal: blases[e.geometry as usize].world_normal(hit, &e.object_from_world),
        }
    }
}
