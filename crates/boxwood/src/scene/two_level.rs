//! The two-level scene: geometries (BLAS), instances of them, and the TLAS over the instances.

use glam::Affine3A;

use super::batch::BATCH_CHUNK;
use super::custom::CustomPrimitives;
use super::geometry::{Blas, CustomBlas, TriangleBlas};
use super::tlas::Tlas;
use super::{GeometryId, Instance, InstanceId, SceneHit, Update, UpdatePolicy};
use crate::{parallel, Aabb, BuildConfig, BuilderKind, Error, Ray, Transform, TriangleMesh};

/// Geometries and instances of them, traced through a TLAS over the instances and one BVH per geometry
/// (the structure of DXR, Vulkan RT and Embree).
///
/// Changes are staged: instance edits and geometry updates take effect at [`Scene::commit`], which
/// applies the geometry updates and rebuilds the TLAS; queries always see the last committed state.
/// Moving instances costs only the TLAS rebuild (binned SAH over one box per instance), however big
/// the geometries are. New geometries are built when added (no instance refers to them yet).
///
/// ```
/// use boxwood::scene::{Instance, Scene};
/// use boxwood::{Affine3A, BuildConfig, Ray, TriangleMesh, Vec3};
/// let quad = TriangleMesh::new(
///     vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)],
///     vec![[0, 1, 2], [1, 3, 2]],
/// )
/// .unwrap();
/// let mut scene = Scene::new();
/// let geometry = scene.add_mesh(&quad, &BuildConfig::default()).unwrap();
/// for z in 1..=3 {
///     let place = Affine3A::from_translation(Vec3::new(0.0, 0.0, z as f32));
///     scene.add_instance(Instance::new(geometry, place).unwrap().with_user_id(z)).unwrap();
/// }
/// scene.commit().unwrap();
/// let hit = scene.intersect(&Ray::new(Vec3::new(0.25, 0.25, 0.0), Vec3::Z)).unwrap();
/// assert_eq!((hit.t, hit.prim, hit.user_id), (1.0, 0, 1));
/// assert_eq!(scene.stats().blas_count, 1);
/// ```
#[derive(Default)]
pub struct Scene {
    geometries: Vec<Blas>,
    /// Staged geometry updates, at most one per geometry.
    pending_updates: Vec<(GeometryId, TriangleMesh, UpdatePolicy)>,
    /// The staged instances, by id; `None` for a removed one.
    instances: Vec<Option<Instance>>,
    /// Ids free for new instances; removed ids join them at the next commit, so that no query on the
    /// committed state reports an id that already names another instance.
    free_ids: Vec<u32>,
    removed_ids: Vec<u32>,
    live_instances: usize,
    committed_instances: usize,
    tlas: Tlas,
    tlas_builder: BuilderKind,
    dirty: bool,
}

/// What [`Scene::commit`] did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CommitReport {
    /// Whether the TLAS was rebuilt (it is whenever anything changed).
    pub tlas_rebuilt: bool,
    /// The staged geometry updates, in the order they were staged, and what each did.
    pub geometry_updates: Vec<(GeometryId, Update)>,
}

/// Counts and memory of the committed scene.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneStats {
    /// Geometries, each one BLAS.
    pub blas_count: usize,
    pub instances: usize,
    pub tlas_nodes: usize,
    /// One per instance of a non-empty geometry.
    pub tlas_leaves: usize,
    /// Every BLAS: trees, triangle copies, and the meshes kept for normals.
    pub blas_bytes: usize,
    /// The TLAS tree and its per-instance records.
    pub tlas_bytes: usize,
    /// What the TLAS builder keeps from one commit to the next, so that moving instances allocates
    /// nothing: room for two 48-byte records and one 64-byte staged entry per instance (not part of
    /// the committed state: a commit that fails may grow it).
    pub tlas_build_bytes: usize,
}

impl SceneStats {
    /// Everything the scene holds.
    pub fn bytes(&self) -> usize {
        self.blas_bytes + self.tlas_bytes + self.tlas_build_bytes
    }
}

impl Scene {
    pub fn new() -> Self {
        Self::default()
    }

