//! `boxwood.Scene`: meshes (each one BVH), instances of them placed by transforms, a TLAS over the
//! instances, and ray queries that report which instance they hit.

use std::collections::HashMap;
use std::sync::{RwLock, RwLockReadGuard, RwLockWriteGuard};

use boxwood::scene::{GeometryId, Instance, InstanceId, SceneHit};
use boxwood::BuilderKind;
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict};

use crate::arrays::column;
use crate::mesh_bvh::{build_config, mesh_of};
use crate::ray_arrays::{RayArrays, RaySource};
use crate::rays::{HitColumns, HitRow, RayHits};
use crate::{arrays, errors, threads};

/// The Rust scene and the handles it gave out, by the numbers Python sees.
struct State {
    scene: boxwood::scene::Scene,
    geometries: Vec<GeometryId>,
    instances: HashMap<u32, InstanceId>,
}

impl State {
    fn geometry(&self, geometry: i64) -> PyResult<GeometryId> {
        usize::try_from(geometry)
            .ok()
            .and_then(|g| self.geometries.get(g).copied())
            .ok_or_else(|| {
                errors::value(format!(
                    "geometry {geometry} is not one of this scene's ({} added)",
                    self.geometries.len()
                ))
            })
    }

    fn instance(&self, instance: i64) -> PyResult<InstanceId> {
        u32::try_from(instance)
            .ok()
            .and_then(|i| self.instances.get(&i).copied())
            .ok_or_else(|| errors::value(format!("instance {instance} is not in this scene")))
    }
}

/// A two-level scene (the structure of DXR, Vulkan RT and Embree): meshes added once, each with its own
/// BVH (the BLAS), placed any number of times by instances (a transform, a user id and a visibility
/// mask), with a BVH over the instances (the TLAS). Instance edits are staged until `commit`, which
/// rebuilds the TLAS; queries see the last committed state. Moving instances costs only that rebuild.
///
/// Builds, commits and queries release the GIL; queries from several Python threads run at once (edits
/// wait for them, and they for edits).
///
/// >>> import boxwood, numpy as np
/// >>> scene = boxwood.Scene()
/// >>> tri = scene.add_mesh(boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
/// >>> near = scene.add_instance(tri, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1]], user_id=10, mask=0b01)
/// >>> far = scene.add_instance(tri, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 3]], user_id=30, mask=0b10)
/// >>> scene.commit()
/// >>> hits = scene.intersect([[0.25, 0.25, 0], [0.25, 0.25, 0]], [[0, 0, 1], [0, 0, 1]], mask=[0b11, 0b10])
/// >>> hits.t.tolist(), hits.instance.tolist(), hits.user_id.tolist(), hits.geometry.tolist()
/// ([1.0, 3.0], [0, 1], [10, 30], [0, 0])
#[pyclass(module = "boxwood", name = "Scene", frozen)]
pub struct PyScene {
    state: RwLock<State>,
}

/// The closest hit of every ray in a scene: everything `RayHits` has (`t`, `prim` (the triangle's index
/// in its mesh), `u`, `v`, `normal` (world space)), and per ray the `instance` hit, its `user_id` and
/// its `geometry` (int64, -1 on a miss).
#[pyclass(module = "boxwood", name = "SceneHits", frozen, extends = RayHits)]
pub struct SceneHits {
    #[pyo3(get)]
    instance: Py<PyArray1<i64>>,
    #[pyo3(get)]
    user_id: Py<PyArray1<i64>>,
    #[pyo3(get)]
    geometry: Py<PyArray1<i64>>,
}

/// A single u32 setting (user id, instance mask).
fn u32_setting(value: i64, name: &str) -> PyResult<u32> {
    u32::try_from(value)
        .map_err(|_| errors::value(format!("{name} must be 0 to 2^32 - 1, got {value}")))
}

/// Rays grouped by mask, so each group runs as one parallel batch; the results in ray order.
fn by_mask<T: Send + Clone>(
    rays: &[boxwood::Ray],
    masks: &[u32],
    miss: T,
    batch: impl Fn(&[boxwood::Ray], u32, &mut [T]),
) -> Vec<T> {
    let mut out = vec![miss.clone(); rays.len()];
    let mut groups: HashMap<u32, Vec<usize>> = HashMap::new();
    for (i, &m) in masks.iter().enumerate() {
        groups.entry(m).or_default().push(i);
    }
    if groups.len() == 1 {
        batch(rays, masks.first().copied().unwrap_or(u32::MAX), &mut out);
        return out;
    }
    for (mask, indices) in groups {
        let group: Vec<boxwood::Ray> = indices.iter().map(|&i| rays[i]).collect();
        let mut found = vec![miss.clone(); group.len()];
        batch(&group, mask, &mut found);
        for (i, f) in indices.into_iter().zip(found) {
            out[i] = f;
        }
    }
    out
}

