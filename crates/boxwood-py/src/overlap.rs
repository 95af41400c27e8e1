//! Which triangles query boxes and spheres overlap (in CSR form), and triangle pairs that intersect,
//! between two meshes or within one.

use boxwood::geometry::Sphere;
use boxwood::{is_degenerate, Aabb, Affine3A, MeshBvh, TriangleMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use rayon::prelude::*;

use crate::arrays::{column, rows_of};
use crate::{arrays, threads};

/// The triangles each query overlaps, in compressed sparse row form (as `AllRayHits`): those of query
/// `i` are `prim[offsets[i]:offsets[i + 1]]`, ascending; `query` names each entry's query.
#[pyclass(module = "boxwood", name = "Overlaps", frozen)]
pub struct Overlaps {
    #[pyo3(get)]
    offsets: Py<PyArray1<i64>>,
    #[pyo3(get)]
    query: Py<PyArray1<i64>>,
    #[pyo3(get)]
    prim: Py<PyArray1<i64>>,
    queries: usize,
    entries: usize,
}

#[pymethods]
impl Overlaps {
    /// The number of triangles each query overlaps, int64 `(n,)`.
    #[getter]
    fn counts<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        arrays::counts(py, &self.offsets)
    }

    fn __len__(&self) -> usize {
        self.queries
    }

    fn __repr__(&self) -> String {
        format!(
            "boxwood.Overlaps({} queries, {} triangles)",
            self.queries, self.entries
        )
    }
}

/// The answers of every query (each a sorted list of triangles), in parallel, as CSR arrays.
fn csr<Q: Sync>(
    py: Python<'_>,
    queries: &[Q],
    num_threads: Option<i64>,
    overlapping: impl Fn(&Q) -> Vec<u32> + Sync + Send,
) -> PyResult<Overlaps> {
    let (offsets, query, prim) = threads::detached(py, num_threads, || {
        let found: Vec<Vec<u32>> = queries.par_iter().map(overlapping).collect();
        let mut offsets = Vec::with_capacity(found.len() + 1);
        offsets.push(0i64);
        let (mut query, mut prim) = (Vec::new(), Vec::new());
        for (i, f) in found.iter().enumerate() {
            query.extend(std::iter::repeat_n(i as i64, f.len()));
            prim.extend(f.iter().map(|&p| i64::from(p)));
            offsets.push(prim.len() as i64);
        }
        (offsets, query, prim)
    })?;
    Ok(Overlaps {
        queries: offsets.len() - 1,
        entries: prim.len(),
        offsets: column(py, offsets),
        query: column(py, query),
        prim: column(py, prim),
    })
}

/// The triangles (of nonzero area) whose bounding boxes overlap each query box (touching counts).
pub fn overlap_boxes(
    py: Python<'_>,
    bvh: &MeshBvh,
    mesh: &TriangleMesh,
    boxes: &Bound<'_, PyAny>,
    num_threads: Option<i64>,
) -> PyResult<Overlaps> {
    let queries = arrays::boxes(boxes, "boxes")?;
    csr(py, &queries, num_threads, |query| {
        bvh.bvh().overlapping(query, |_, id| {
            let triangle = mesh.triangle(id as usize);
            !is_degenerate(triangle) && query.overlaps(&Aabb::from_points(triangle))
        })
    })
}

/// The triangles that share a point with each closed ball; `radii` is one number for all or `(n,)`.
pub fn overlap_spheres(
    py: Python<'_>,
    bvh: &MeshBvh,
    centers: &Bound<'_, PyAny>,
    radii: &Bound<'_, PyAny>,
    num_threads: Option<i64>,
) -> PyResult<Overlaps> {
    let centers = arrays::vec3s(centers, "centers")?;
    let (shape, radii) = arrays::f64_values(radii, "radii")?;
    let radius: Box<dyn Fn(usize) -> f64> = match shape.as_slice() {
        [] => Box::new(|_| radii[0]),
        [n] if *n == centers.len() => Box::new(|i| radii[i]),
        _ => {
            return Err(arrays::shape_error(
                "radii",
                &format!("() or ({},) to match centers", centers.len()),
                &shape,
            ))
        }
    };
    let spheres: Vec<Sphere> = (0..centers.len())
        .map(|i| Sphere::new(centers[i], radius(i) as f32))
        .collect();
    csr(py, &spheres, num_threads, |s| bvh.triangles_in_sphere(s))
}

/// `(K, 2)` int64 from index pairs.
pub fn pair_array(py: Python<'_>, pairs: &[(u32, u32)]) -> PyResult<Py<PyArray2<i64>>> {
    let flat = pairs
        .iter()
        .flat_map(|&(a, b)| [i64::from(a), i64::from(b)])
        .collect();
    rows_of(py, flat, 2)
}

/// Triangle pairs `(of a, of b)` that intersect once `b` is placed by `transform`.
pub fn intersecting_pairs(
    py: Python<'_>,
    a: &MeshBvh,
    b: &MeshBvh,
    transform: &Affine3A,
    num_threads: Option<i64>,
) -> PyResult<Py<PyArray2<i64>>> {
    let pairs = threads::detached(py, num_threads, || {
        a.intersecting_triangle_pairs(b, transform)
    })?;
    pair_array(py, &pairs)
}

/// Triangle pairs `(i, j)`, `i < j`, of one mesh that intersect.
pub fn self_intersections(
    py: Python<'_>,
    bvh: &MeshBvh,
    skip_neighbours: bool,
    num_threads: Option<i64>,
) -> PyResult<Py<PyArray2<i64>>> {
    let pairs = threads::detached(py, num_threads, || {
        bvh.self_intersecting_triangle_pairs(skip_neighbours)
    })?;
    pair_array(py, &pairs)
}
