//! The top level: a BVH over the instances' world-space boxes; at a leaf, the ray moves into the
//! instance's object space and continues in its geometry's BVH.

use glam::{Affine3A, Vec3};

use super::geometry::{Blas, BlasHit};
use super::instance_boxes::instance_refs;
use super::{GeometryId, Instance, InstanceId};
use crate::build::one_per_leaf;
use crate::build::prim_ref::{PrimRef, RunBounds};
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

/// Per instance id, what the traversal needs of an instance as it was committed.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct TlasEntry {
    pub object_from_world: Affine3A,
    pub geometry: u32,
    pub instance: u32,
    pub user_id: u32,
    pub mask: u32,
}

impl TlasEntry {
    pub(crate) fn new(id: u32, instance: &Instance) -> Self {
        TlasEntry {
            object_from_world: *instance.transform.object_from_world(),
            geometry: instance.geometry.0,
            instance: id,
            user_id: instance.user_id,
            mask: instance.mask,
        }
    }
}

/// Instances' leaves hold one instance each: overlapping instance boxes are the rule, and every
/// instance in a leaf costs a BLAS traversal, which the SAH's unit intersection cost underrates.
const TLAS_LEAF_SIZE: u32 = 1;

/// The TLAS and what its rebuild works in. A commit rebuilds it in place: the tree's storage, the
/// entries and the builder's records stay allocated from one commit to the next.
#[derive(Default)]
pub(crate) struct Tlas {
    bvh: Bvh,
    /// By instance id (a removed instance's entry is never read): made with the records, so a
    /// rebuild gathers nothing.
    entries: Vec<TlasEntry>,
    /// The entries [`Tlas::stage`] made, which become `entries` when the tree is rebuilt over them
    /// (a failed commit leaves the committed ones alone).
    staged_entries: Vec<TlasEntry>,
    /// The builder's records of the instances ([`Tlas::stage`]) and as much room again.
    refs: Vec<PrimRef>,
    spare: Vec<PrimRef>,
}

/// The bounds of the records [`Tlas::stage`] made, which [`Tlas::rebuild`] builds over.
pub(crate) struct Staged(RunBounds);

impl Tlas {
    /// Makes the records of the instances that go into the next tree (live instances of non-empty
    /// geometries, whose bounds `geometry_bounds` gives), leaving the tree as it is. Fails when an
    /// instance's world box overflows `f32`, or when there are too many for the tree's indices.
    pub fn stage(
        &mut self,
        instances: &[Option<Instance>],
        geometry_bounds: &[Aabb],
    ) -> Result<Staged, Error> {
        let bounds = instance_refs(
            instances,
            geometry_bounds,
            &mut self.refs,
            &mut self.staged_entries,
        )?;
        // The builders' own limit (2n - 1 node indices in a u32), checked before anything changes.
        if self.refs.len() >= u32::MAX as usize / 2 {
            return Err(Error::TooLarge {
                count: self.refs.len(),
            });
        }
        Ok(Staged(bounds))
    }

    /// Rebuilds the tree over what [`Tlas::stage`] made.
    pub fn rebuild(&mut self, staged: Staged, builder: BuilderKind) -> Result<(), Error> {
        let config = BuildConfig {
            max_leaf_size: TLAS_LEAF_SIZE,
            ..BuildConfig::new(builder)
        };
        if builder == BuilderKind::BinnedSah {
            // The builder for one primitive per leaf, straight from the records, into the old
            // tree's storage; the primitive order is of instance ids.
            one_per_leaf::build_into(
                &mut self.bvh,
                &mut self.refs,
                &mut self.spare,
                staged.0,
                &config,
            );
        } else {
            let boxes = parallel::map(&self.refs, |r| Aabb::new(r.min.into(), r.max.into()));
            let centroids = parallel::map(&self.refs, |r| r.centroid);
            self.bvh = Bvh::build_valid(&boxes, &centroids, &config)?;
            let refs = &self.refs;
            self.bvh.map_prim_indices(|i| refs[i as usize].id);
        }
        std::mem::swap(&mut self.entries, &mut self.staged_entries);
        // Room for the next commit's entries now, so that it allocates nothing (and the stats say so).
        let n = self.entries.len();
        self.staged_entries
            .reserve(n.saturating_sub(self.staged_entries.len()));
        Ok(())
    }

    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// The tree and its entries.
    pub fn bytes(&self) -> usize {
        self.bvh.stats().bytes + std::mem::size_of_val(self.entries.as_slice())
    }

    /// The room for the builder's records and the staged entries, kept for the next rebuild (it may
    /// have grown in a commit that failed).
    pub fn build_bytes(&self) -> usize {
        (self.refs.capacity() + self.spare.capacity()) * std::mem::size_of::<PrimRef>()
            + self.staged_entries.capacity() * std::mem::size_of::<TlasEntry>()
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
        let (_, (id, hit)) = self.bvh.closest_hit(ray, |_, id, t_max| {
            let e = &self.entries[id as usize];
            if e.mask & mask == 0 {
                return None;
            }
            // The closest hit so far bounds the search in the instance.
            let local = ray_through(&e.object_from_world, ray, t_max);
            let hit = blases[e.geometry as usize].intersect(&local)?;
            Some((hit.t, (id, hit)))
        })?;
        Some(self.finish(blases, id, &hit))
    }

    /// Whether any instance whose mask shares a bit with `mask` is hit.
    #[inline]
    pub fn occluded(&self, blases: &[Blas], ray: &Ray, mask: u32) -> bool {
        self.bvh.any_hit(ray, |_, id| {
            let e = &self.entries[id as usize];
            e.mask & mask != 0
                && blases[e.geometry as usize].occluded(&ray_through(
                    &e.object_from_world,
                    ray,
                    ray.t_max,
                ))
        })
    }

    /// The reported hit, its normal computed once for the winner.
    fn finish(&self, blases: &[Blas], id: u32, hit: &BlasHit) -> SceneHit {
        let e = &self.entries[id as usize];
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