    /// Chooses the builder of the TLAS (from the next commit on): [`BuilderKind::BinnedSah`], the
    /// default, gives the best tree; [`BuilderKind::Lbvh`] builds several times faster (see
    /// `docs/BENCHMARKS.md`) for scenes that move every frame. Leaves hold one instance either way.
    pub fn set_tlas_builder(&mut self, builder: BuilderKind) {
        if builder != self.tlas_builder {
            self.tlas_builder = builder;
            self.dirty = true;
        }
    }

    /// Adds a triangle mesh (copied) as a geometry, building its BVH now.
    pub fn add_mesh(
        &mut self,
        mesh: &TriangleMesh,
        config: &BuildConfig,
    ) -> Result<GeometryId, Error> {
        let blas = Blas::Triangles(TriangleBlas::new(mesh, config)?);
        self.push_geometry(blas)
    }

    /// Adds custom primitives as a geometry: `boxes[i]` bounds primitive `i`, which `prims` tests.
    /// Custom geometries do not change after they are added.
    ///
    /// ```
    /// use boxwood::scene::{CustomHit, Instance, Scene};
    /// use boxwood::{Aabb, Affine3A, BuildConfig, Ray, Vec3};
    /// let centres = vec![Vec3::ZERO, Vec3::new(3.0, 0.0, 0.0)];
    /// let boxes: Vec<Aabb> = centres.iter().map(|&c| Aabb::new(c - 1.0, c + 1.0)).collect();
    /// let unit_spheres = move |prim: u32, ray: &Ray, t_max: f32| {
    ///     let (o, d) = (ray.origin - centres[prim as usize], ray.direction);
    ///     let (a, b, c) = (d.dot(d), o.dot(d), o.dot(o) - 1.0);
    ///     let disc = b * b - a * c;
    ///     let t = (-b - disc.max(0.0).sqrt()) / a;
    ///     (disc >= 0.0 && t > ray.t_min && t < t_max)
    ///         .then(|| CustomHit { t, u: 0.0, v: 0.0, normal: o + d * t })
    /// };
    /// let mut scene = Scene::new();
    /// let spheres = scene.add_custom(&boxes, unit_spheres, &BuildConfig::default()).unwrap();
    /// let stretched = Affine3A::from_scale(Vec3::new(1.0, 1.0, 2.0));
    /// scene.add_instance(Instance::new(spheres, stretched).unwrap()).unwrap();
    /// scene.commit().unwrap();
    /// let hit = scene.intersect(&Ray::new(Vec3::new(3.0, 0.0, -5.0), Vec3::Z)).unwrap();
    /// assert_eq!((hit.prim, hit.t), (1, 3.0));
    /// assert!((hit.normal - Vec3::NEG_Z).length() < 1e-6);
    /// ```
    pub fn add_custom(
        &mut self,
        boxes: &[Aabb],
        prims: impl CustomPrimitives + 'static,
        config: &BuildConfig,
    ) -> Result<GeometryId, Error> {
        let blas = Blas::Custom(CustomBlas::new(boxes, Box::new(prims), config)?);
        self.push_geometry(blas)
    }

    fn push_geometry(&mut self, blas: Blas) -> Result<GeometryId, Error> {
        let id = u32::try_from(self.geometries.len()).map_err(|_| Error::TooLarge {
            count: self.geometries.len(),
        })?;
        self.geometries.push(blas);
        Ok(GeometryId(id))
    }

    /// Stages new vertex positions (or a new mesh) for a triangle geometry; at the next
    /// [`Scene::commit`] its BVH follows them as `policy` says (see [`UpdatePolicy`]) and every
    /// instance of it moves with it. A later update of the same geometry before the commit replaces
    /// this one. Fails at once for a custom geometry, or a refit to another triangle count.
    ///
    /// ```
    /// use boxwood::scene::{Instance, Scene, UpdatePolicy};
    /// use boxwood::{Affine3A, BuildConfig, Ray, TriangleMesh, Vec3};
    /// let at = |z: f32| {
    ///     TriangleMesh::new(vec![Vec3::new(0.0, 0.0, z), Vec3::new(1.0, 0.0, z), Vec3::new(0.0, 1.0, z)], vec![[0, 1, 2]])
    ///         .unwrap()
    /// };
    /// let mut scene = Scene::new();
    /// let g = scene.add_mesh(&at(1.0), &BuildConfig::default()).unwrap();
    /// scene.add_instance(Instance::new(g, Affine3A::IDENTITY).unwrap()).unwrap();
    /// scene.commit().unwrap();
    /// scene.update_geometry(g, &at(4.0), UpdatePolicy::Refit).unwrap();
    /// let report = scene.commit().unwrap();
    /// let (updated, update) = report.geometry_updates[0];
    /// assert_eq!((updated, update.rebuilt), (g, false));
    /// let hit = scene.intersect(&Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::Z)).unwrap();
    /// assert_eq!(hit.t, 4.0);
    /// ```
    pub fn update_geometry(
        &mut self,
        geometry: GeometryId,
        mesh: &TriangleMesh,
        policy: UpdatePolicy,
    ) -> Result<(), Error> {
        match self.geometries.get(geometry.0 as usize) {
            None => {
                return Err(Error::UnknownGeometry {
                    geometry: geometry.0,
                })
            }
            Some(Blas::Custom(_)) => {
                return Err(Error::NotATriangleMesh {
                    geometry: geometry.0,
                })
            }
            Some(Blas::Triangles(t)) => t.check_update(mesh, policy)?,
        }
        self.pending_updates.retain(|(g, _, _)| *g != geometry);
        self.pending_updates.push((geometry, mesh.clone(), policy));
        self.dirty = true;
        Ok(())
    }