impl PyScene {
    /// `run` over the rays, grouped by mask (`mask`: one for all or one per ray), without the GIL, on
    /// `num_threads` threads; the results in ray order.
    /// `run` over the rays grouped by mask, then `finish` over the results, both without the GIL on
    /// the pool of the requested size.
    #[allow(clippy::too_many_arguments)] // the call's parts, each needed
    fn batch<T: Send + Clone, R: Send>(
        &self,
        py: Python<'_>,
        rays: RaySource<'_>,
        mask: Option<&Bound<'_, PyAny>>,
        num_threads: Option<i64>,
        miss: T,
        run: impl Fn(&boxwood::scene::Scene, &[boxwood::Ray], u32, &mut [T]) + Send + Sync,
        finish: impl FnOnce(Vec<T>) -> R + Send,
    ) -> PyResult<R> {
        let masks = arrays::u32_values(mask, "mask", rays.len(), u32::MAX)?;
        let state = &self.state;
        threads::detached(py, num_threads, || {
            let s = read(state);
            finish(by_mask(&rays.to_rays(), &masks, miss, |r, m, out| {
                run(&s.scene, r, m, out)
            }))
        })
    }

    fn read<T: Send>(&self, py: Python<'_>, work: impl FnOnce(&State) -> T + Send) -> T {
        let state = &self.state;
        py.detach(|| work(&read(state)))
    }

    fn write<T: Send>(&self, py: Python<'_>, work: impl FnOnce(&mut State) -> T + Send) -> T {
        let state = &self.state;
        py.detach(|| work(&mut write(state)))
    }
}

// Nothing panics while a lock is held; were something to, later calls go on rather than all failing on
// a poisoned lock.
fn read(state: &RwLock<State>) -> RwLockReadGuard<'_, State> {
    state.read().unwrap_or_else(|e| e.into_inner())
}

fn write(state: &RwLock<State>) -> RwLockWriteGuard<'_, State> {
    state.write().unwrap_or_else(|e| e.into_inner())
}

#[pymethods]
impl PyScene {
    /// `tlas_builder`: `"sah"` (the default: the best TLAS) or `"lbvh"` (builds several times faster,
    /// for scenes that move every frame); any builder name `MeshBVH` takes.
    #[new]
    #[pyo3(signature = (*, tlas_builder = "sah"))]
    fn py_new(tlas_builder: &str) -> PyResult<Self> {
        let mut scene = boxwood::scene::Scene::new();
        scene.set_tlas_builder(tlas_builder.parse::<BuilderKind>().map_err(errors::core)?);
        Ok(Self {
            state: RwLock::new(State {
                scene,
                geometries: Vec::new(),
                instances: HashMap::new(),
            }),
        })
    }

    /// Adds a mesh (a `Mesh` or anything with `vertices` and `faces`), copied, and builds its BVH now,
    /// with the settings `MeshBVH` takes. Returns its geometry number: 0, 1, 2, ... in order.
    #[pyo3(signature = (mesh, builder = None, *, quality = None, max_leaf_size = None, bins = None, num_threads = None))]
    #[allow(clippy::too_many_arguments)] // the Python keywords, one per build setting
    fn add_mesh(
        &self,
        py: Python<'_>,
        mesh: &Bound<'_, PyAny>,
        builder: Option<&str>,
        quality: Option<&str>,
        max_leaf_size: Option<u32>,
        bins: Option<usize>,
        num_threads: Option<i64>,
    ) -> PyResult<usize> {
        let mesh = mesh_of(mesh)?;
        let config = build_config(builder, quality, max_leaf_size, bins)?;
        let state = &self.state;
        threads::detached(py, num_threads, || {
            let mut s = write(state);
            let id = s.scene.add_mesh(&mesh, &config).map_err(errors::core)?;
            s.geometries.push(id);
            Ok(id.index() as usize)
        })?
    }

