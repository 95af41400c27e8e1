//! Ray queries from numpy arrays: closest hit, any hit, every hit, and their result classes.

use boxwood::{Hit, MeshBvh, TriangleMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays::{column, rows_of};
use crate::ray_arrays::RaySource;
use crate::{arrays, threads};

/// The unit geometric normal of a mesh triangle, following its winding `(v1 - v0) x (v2 - v0)`.
fn normal(mesh: &TriangleMesh, prim: u32) -> [f32; 3] {
    let [a, b, c] = mesh.triangle(prim as usize);
    (b - a).cross(c - a).normalize_or_zero().to_array()
}

/// One row of the hit columns.
pub struct HitRow {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
    pub normal: [f32; 3],
}

impl HitRow {
    /// A hit of a mesh triangle, with its normal.
    fn of_mesh(mesh: &TriangleMesh, h: &Hit) -> Self {
        Self {
            t: h.t,
            prim: h.prim,
            u: h.u,
            v: h.v,
            normal: normal(mesh, h.prim),
        }
    }
}

/// Per-hit arrays, in the order of the hits.
pub struct HitColumns {
    t: Vec<f32>,
    prim: Vec<i64>,
    u: Vec<f32>,
    v: Vec<f32>,
    normal: Vec<f32>,
}

/// The rows each task of [`HitColumns::fill`] writes.
const FILL_CHUNK: usize = 4096;

impl HitColumns {
    /// Row `i` from `row(i)` for every `i < n` (`None`: a miss, `t = inf`, `prim = -1`, `u = v = 0`,
    /// zero normal), in parallel chunks on the current pool: the queries run in `row`, and each
    /// hit's normal is read there too, while its triangle is still in cache.
    pub fn fill(n: usize, row: impl Fn(usize) -> Option<HitRow> + Sync) -> Self {
        use rayon::prelude::*;
        let mut columns = Self {
            t: vec![0.0; n],
            prim: vec![0; n],
            u: vec![0.0; n],
            v: vec![0.0; n],
            normal: vec![0.0; 3 * n],
        };
        let chunks: Vec<_> = columns
            .t
            .chunks_mut(FILL_CHUNK)
            .zip(columns.prim.chunks_mut(FILL_CHUNK))
            .zip(columns.u.chunks_mut(FILL_CHUNK))
            .zip(columns.v.chunks_mut(FILL_CHUNK))
            .zip(columns.normal.chunks_mut(3 * FILL_CHUNK))
            .collect();
        chunks
            .into_par_iter()
            .enumerate()
            .for_each(|(k, ((((t, prim), u), v), normal))| {
                for j in 0..t.len() {
                    match row(k * FILL_CHUNK + j) {
                        Some(h) => {
                            t[j] = h.t;
                            prim[j] = i64::from(h.prim);
                            u[j] = h.u;
                            v[j] = h.v;
                            normal[3 * j..3 * j + 3].copy_from_slice(&h.normal);
                        }
                        // u, v and the normal stay zero.
                        None => (t[j], prim[j]) = (f32::INFINITY, -1),
                    }
                }
            });
        columns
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
    rays: RaySource<'_>,
    num_threads: Option<i64>,
) -> PyResult<RayHits> {
    let columns = threads::detached(py, num_threads, || {
        HitColumns::fill(rays.len(), |i| {
            bvh.intersect_with_normal(&rays.ray(i))
                .map(|(h, normal)| HitRow {
                    t: h.t,
                    prim: h.prim,
                    u: h.u,
                    v: h.v,
                    normal: normal.to_array(),
                })
        })
    })?;
    RayHits::new(py, columns)
}

pub fn occluded<'py>(
    py: Python<'py>,
    bvh: &MeshBvh,
    rays: RaySource<'_>,
    num_threads: Option<i64>,
) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let blocked = threads::detached(py, num_threads, || {
        use rayon::prelude::*;
        (0..rays.len())
            .into_par_iter()
            .with_min_len(FILL_CHUNK)
            .map(|i| bvh.occluded(&rays.ray(i)))
            .collect()
    })?;
    Ok(PyArray1::from_vec(py, blocked))
}

pub fn intersect_all(
    py: Python<'_>,
    bvh: &MeshBvh,
    mesh: &TriangleMesh,
    rays: RaySource<'_>,
    num_threads: Option<i64>,
) -> PyResult<AllRayHits> {
    let (offsets, ray, columns) = threads::detached(py, num_threads, || {
        let all = bvh.intersect_all_batch(&rays.to_rays());
        let columns = HitColumns::fill(all.hits.len(), |i| {
            Some(HitRow::of_mesh(mesh, &all.hits[i]))
        });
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