    /// Adds an instance (staged until the next commit).
    pub fn add_instance(&mut self, instance: Instance) -> Result<InstanceId, Error> {
        self.check_geometry(instance.geometry)?;
        let id = match self.free_ids.pop() {
            Some(id) => {
                self.instances[id as usize] = Some(instance);
                id
            }
            None => {
                let id = u32::try_from(self.instances.len()).map_err(|_| Error::TooLarge {
                    count: self.instances.len(),
                })?;
                self.instances.push(Some(instance));
                id
            }
        };
        self.live_instances += 1;
        self.dirty = true;
        Ok(InstanceId(id))
    }

    /// Replaces an instance's geometry, transform, user id and mask (staged until the next commit).
    pub fn set_instance(&mut self, id: InstanceId, instance: Instance) -> Result<(), Error> {
        self.check_geometry(instance.geometry)?;
        *self.instance_mut(id)? = instance;
        self.dirty = true;
        Ok(())
    }

    /// Moves an instance: a new, validated transform (see [`Transform::new`]).
    pub fn set_transform(
        &mut self,
        id: InstanceId,
        world_from_object: Affine3A,
    ) -> Result<(), Error> {
        let transform = Transform::new(world_from_object)?;
        self.instance_mut(id)?.transform = transform;
        self.dirty = true;
        Ok(())
    }

    pub fn set_mask(&mut self, id: InstanceId, mask: u32) -> Result<(), Error> {
        self.instance_mut(id)?.mask = mask;
        self.dirty = true;
        Ok(())
    }

    /// Removes an instance (staged until the next commit) and returns it.
    pub fn remove_instance(&mut self, id: InstanceId) -> Result<Instance, Error> {
        let removed = self
            .instances
            .get_mut(id.0 as usize)
            .and_then(Option::take)
            .ok_or(Error::UnknownInstance { instance: id.0 })?;
        self.removed_ids.push(id.0);
        self.live_instances -= 1;
        self.dirty = true;
        Ok(removed)
    }

    /// The instance as staged (changes since the last commit included).
    pub fn instance(&self, id: InstanceId) -> Option<&Instance> {
        self.instances.get(id.0 as usize)?.as_ref()
    }

    /// The committed mesh of a triangle geometry; `None` for a custom or unknown one.
    pub fn mesh(&self, geometry: GeometryId) -> Option<&TriangleMesh> {
        match self.geometries.get(geometry.0 as usize)? {
            Blas::Triangles(t) => Some(t.mesh()),
            Blas::Custom(_) => None,
        }
    }

    /// Whether anything was staged since the last commit.
    pub fn needs_commit(&self) -> bool {
        self.dirty
    }

    /// Applies what was staged: updates the geometries, then rebuilds the TLAS over every instance of a
    /// non-empty geometry. Does nothing when nothing changed.
    ///
    /// The TLAS is rebuilt, not refit: a refit keeps the old topology, which degrades as soon as
    /// instances move far, while a rebuild over one box per instance is cheap (1,000 instances in under
    /// a millisecond, see `docs/BENCHMARKS.md`) and as good as new however they moved.
    ///
    /// Fails, changing nothing, when an instance's world box overflows `f32` (or with 2^31 instances
    /// or more, which the tree's indices cannot hold).
    pub fn commit(&mut self) -> Result<CommitReport, Error> {
        if !self.dirty {
            return Ok(CommitReport::default());
        }
        // Its passes are parallel: run them all on the pool, rather than each handing the work over
        // from the caller's thread and back.
        parallel::on_pool(|| self.apply_staged())
    }

