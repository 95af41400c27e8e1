//! Ray queries from numpy arrays: closest hit, any hit, every hit, and their result classes.

use boxwood::{Hit, MeshBvh, Ray, TriangleMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays::{column, rows_of};
use crate::{arrays, errors, threads};

/// The rays of a call: origins and directions `(n, 3)`, one `[t_min, t_max]` for all.
pub fn rays(
    origins: &Bound<'_, PyAny>,
    directions: &Bound<'_, PyAny>,
    t_min: f64,
    t_max: f64,
) -> PyResult<Vec<Ray>> {
    let origins = arrays::vec3s(origins, "origins")?;
    let directions = arrays::vec3s(directions, "directions")?;
    if origins.len() != directions.len() {
        return Err(errors::value(format!(
            "origins and directions must have the same shape (n, 3), got {} and {} rows",
            origins.len(),
            directions.len()
        )));
    }
    let (t_min, t_max) = (
        arrays::limit(t_min, "t_min")?,
        arrays::limit(t_max, "t_max")?,
    );
    if t_min > t_max {
        return Err(errors::value(format!(
            "t_min ({t_min}) must not exceed t_max ({t_max})"
        )));
    }
    Ok(origins
        .iter()
        .zip(&directions)
        .map(|(&o, &d)| Ray::with_range(o, d, t_min, t_max))
        .collect())
}

/// The unit geometric normal of a mesh triangle, following its winding `(v1 - v0) x (v2 - v0)`.
fn normal(mesh: &TriangleMesh, prim: u32) -> [f32; 3] {
    let [a, b, c] = mesh.triangle(prim as usize);
    (b - a).cross(c - a).normalize_or_zero().to_array()
}

/// Per-hit arrays, in the order of the hits.
pub struct HitColumns {
    t: Vec<f32>,
    prim: Vec<i64>,
    u: Vec<f32>,
    v: Vec<f32>,
    normal: Vec<f32>,
}

impl HitColumns {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            prim: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            normal: Vec::with_capacity(3 * n),
        }
    }

    /// A hit of a mesh triangle, or a miss.
    fn push(&mut self, mesh: &TriangleMesh, hit: Option<&Hit>) {
        match hit {
            Some(h) => self.push_hit(h.t, h.prim, h.u, h.v, normal(mesh, h.prim)),
            None => self.push_miss(),
        }
    }

    pub fn push_hit(&mut self, t: f32, prim: u32, u: f32, v: f32, normal: [f32; 3]) {
        self.push_row(t, i64::from(prim), u, v, normal);
    }

    /// A miss: t = inf, prim = -1, u = v = 0, normal = 0.
    pub fn push_miss(&mut self) {
        self.push_row(f32::INFINITY, -1, 0.0, 0.0, [0.0; 3]);
    }

    fn push_row(&mut self, t: f32, prim: i64, u: f32, v: f32, normal: [f32; 3]) {
        self.t.push(t);
        self.prim.push(prim);
        self.u.push(u);
        self.v.push(v);
        self.normal.extend(normal);
    }
}

/// The closest hit of every ray, as arrays: `t` (float32, inf on a miss), `prim` (int64 triangle
/// index, -1 on a miss), `u`, `v` (float32 barycentrics: the hit is `(1 - u - v) * v0 + u * v1 + v * v2`)
/// and `normal` (`(n, 3)` float32 unit geometric normal of the triangle hit, in its winding order).
/// Misses have `u = v = 0` and a zero normal.
#[pyclass(module = "boxwood", name = "RayHits", frozen, subclass)]
pub struct RayHits {
    #[pyo3(get)]
    t: Py<PyArray1<f32>>,
    #[pyo3(get)]
    prim: Py<PyArray1<i64>>,
    #[pyo3(get)]
    u: Py<PyArray1<f32>>,
    #[pyo3(get)]
    v: Py<PyArray1<f32>>,
    #[pyo3(get)]
    normal: Py<PyArray2<f32>>,
    rays: usize,
}

impl RayHits {
    pub fn new(py: Python<'_>, columns: HitColumns) -> PyResult<Self> {
        Ok(RayHits {
            rays: columns.t.len(),
            t: column(py, columns.t),
            prim: column(py, columns.prim),
            u: column(py, columns.u),
            v: column(py, columns.v),
            normal: rows_of(py, columns.normal, 3)?,
        })
    }
}