    /// Places geometry `geometry` by `transform` (`(3, 4)` or `(4, 4)` with last row `0, 0, 0, 1`,
    /// world from object; invertible), with a `user_id` every hit reports and a visibility `mask` (a ray
    /// sees the instance when their masks share a bit). Staged until `commit`. Returns the instance
    /// number; the number of a removed instance may be given again after the next commit.
    #[pyo3(signature = (geometry, transform, *, user_id = 0, mask = u32::MAX as i64))]
    fn add_instance(
        &self,
        py: Python<'_>,
        geometry: i64,
        transform: &Bound<'_, PyAny>,
        user_id: i64,
        mask: i64,
    ) -> PyResult<u32> {
        let transform = arrays::transform(Some(transform), "transform")?;
        let (user_id, mask) = (u32_setting(user_id, "user_id")?, u32_setting(mask, "mask")?);
        self.write(py, |s| {
            let instance = Instance::new(s.geometry(geometry)?, transform)
                .map_err(errors::core)?
                .with_user_id(user_id)
                .with_mask(mask);
            let id = s.scene.add_instance(instance).map_err(errors::core)?;
            s.instances.insert(id.index(), id);
            Ok(id.index())
        })
    }

    /// `add_instance` for many instances of one geometry at once: `transforms` `(n, 3, 4)` or
    /// `(n, 4, 4)`, `user_ids` and `masks` one number for all or `(n,)`. Every transform is checked
    /// first: on an error nothing is added. Returns the instance numbers, int64 `(n,)`.
    #[pyo3(signature = (geometry, transforms, *, user_ids = None, masks = None))]
    fn add_instances<'py>(
        &self,
        py: Python<'py>,
        geometry: i64,
        transforms: &Bound<'py, PyAny>,
        user_ids: Option<&Bound<'py, PyAny>>,
        masks: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let transforms = arrays::transforms(transforms, "transforms")?;
        let n = transforms.len();
        let user_ids = arrays::u32_values(user_ids, "user_ids", n, 0)?;
        let masks = arrays::u32_values(masks, "masks", n, u32::MAX)?;
        let ids = self.write(py, |s| {
            let geometry = s.geometry(geometry)?;
            let instances = transforms
                .iter()
                .zip(user_ids.iter().zip(&masks))
                .map(|(&t, (&user_id, &mask))| {
                    Instance::new(geometry, t)
                        .map(|i| i.with_user_id(user_id).with_mask(mask))
                        .map_err(errors::core)
                })
                .collect::<PyResult<Vec<_>>>()?;
            instances
                .into_iter()
                .map(|instance| {
                    let id = s.scene.add_instance(instance).map_err(errors::core)?;
                    s.instances.insert(id.index(), id);
                    Ok(i64::from(id.index()))
                })
                .collect::<PyResult<Vec<i64>>>()
        })?;
        Ok(PyArray1::from_vec(py, ids))
    }

    /// `set_transform` for many instances at once: `instances` `(n,)`, `transforms` `(n, 3, 4)` or
    /// `(n, 4, 4)`. Every instance and transform is checked first: on an error nothing moves.
    fn set_transforms(
        &self,
        py: Python<'_>,
        instances: Vec<i64>,
        transforms: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let transforms = arrays::transforms(transforms, "transforms")?;
        arrays::same_length(
            ("instances", instances.len()),
            ("transforms", transforms.len()),
        )?;
        self.write(py, |s| {
            let ids = instances
                .iter()
                .map(|&i| s.instance(i))
                .collect::<PyResult<Vec<_>>>()?;
            // Validated like Instance::new, before anything changes.
            for (&t, &i) in transforms.iter().zip(&instances) {
                boxwood::Transform::new(t)
                    .map_err(|e| errors::value(format!("transforms for instance {i}: {e}")))?;
            }
            for (id, t) in ids.into_iter().zip(transforms) {
                s.scene.set_transform(id, t).map_err(errors::core)?;
            }
            Ok(())
        })
    }

    /// Moves an instance to a new `transform` (staged until `commit`).
    fn set_transform(
        &self,
        py: Python<'_>,
        instance: i64,
        transform: &Bound<'_, PyAny>,
    ) -> PyResult<()> {
        let transform = arrays::transform(Some(transform), "transform")?;
        self.write(py, |s| {
            let id = s.instance(instance)?;
            s.scene.set_transform(id, transform).map_err(errors::core)
        })
    }

    /// Changes an instance's visibility mask (staged until `commit`).
    fn set_mask(&self, py: Python<'_>, instance: i64, mask: i64) -> PyResult<()> {
        let mask = u32_setting(mask, "mask")?;
        self.write(py, |s| {
            let id = s.instance(instance)?;
            s.scene.set_mask(id, mask).map_err(errors::core)
        })
    }

    /// Removes an instance (staged until `commit`).
    fn remove_instance(&self, py: Python<'_>, instance: i64) -> PyResult<()> {
        self.write(py, |s| {
            let id = s.instance(instance)?;
            s.scene.remove_instance(id).map_err(errors::core)?;
            s.instances.remove(&id.index());
            Ok(())
        })
    }

    /// Applies the staged changes: rebuilds the TLAS over every instance. Does nothing when nothing
    /// changed. `ValueError`, changing nothing, when an instance's world box overflows float32.
    fn commit(&self, py: Python<'_>) -> PyResult<()> {
        self.write(py, |s| s.scene.commit().map(drop).map_err(errors::core))
    }

    /// Whether anything was staged since the last commit.
    #[getter]
    fn needs_commit(&self, py: Python<'_>) -> bool {
        self.read(py, |s| s.scene.needs_commit())
    }

    /// Counts and bytes of the committed scene: `geometries`, `instances`, `tlas_nodes`, `tlas_leaves`,
    /// `blas_bytes`, `tlas_bytes`, `tlas_build_bytes` (what the TLAS builder keeps between commits).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.read(py, |s| s.scene.stats());
        [
            ("geometries", s.blas_count),
            ("instances", s.instances),
            ("tlas_nodes", s.tlas_nodes),
            ("tlas_leaves", s.tlas_leaves),
            ("blas_bytes", s.blas_bytes),
            ("tlas_bytes", s.tlas_bytes),
            ("tlas_build_bytes", s.tlas_build_bytes),
        ]
        .into_py_dict(py)
    }

    /// The closest hit of each ray over the committed instances whose mask shares a bit with `mask`
    /// (one number, or `(n,)`: one per ray). Returns `SceneHits`.
    #[pyo3(signature = (origins, directions, t_min = 0.0, t_max = f64::INFINITY, *, mask = None, num_threads = None))]
    #[allow(clippy::too_many_arguments)] // the Python keywords
    fn intersect(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_min: f64,
        t_max: f64,
        mask: Option<&Bound<'_, PyAny>>,
        num_threads: Option<i64>,
    ) -> PyResult<Py<SceneHits>> {
        let rays = RayArrays::new(origins, directions, t_min, t_max)?;
        let (columns, (instance, user_id, geometry)) = self.batch(
            py,
            rays.source(),
            mask,
            num_threads,
            None,
            |scene, r, m, out| scene.intersect_batch(r, m, out),
            |hits: Vec<Option<SceneHit>>| {
                let columns = HitColumns::fill(hits.len(), |i| {
                    hits[i].as_ref().map(|h| HitRow {
                        t: h.t,
                        prim: h.prim,
                        u: h.u,
                        v: h.v,
                        normal: h.normal.to_array(),
                    })
                });
                let ids = |id: fn(&SceneHit) -> i64| -> Vec<i64> {
                    hits.iter().map(|h| h.as_ref().map_or(-1, id)).collect()
                };
                let instance = ids(|h| i64::from(h.instance.index()));
                let user_id = ids(|h| i64::from(h.user_id));
                let geometry = ids(|h| i64::from(h.geometry.index()));
                (columns, (instance, user_id, geometry))
            },
        )?;
        let hits = PyClassInitializer::from(RayHits::new(py, columns)?).add_subclass(SceneHits {
            instance: column(py, instance),
            user_id: column(py, user_id),
            geometry: column(py, geometry),
        });
        Py::new(py, hits)
    }

    /// True for each ray that hits a committed instance (whose mask shares a bit with `mask`) with
    /// `t_min < t < t_max`; bool `(n,)`.
    #[pyo3(signature = (origins, directions, t_min = 0.0, t_max = f64::INFINITY, *, mask = None, num_threads = None))]
    #[allow(clippy::too_many_arguments)] // the Python keywords
    fn occluded<'py>(
        &self,
        py: Python<'py>,
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
        t_min: f64,
        t_max: f64,
        mask: Option<&Bound<'py, PyAny>>,
        num_threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let rays = RayArrays::new(origins, directions, t_min, t_max)?;
        let blocked = self.batch(
            py,
            rays.source(),
            mask,
            num_threads,
            false,
            |scene, r, m, out| scene.occluded_batch(r, m, out),
            |blocked| blocked,
        )?;
        Ok(PyArray1::from_vec(py, blocked))
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        let s = self.read(py, |s| s.scene.stats());
        format!(
            "boxwood.Scene({} geometries, {} instances committed)",
            s.blas_count, s.instances
        )
    }
}