    /// [`Scene::commit`] once something is staged.
    fn apply_staged(&mut self) -> Result<CommitReport, Error> {
        // Every box first, from the geometries' bounds as they will be: the only failure happens before
        // anything changes. The world boxes are made in one parallel pass, straight into the TLAS
        // builder's records.
        let mut bounds: Vec<Aabb> = self.geometries.iter().map(Blas::bounds).collect();
        for (g, mesh, _) in &self.pending_updates {
            bounds[g.0 as usize] = mesh.bounds();
        }
        let staged = self.tlas.stage(&self.instances, &bounds)?;
        let mut report = CommitReport {
            tlas_rebuilt: true,
            geometry_updates: Vec::with_capacity(self.pending_updates.len()),
        };
        for (g, mesh, policy) in std::mem::take(&mut self.pending_updates) {
            let Blas::Triangles(t) = &mut self.geometries[g.0 as usize] else {
                unreachable!("update_geometry stages triangle geometries only")
            };
            report.geometry_updates.push((g, t.update(mesh, policy)?));
        }
        self.tlas.rebuild(staged, self.tlas_builder)?;
        self.free_ids.append(&mut self.removed_ids);
        self.committed_instances = self.live_instances;
        self.dirty = false;
        Ok(report)
    }

    /// The world box of the committed scene (empty when nothing is in it).
    pub fn bounds(&self) -> Aabb {
        self.tlas.bounds()
    }

    /// The closest hit over every instance, at `t` strictly between `ray.t_min` and `ray.t_max`.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<SceneHit> {
        self.intersect_masked(ray, u32::MAX)
    }

    /// The closest hit over the instances whose mask shares a bit with `mask`.
    #[inline]
    pub fn intersect_masked(&self, ray: &Ray, mask: u32) -> Option<SceneHit> {
        self.tlas.intersect(&self.geometries, ray, mask)
    }

    /// Whether any instance is hit strictly between `ray.t_min` and `ray.t_max`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.occluded_masked(ray, u32::MAX)
    }

    #[inline]
    pub fn occluded_masked(&self, ray: &Ray, mask: u32) -> bool {
        self.tlas.occluded(&self.geometries, ray, mask)
    }

    /// [`Scene::intersect_masked`] for every ray, in parallel with the `parallel` feature. Results do
    /// not depend on the thread count.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn intersect_batch(&self, rays: &[Ray], mask: u32, out: &mut [Option<SceneHit>]) {
        crate::parallel::map_into(rays, out, BATCH_CHUNK, |r| self.intersect_masked(r, mask));
    }

    /// [`Scene::occluded_masked`] for every ray, in parallel.
    ///
    /// # Panics
    /// When `out` and `rays` differ in length.
    pub fn occluded_batch(&self, rays: &[Ray], mask: u32, out: &mut [bool]) {
        crate::parallel::map_into(rays, out, BATCH_CHUNK, |r| self.occluded_masked(r, mask));
    }

    /// Counts and bytes of the committed scene.
    pub fn stats(&self) -> SceneStats {
        let tlas = self.tlas.bvh().stats();
        SceneStats {
            blas_count: self.geometries.len(),
            instances: self.committed_instances,
            tlas_nodes: tlas.nodes,
            tlas_leaves: tlas.leaves,
            blas_bytes: self.geometries.iter().map(Blas::bytes).sum(),
            tlas_bytes: self.tlas.bytes(),
            tlas_build_bytes: self.tlas.build_bytes(),
        }
    }

    fn check_geometry(&self, geometry: GeometryId) -> Result<(), Error> {
        if (geometry.0 as usize) < self.geometries.len() {
            Ok(())
        } else {
            Err(Error::UnknownGeometry {
                geometry: geometry.0,
            })
        }
    }

    fn instance_mut(&mut self, id: InstanceId) -> Result<&mut Instance, Error> {
        self.instances
            .get_mut(id.0 as usize)
            .and_then(Option::as_mut)
            .ok_or(Error::UnknownInstance { instance: id.0 })
    }
}