#[pymethods]
impl RayHits {
    /// Which rays hit something (`prim >= 0`).
    #[getter]
    fn hit<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::found(py, &self.prim)
    }

    fn __len__(&self) -> usize {
        self.rays
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let hits = arrays::found_count(py, &self.prim)?;
        Ok(format!("boxwood.RayHits({} rays, {hits} hits)", self.rays))
    }
}

/// Every hit of every ray in compressed sparse row form (Open3D's convention): the hits of ray `i` are
/// entries `offsets[i]:offsets[i + 1]` of the flat arrays, sorted by `t`. `ray` names each hit's ray;
/// `t`, `prim`, `u`, `v`, `normal` are as in `RayHits`, for hits only.
#[pyclass(module = "boxwood", name = "AllRayHits", frozen)]
pub struct AllRayHits {
    #[pyo3(get)]
    offsets: Py<PyArray1<i64>>,
    #[pyo3(get)]
    ray: Py<PyArray1<i64>>,
    #[pyo3(get)]
    t: Py<PyArray1<f32>>,
    #[pyo3(get)]
    prim: Py<PyArray1<i64>>,
    #[pyo3(get)]
    u: Py<PyArray1<f32>>,
    #[pyo3(get)]
    v: Py<PyArray1<f32>>,
    #[pyo3(get)]
    normal: Py<PyArray2<f32>>,
    rays: usize,
    hits: usize,
}

#[pymethods]
impl AllRayHits {
    /// The number of hits of each ray, int64 `(n,)`.
    #[getter]
    fn counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        arrays::counts(py, &self.offsets)
    }

    fn __len__(&self) -> usize {
        self.rays
    }

    fn __repr__(&self) -> String {
        format!("boxwood.AllRayHits({} rays, {} hits)", self.rays, self.hits)
    }
}

pub fn intersect(
    py: Python<'_>,
    bvh: &MeshBvh,
    mesh: &TriangleMesh,
    rays: Vec<Ray>,
    num_threads: Option<i64>,
) -> PyResult<RayHits> {
    let columns = threads::detached(py, num_threads, || {
        let mut hits = vec![None; rays.len()];
        bvh.intersect_batch(&rays, &mut hits);
        let mut columns = HitColumns::with_capacity(rays.len());
        for hit in &hits {
            columns.push(mesh, hit.as_ref());
        }
        columns
    })?;
    RayHits::new(py, columns)
}

pub fn occluded<'py>(
    py: Python<'py>,
    bvh: &MeshBvh,
    rays: Vec<Ray>,
    num_threads: Option<i64>,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let blocked = threads::detached(py, num_threads, || {
        let mut blocked = vec![false; rays.len()];
        bvh.occluded_batch(&rays, &mut blocked);
        blocked
    })?;
    Ok(PyArray1::from_vec(py, blocked))
}

pub fn intersect_all(
    py: Python<'_>,
    bvh: &MeshBvh,
    mesh: &TriangleMesh,
    rays: Vec<Ray>,
    num_threads: Option<i64>,
) -> PyResult<AllRayHits> {
    let (offsets, ray, columns) = threads::detached(py, num_threads, || {
        let all = bvh.intersect_all_batch(&rays);
        let mut columns = HitColumns::with_capacity(all.hits.len());
        for hit in &all.hits {
            columns.push(mesh, Some(hit));
        }
        let ray: Vec<i64> = (0..all.ray_count())
            .flat_map(|i| std::iter::repeat_n(i as i64, all.of_ray(i).len()))
            .collect();
        let offsets: Vec<i64> = all.offsets.iter().map(|&o| o as i64).collect();
        (offsets, ray, columns)
    })?;
    Ok(AllRayHits {
        rays: offsets.len() - 1,
        hits: columns.t.len(),
        offsets: column(py, offsets),
        ray: column(py, ray),
        t: column(py, columns.t),
        prim: column(py, columns.prim),
        u: column(py, columns.u),
        v: column(py, columns.v),
        normal: rows_of(py, columns.normal, 3)?,
    })
}
