//! `boxwood.MeshBVH`: the build, its statistics, bytes and pickling, and the table of query methods
//! (each delegating to the file of its concern).

use std::sync::{Arc, OnceLock};

use boxwood::build::Quality;
use boxwood::layout::serialize::{decode_mesh_bvh, encode_mesh_bvh};
use boxwood::scene::ClosedMesh;
use boxwood::{BuildConfig, BuilderKind, Layout, MeshBvh, TriangleMesh};
use numpy::{PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict, PyTuple, PyType};

use crate::mesh::PyMesh;
use crate::overlap::Overlaps;
use crate::proximity::ClosestPoints;
use crate::ray_arrays::RayArrays;
use crate::rays::{AllRayHits, RayHits};
use crate::{arrays, contains, errors, overlap, proximity, rays, threads};

/// A BVH over a triangle mesh, ready for batch queries from numpy arrays.
///
/// Every query and the build release the GIL and run on `num_threads` threads (default: all cores).
/// Results never depend on the thread count.
///
/// >>> import boxwood, numpy as np
/// >>> mesh = boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
/// >>> bvh = boxwood.MeshBVH(mesh)
/// >>> hits = bvh.intersect([[0.25, 0.25, 1.0]], [[0.0, 0.0, -1.0]])
/// >>> hits.t.tolist(), hits.prim.tolist()
/// ([1.0], [0])
#[pyclass(module = "boxwood", name = "MeshBVH", frozen)]
pub struct PyMeshBvh {
    mesh: Arc<TriangleMesh>,
    bvh: MeshBvh,
    /// The pseudo-normals of signed distance, made on its first call (or why the mesh has none).
    closed: OnceLock<Result<ClosedMesh, String>>,
}

impl PyMeshBvh {
    fn new(mesh: Arc<TriangleMesh>, bvh: MeshBvh) -> Self {
        Self {
            mesh,
            bvh,
            closed: OnceLock::new(),
        }
    }
}

/// A `boxwood.Mesh`, or anything with `vertices` and `faces` arrays (a `trimesh.Trimesh`).
pub fn mesh_of(obj: &Bound<'_, PyAny>) -> PyResult<Arc<TriangleMesh>> {
    if let Ok(mesh) = obj.cast::<PyMesh>() {
        return Ok(mesh.get().inner.clone());
    }
    match (obj.getattr("vertices"), obj.getattr("faces")) {
        (Ok(vertices), Ok(faces)) => Ok(PyMesh::py_new(&vertices, &faces)?.inner),
        _ => Err(errors::value(format!(
            "mesh must be a boxwood.Mesh or have vertices and faces arrays, got {}",
            obj.get_type().name()?
        ))),
    }
}

/// The build settings: a `quality` preset or a `builder` (not both: a preset names its builder), with
/// `max_leaf_size` and `bins` on top. Neither: the `"balanced"` preset, the binned SAH.
fn parse_layout(layout: &str) -> PyResult<Layout> {
    layout.parse().map_err(errors::core)
}

pub fn build_config(
    builder: Option<&str>,
    quality: Option<&str>,
    max_leaf_size: Option<u32>,
    bins: Option<usize>,
) -> PyResult<BuildConfig> {
    let defaults = match (builder, quality) {
        (Some(b), Some(q)) => {
            return Err(errors::value(format!(
                "give builder ({b:?}) or quality ({q:?}), not both: each quality preset chooses its builder"
            )))
        }
        (Some(b), None) => BuildConfig::new(b.parse::<BuilderKind>().map_err(errors::core)?),
        (None, q) => q
            .unwrap_or("balanced")
            .parse::<Quality>()
            .map_err(errors::core)?
            .config(),
    };
    Ok(BuildConfig {
        max_leaf_size: max_leaf_size.unwrap_or(defaults.max_leaf_size),
        bins: bins.unwrap_or(defaults.bins),
        ..defaults
    })
}

