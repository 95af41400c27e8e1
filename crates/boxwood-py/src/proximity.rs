//! Closest points and signed distances of query points, and their result class.

use std::sync::OnceLock;

use boxwood::scene::ClosedMesh;
use boxwood::{ClosestPoint, MeshBvh, TriangleMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;

use crate::arrays::{column, rows_of};
use crate::{arrays, errors, threads};

/// The closest point of the mesh to each query point, as arrays: `points` (`(n, 3)` float32, NaN where
/// none was found), `distance` (float32, inf where none), `prim` (int64 triangle index, -1 where none),
/// `u`, `v` (float32 barycentrics on that triangle: the point is `(1 - u - v) * v0 + u * v1 + v * v2`;
/// 0 where none). None is found for a NaN or infinite query point, an empty mesh, or nothing within
/// `max_distance`.
#[pyclass(module = "boxwood", name = "ClosestPoints", frozen)]
pub struct ClosestPoints {
    #[pyo3(get)]
    points: Py<PyArray2<f32>>,
    #[pyo3(get)]
    distance: Py<PyArray1<f32>>,
    #[pyo3(get)]
    prim: Py<PyArray1<i64>>,
    #[pyo3(get)]
    u: Py<PyArray1<f32>>,
    #[pyo3(get)]
    v: Py<PyArray1<f32>>,
    queries: usize,
}

#[pymethods]
impl ClosestPoints {
    /// Which query points found a closest point (`prim >= 0`).
    #[getter]
    fn found<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::found(py, &self.prim)
    }

    fn __len__(&self) -> usize {
        self.queries
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let found = arrays::found_count(py, &self.prim)?;
        Ok(format!(
            "boxwood.ClosestPoints({} queries, {found} found)",
            self.queries
        ))
    }
}

pub fn closest_point(
    py: Python<'_>,
    bvh: &MeshBvh,
    points: &Bound<'_, PyAny>,
    max_distance: f64,
    num_threads: Option<i64>,
) -> PyResult<ClosestPoints> {
    let points = arrays::vec3s(points, "points")?;
    let max_distance = arrays::limit(max_distance, "max_distance")?;
    if max_distance < 0.0 {
        return Err(errors::value(format!(
            "max_distance must not be negative, got {max_distance}"
        )));
    }
    // Queried in Morton order: faster on scattered points, the same answers.
    let found = threads::detached(py, num_threads, || {
        bvh.closest_points_within(&points, max_distance)
    })?;
    let n = found.len();
    let (mut at, mut distance) = (Vec::with_capacity(3 * n), Vec::with_capacity(n));
    let (mut prim, mut u, mut v) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    for c in &found {
        let (point, d, p, cu, cv) = match c {
            Some(ClosestPoint {
                point,
                distance,
                prim,
                u,
                v,
                ..
            }) => (point.to_array(), *distance, i64::from(*prim), *u, *v),
            None => ([f32::NAN; 3], f32::INFINITY, -1, 0.0, 0.0),
        };
        at.extend(point);
        distance.push(d);
        prim.push(p);
        u.push(cu);
        v.push(cv);
    }
    Ok(ClosestPoints {
        points: rows_of(py, at, 3)?,
        distance: column(py, distance),
        prim: column(py, prim),
        u: column(py, u),
        v: column(py, v),
        queries: n,
    })
}

/// The signed distance of each point, negative inside; NaN for a NaN or infinite point. The
/// pseudo-normals (and the closedness check) are made on the first call over a copy of the tree, and
/// kept; a mesh that is not closed raises `ValueError` with the edge that shows it, on every call.
pub fn signed_distance<'py>(
    py: Python<'py>,
    closed: &OnceLock<Result<ClosedMesh, String>>,
    mesh: &TriangleMesh,
    bvh: &MeshBvh,
    points: &Bound<'py, PyAny>,
    num_threads: Option<i64>,
) -> PyResult<Bound<'py, PyArray1<f32>>> {
    let points = arrays::vec3s(points, "points")?;
    let distances = threads::detached(py, num_threads, || {
        let closed = closed.get_or_init(|| {
            ClosedMesh::from_mesh_bvh(mesh, bvh.clone()).map_err(|e| {
                format!("signed_distance needs a closed, consistently oriented mesh: {e}")
            })
        });
        closed.as_ref().map(|closed| {
            closed
                .signed_distances(&points)
                .into_iter()
                .map(|d| d.unwrap_or(f32::NAN))
                .collect::<Vec<f32>>()
        })
    })?
    .map_err(|e| errors::value(e.clone()))?;
    Ok(PyArray1::from_vec(py, distances))
}
