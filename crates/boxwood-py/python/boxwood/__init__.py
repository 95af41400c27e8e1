"""boxwood: bounding volume hierarchies with numpy batch queries.

Build a BVH over a triangle mesh and query it with arrays of rays; every query and build releases the
GIL and runs on all cores (``num_threads=`` to choose). See docs/PYTHON.md in the repository.

>>> import boxwood, numpy as np
>>> mesh = boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
>>> bvh = boxwood.MeshBVH(mesh)
>>> hits = bvh.intersect(np.array([[0.25, 0.25, 1.0]]), np.array([[0.0, 0.0, -1.0]]))
>>> float(hits.t[0]), int(hits.prim[0])
(1.0, 0)
"""

from ._boxwood import (
    AllRayHits,
    BroadPhase,
    ClosestPoints,
    Mesh,
    MeshBVH,
    Overlaps,
    PairEvents,
    RayHits,
    Scene,
    SceneHits,
    __version__,
    load,
)

__all__ = [
    "AllRayHits",
    "BroadPhase",
    "ClosestPoints",
    "Mesh",
    "MeshBVH",
    "Overlaps",
    "PairEvents",
    "RayHits",
    "Scene",
    "SceneHits",
    "__version__",
    "load",
]