#[pymethods]
impl PyMeshBvh {
    #[new]
    #[pyo3(signature = (
        mesh, builder = None, *, quality = None, layout = "auto", max_leaf_size = None, bins = None,
        num_threads = None
    ))]
    #[allow(clippy::too_many_arguments)] // the Python keywords, one per build setting
    fn py_new(
        py: Python<'_>,
        mesh: &Bound<'_, PyAny>,
        builder: Option<&str>,
        quality: Option<&str>,
        layout: &str,
        max_leaf_size: Option<u32>,
        bins: Option<usize>,
        num_threads: Option<i64>,
    ) -> PyResult<Self> {
        let mesh = mesh_of(mesh)?;
        let config = build_config(builder, quality, max_leaf_size, bins)?;
        let layout = parse_layout(layout)?;
        let bvh = threads::detached(py, num_threads, || {
            MeshBvh::with_layout(&mesh, &config, layout)
        })?
        .map_err(errors::core)?;
        Ok(Self::new(mesh, bvh))
    }

    /// The traversal layout the ray queries use: `"bvh2"`, `"bvh4"` or `"bvh8"` (`"auto"` resolved).
    #[getter]
    fn layout(&self) -> &'static str {
        self.bvh.layout().name()
    }

    /// The mesh the BVH was built over.
    #[getter]
    fn mesh(&self) -> PyMesh {
        PyMesh {
            inner: self.mesh.clone(),
        }
    }

    /// Size and quality: nodes, leaves, primitives, depth, SAH cost, leaf sizes, and bytes (the tree,
    /// its traversal layout and the triangle copies, not counting the mesh).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.bvh.bvh().stats();
        let d = PyDict::new(py);
        d.set_item("nodes", s.nodes)?;
        d.set_item("leaves", s.leaves)?;
        d.set_item("primitives", s.primitives)?;
        d.set_item("depth", s.depth)?;
        d.set_item("sah_cost", s.sah_cost)?;
        d.set_item("average_leaf_size", s.average_leaf_size)?;
        d.set_item("max_leaf_size", s.max_leaf_size)?;
        d.set_item("bytes", self.bvh.bytes())?;
        Ok(d)
    }

    fn __len__(&self) -> usize {
        self.bvh.triangle_count()
    }

    fn __repr__(&self) -> String {
        let s = self.bvh.bvh().stats();
        format!(
            "boxwood.MeshBVH({} triangles, {} nodes, depth {}, SAH cost {:.2})",
            s.primitives, s.nodes, s.depth, s.sah_cost
        )
    }

    /// The closest hit of each ray `origins[i] + t * directions[i]` with `t_min < t < t_max`
    /// (`t` in units of the direction's length; directions need not be unit). Returns `RayHits`.
    #[pyo3(signature = (origins, directions, t_min = 0.0, t_max = f64::INFINITY, *, num_threads = None))]
    fn intersect(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_min: f64,
        t_max: f64,
        num_threads: Option<i64>,
    ) -> PyResult<RayHits> {
        let rays = RayArrays::new(origins, directions, t_min, t_max)?;
        rays::intersect(py, &self.bvh, rays.source(), num_threads)
    }

    /// True for each ray that hits anything with `t_min < t < t_max`; bool `(n,)`.
    #[pyo3(signature = (origins, directions, t_min = 0.0, t_max = f64::INFINITY, *, num_threads = None))]
    fn occluded<'py>(
        &self,
        py: Python<'py>,
        origins: &Bound<'py, PyAny>,
        directions: &Bound<'py, PyAny>,
        t_min: f64,
        t_max: f64,
        num_threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let rays = RayArrays::new(origins, directions, t_min, t_max)?;
        rays::occluded(py, &self.bvh, rays.source(), num_threads)
    }

    /// Every hit of each ray with `t_min < t < t_max`, sorted by `t`, in CSR form. Returns `AllRayHits`.
    #[pyo3(signature = (origins, directions, t_min = 0.0, t_max = f64::INFINITY, *, num_threads = None))]
    fn intersect_all(
        &self,
        py: Python<'_>,
        origins: &Bound<'_, PyAny>,
        directions: &Bound<'_, PyAny>,
        t_min: f64,
        t_max: f64,
        num_threads: Option<i64>,
    ) -> PyResult<AllRayHits> {
        let rays = RayArrays::new(origins, directions, t_min, t_max)?;
        rays::intersect_all(py, &self.bvh, &self.mesh, rays.source(), num_threads)
    }

    /// True for each point inside the (closed) mesh; bool `(n,)`. Ray parity: three rays in fixed
    /// generic directions vote, each saying "inside" when it crosses the surface an odd number of times.
    #[pyo3(signature = (points, *, num_threads = None))]
    fn contains<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        num_threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        contains::contains(py, &self.bvh, points, num_threads)
    }

    /// The closest point of the mesh to each point within `max_distance` (inclusive; default: any
    /// distance; a small one makes the query faster). Returns `ClosestPoints`: `points`, `distance`,
    /// `prim` (-1 where nothing is within `max_distance`, and for NaN points), barycentrics `u`, `v`.
    /// Where several triangles are equally close, any one of them may be reported.
    ///
    /// >>> import boxwood, numpy as np
    /// >>> bvh = boxwood.MeshBVH(boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    /// >>> c = bvh.closest_point([[0.25, 0.25, 2.0], [4.0, 0.0, 0.0]], max_distance=2.5)
    /// >>> c.points.tolist(), c.distance.tolist(), c.prim.tolist()
    /// ([[0.25, 0.25, 0.0], [nan, nan, nan]], [2.0, inf], [0, -1])
    #[pyo3(signature = (points, max_distance = f64::INFINITY, *, num_threads = None))]
    fn closest_point(
        &self,
        py: Python<'_>,
        points: &Bound<'_, PyAny>,
        max_distance: f64,
        num_threads: Option<i64>,
    ) -> PyResult<ClosestPoints> {
        proximity::closest_point(py, &self.bvh, points, max_distance, num_threads)
    }

    /// The distance from each point to the surface, **negative inside** the closed mesh, positive
    /// outside (trimesh's `proximity.signed_distance` uses the opposite sign: positive inside); float32
    /// `(n,)`, NaN for a NaN point. The sign comes from the angle-weighted pseudo-normal at the
    /// closest point, so it is exact wherever the closest point is. `ValueError` unless the mesh is
    /// closed and consistently oriented (the message names an edge that shows it). The first call
    /// makes the normals and keeps them, with a copy of the tree.
    ///
    /// >>> import boxwood, numpy as np
    /// >>> tetra = boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
    /// ...                      [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    /// >>> d = boxwood.MeshBVH(tetra).signed_distance([[0.1, 0.1, 0.1], [0.0, 0.0, -2.0]])
    /// >>> d.dtype, [round(float(x), 4) for x in d]
    /// (dtype('float32'), [-0.1, 2.0])
    #[pyo3(signature = (points, *, num_threads = None))]
    fn signed_distance<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
        num_threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        proximity::signed_distance(py, &self.closed, &self.mesh, &self.bvh, points, num_threads)
    }

    /// The triangles whose bounding boxes overlap each query box (touching counts; degenerate
    /// triangles never). `boxes`: `(n, 2, 3)` (minimum and maximum corner) or `(n, 6)` (`min_x, min_y,
    /// min_z, max_x, max_y, max_z`); a box with a minimum above its maximum, or with a NaN, overlaps
    /// nothing. Returns `Overlaps` (CSR, each query's triangles ascending).
    ///
    /// >>> import boxwood, numpy as np
    /// >>> bvh = boxwood.MeshBVH(boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    /// >>> bvh.overlap([[[0.5, 0.5, -1], [2, 2, 1]], [[2, 2, 2], [3, 3, 3]]]).offsets.tolist()
    /// [0, 1, 1]
    #[pyo3(signature = (boxes, *, num_threads = None))]
    fn overlap(
        &self,
        py: Python<'_>,
        boxes: &Bound<'_, PyAny>,
        num_threads: Option<i64>,
    ) -> PyResult<Overlaps> {
        overlap::overlap_boxes(py, &self.bvh, &self.mesh, boxes, num_threads)
    }

    /// The triangles that share a point with each closed ball (the exact triangle-ball test).
    /// `centers` `(n, 3)`, `radii` one number or `(n,)`; a ball with a negative or NaN radius or a NaN
    /// center overlaps nothing. Returns `Overlaps` (CSR, each query's triangles ascending).
    ///
    /// >>> import boxwood, numpy as np
    /// >>> bvh = boxwood.MeshBVH(boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    /// >>> bvh.overlap_spheres([[0.5, 0.5, 0.5], [0.5, 0.5, 0.5]], [0.5, 0.4]).counts.tolist()
    /// [1, 0]
    #[pyo3(signature = (centers, radii, *, num_threads = None))]
    fn overlap_spheres(
        &self,
        py: Python<'_>,
        centers: &Bound<'_, PyAny>,
        radii: &Bound<'_, PyAny>,
        num_threads: Option<i64>,
    ) -> PyResult<Overlaps> {
        overlap::overlap_spheres(py, &self.bvh, centers, radii, num_threads)
    }

    /// The pairs `(triangle of self, triangle of other)` that intersect (exact triangle-triangle test;
    /// touching counts) once `other` is placed by `transform` (`(3, 4)` or `(4, 4)`, mapping `other`'s
    /// coordinates into this mesh's; default: identity). int64 `(K, 2)`, sorted.
    ///
    /// >>> import boxwood, numpy as np
    /// >>> bvh = boxwood.MeshBVH(boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]]))
    /// >>> upright = [[1, 0, 0, 0.1], [0, 0, -1, 0], [0, 1, 0, -0.5]]  # a quarter turn about x, moved
    /// >>> bvh.intersecting_pairs(bvh, upright).tolist()
    /// [[0, 0]]
    /// >>> bvh.intersecting_pairs(bvh, [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 1]]).shape  # moved up by 1
    /// (0, 2)
    #[pyo3(signature = (other, transform = None, *, num_threads = None))]
    fn intersecting_pairs<'py>(
        &self,
        py: Python<'py>,
        other: &Bound<'py, PyMeshBvh>,
        transform: Option<&Bound<'py, PyAny>>,
        num_threads: Option<i64>,
    ) -> PyResult<Py<PyArray2<i64>>> {
        let transform = arrays::transform(transform, "transform")?;
        overlap::intersecting_pairs(py, &self.bvh, &other.get().bvh, &transform, num_threads)
    }

    /// The pairs `(i, j)`, `i < j`, of this mesh's triangles that intersect (exact test), int64
    /// `(K, 2)`, sorted. Neighbours always touch: with `skip_neighbours` (the default) pairs that share
    /// a corner position are left out, leaving those that cut through each other or touch elsewhere.
    ///
    /// >>> import boxwood, numpy as np
    /// >>> sheet = boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -1], [0.3, 0.3, -1], [0.25, 0.25, 1]], [[0, 1, 2], [3, 4, 5]])
    /// >>> boxwood.MeshBVH(sheet).self_intersections().tolist()
    /// [[0, 1]]
    #[pyo3(signature = (skip_neighbours = true, *, num_threads = None))]
    fn self_intersections(
        &self,
        py: Python<'_>,
        skip_neighbours: bool,
        num_threads: Option<i64>,
    ) -> PyResult<Py<PyArray2<i64>>> {
        overlap::self_intersections(py, &self.bvh, skip_neighbours, num_threads)
    }

    /// The mesh and the tree in boxwood's versioned, checksummed byte format.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = py
            .detach(|| encode_mesh_bvh(&self.mesh, self.bvh.bvh()))
            .map_err(errors::core)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A BVH from `to_bytes()` output, without building again, traversed in `layout`. Everything is
    /// checked (length, checksum, mesh, tree structure, triangles inside their leaves): bad bytes raise
    /// `ValueError`.
    #[classmethod]
    #[pyo3(signature = (data, layout = "auto"))]
    fn from_bytes(
        cls: &Bound<'_, PyType>,
        data: &Bound<'_, PyAny>,
        layout: &str,
    ) -> PyResult<Self> {
        let layout = parse_layout(layout)?;
        let py = cls.py();
        // Any bytes-like object (bytearray, memoryview) through `bytes(data)`.
        let data = match data.cast::<PyBytes>() {
            Ok(bytes) => bytes.clone(),
            Err(_) => py
                .get_type::<PyBytes>()
                .call1((data,))?
                .cast_into::<PyBytes>()?,
        };
        let data = data.as_bytes();
        let (mesh, bvh) = py
            .detach(|| {
                let (mesh, bvh) = decode_mesh_bvh(data)?;
                let bvh = MeshBvh::from_bvh_with_layout(&mesh, bvh, layout)?;
                Ok::<_, boxwood::Error>((mesh, bvh))
            })
            .map_err(errors::core)?;
        Ok(Self::new(Arc::new(mesh), bvh))
    }

    /// Pickles as `MeshBVH.from_bytes(self.to_bytes(), self.layout)`: no rebuild on unpickling.
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyTuple>)> {
        let py = slf.py();
        let from_bytes = slf.get_type().getattr("from_bytes")?;
        let this = slf.get();
        let args = (this.to_bytes(py)?, this.layout()).into_pyobject(py)?;
        Ok((from_bytes, args))
    }
}
