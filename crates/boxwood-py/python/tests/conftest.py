"""Shared pieces of the Python tests: numpy brute-force oracles, small meshes, the shared real meshes."""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Callable

import numpy as np
import pytest

import boxwood

REPO_ROOT = Path(__file__).resolve().parents[4]

# Barycentric and distance margin under which a ray-triangle pair counts as "on an edge": there the two
# implementations may legitimately disagree (float32 watertight test vs float64 Möller-Trumbore).
EDGE_MARGIN = 1e-4


def shared_dir() -> Path:
    """``$BOXWOOD_SHARED``, else ``shared/`` beside the repository (as the Rust tests find it)."""
    env = os.environ.get("BOXWOOD_SHARED")
    return Path(env) if env else REPO_ROOT.parent / "shared"


def real_mesh_path(name: str) -> Path:
    """A shared mesh, or a clear skip when the shared data is absent."""
    path = shared_dir() / "data" / "meshes" / "tri" / f"{name}.ply.gz"
    if not path.is_file():
        pytest.skip(f"{path} is absent (set BOXWOOD_SHARED to the shared data folder)")
    return path


def brute_hits(vertices: np.ndarray, faces: np.ndarray, origins: np.ndarray, directions: np.ndarray,
               t_min: float = 0.0, t_max: float = np.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ray against every triangle in float64 (Möller-Trumbore).

    Returns (t, margin, hit) arrays of shape (rays, triangles): the distance, how far the hit is from the
    triangle's edges and the range's ends (negative outside; small magnitude = ambiguous), and whether
    it is a hit."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)]
    o = np.asarray(origins, np.float64)[:, None, :]
    d = np.asarray(directions, np.float64)[:, None, :]
    v0, e1, e2 = tri[None, :, 0], (tri[:, 1] - tri[:, 0])[None], (tri[:, 2] - tri[:, 0])[None]
    p = np.cross(d, e2)
    det = np.einsum("rtk,rtk->rt", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = o - v0
        u = np.einsum("rtk,rtk->rt", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("rtk,rtk->rt", d, q) * inv
        t = np.einsum("rtk,rtk->rt", e2, q) * inv
        scale = np.maximum(np.abs(t), 1.0)
        margin = np.minimum.reduce([u, v, 1 - u - v, (t - t_min) / scale, (t_max - t) / scale])
    margin = np.where(np.isfinite(margin) & (np.abs(det) > 1e-12), margin, -1.0)
    return t, margin, margin > 0


def brute_closest(vertices, faces, origins, directions, t_min=0.0, t_max=np.inf):
    """The closest hit per ray by brute force: (t with inf on a miss, prim with -1, ambiguous mask).

    A ray is ambiguous when a triangle it nearly hits or nearly misses is within EDGE_MARGIN of an edge or
    of the range's ends, or when its two closest hits are closer than EDGE_MARGIN: the tests compare the
    other rays exactly."""
    t, margin, hit = brute_hits(vertices, faces, origins, directions, t_min, t_max)
    tt = np.where(hit, t, np.inf)
    prim = np.argmin(tt, axis=1) if tt.shape[1] else np.zeros(len(tt), np.int64)
    best = tt[np.arange(len(tt)), prim] if tt.shape[1] else np.full(len(tt), np.inf)
    prim = np.where(np.isfinite(best), prim, -1)
    near_edge = (np.abs(margin) < EDGE_MARGIN).any(axis=1)
    second = np.sort(tt, axis=1)[:, 1] if tt.shape[1] > 1 else np.full(len(tt), np.inf)
    with np.errstate(invalid="ignore"):  # inf - inf where a ray misses everything
        close_pair = np.isfinite(best) & (second - best < EDGE_MARGIN * np.maximum(best, 1.0))
    return best, prim, near_edge | close_pair


def random_rays(rng: np.random.Generator, n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """Origins uniform in a cube, directions uniform on the sphere (not unit length: scaled 0.5 to 2)."""
    origins = rng.uniform(lo, hi, (n, 3))
    directions = rng.normal(size=(n, 3))
    directions *= rng.uniform(0.5, 2.0, (n, 1)) / np.linalg.norm(directions, axis=1, keepdims=True)
    return origins, directions


def soup(rng: np.random.Generator, n: int, extent: float = 10.0, size: float = 1.5):
    """n random triangles in [0, extent]^3, unshared corners."""
    centres = rng.uniform(0, extent, (n, 1, 3))
    vertices = (centres + rng.uniform(-size, size, (n, 3, 3))).reshape(-1, 3)
    faces = np.arange(3 * n).reshape(n, 3)
    return vertices, faces


def icosphere(subdivisions: int = 3):
    """A closed unit sphere (outward winding), built without trimesh: an octahedron subdivided."""
    vertices = [np.array(v, float) for v in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))]
    faces = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = vertices[a] + vertices[b]
                vertices.append(m / np.linalg.norm(m))
                cache[key] = len(vertices) - 1
            return cache[key]

        nxt = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            nxt += [(a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca)]
        faces = nxt
    return np.array(vertices), np.array(faces, np.int64)


@pytest.fixture(scope="session")
def bunny() -> boxwood.Mesh:
    return boxwood.load(real_mesh_path("bunny"))


@pytest.fixture(scope="session")
def spot() -> boxwood.Mesh:
    return boxwood.load(real_mesh_path("spot"))


def brute_point_distances(vertices, faces, points) -> np.ndarray:
    """The distance from every point to every triangle in float64, (points, triangles): to the plane
    where the point projects inside the triangle, else to the nearest of its three edges."""
    tri = np.asarray(vertices, np.float64)[np.asarray(faces)][None]  # (1, m, 3, 3)
    p = np.asarray(points, np.float64)[:, None, :]  # (n, 1, 3)
    v0, e0, e1 = tri[..., 0, :], tri[..., 1, :] - tri[..., 0, :], tri[..., 2, :] - tri[..., 0, :]
    w = p - v0
    d00, d01, d11 = (e0 * e0).sum(-1), (e0 * e1).sum(-1), (e1 * e1).sum(-1)
    d20, d21 = (w * e0).sum(-1), (w * e1).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = d00 * d11 - d01 * d01
        b1, b2 = (d11 * d20 - d01 * d21) / denom, (d00 * d21 - d01 * d20) / denom
        normal = np.cross(e0, e1)
        plane = np.abs((w * normal).sum(-1)) / np.linalg.norm(normal, axis=-1)
    inside = (b1 >= 0) & (b2 >= 0) & (b1 + b2 <= 1)

    def segment(a, b):
        ab = b - a
        t = np.clip(((p - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0, 1)
        return np.linalg.norm(p - a - t[..., None] * ab, axis=-1)

    corners = [tri[..., k, :] for k in range(3)]
    edges = np.minimum.reduce([segment(corners[k], corners[(k + 1) % 3]) for k in range(3)])
    return np.where(inside, plane, edges)


def brute_triangle_pairs(vertices_a, faces_a, vertices_b, faces_b) -> tuple[np.ndarray, np.ndarray]:
    """Which triangles of a and b intersect, (triangles of a, triangles of b), and which pairs are too
    close to call. For triangles in general position (not coplanar) two triangles intersect exactly when
    an edge of one crosses the other: each edge is a ray with t in [0, 1] against every triangle."""

    def edges_against(v_edges, f_edges, v_tris, f_tris):
        corners = np.asarray(v_edges, np.float64)[np.asarray(f_edges)]  # (m, 3, 3)
        origins = corners.reshape(-1, 3)
        directions = np.roll(corners, -1, axis=1).reshape(-1, 3) - origins
        _, margin, hit = brute_hits(v_tris, f_tris, origins, directions, 0.0, 1.0)
        m = len(f_edges)
        return hit.reshape(m, 3, -1).any(1), (np.abs(margin) < 1e-6).reshape(m, 3, -1).any(1)

    hit_ab, near_ab = edges_against(vertices_a, faces_a, vertices_b, faces_b)
    hit_ba, near_ba = edges_against(vertices_b, faces_b, vertices_a, faces_a)
    return hit_ab | hit_ba.T, near_ab | near_ba.T


def csr_sets(offsets, prim) -> list[set[int]]:
    """The entries of each row of a CSR result, as sets."""
    return [set(prim[offsets[i]:offsets[i + 1]].tolist()) for i in range(len(offsets) - 1)]


def in_threads(work: Callable[[int], object], count: int) -> list:
    """`work(i)` for i in range(count), each on its own Python thread at once; the results in order.
    An exception in any thread fails the caller."""
    results: list = [None] * count
    errors: list[BaseException] = []

    def run(i: int) -> None:
        try:
            results[i] = work(i)
        except BaseException as e:  # noqa: BLE001 - re-raised below
            errors.append(e)

    threads = [threading.Thread(target=run, args=(i,)) for i in range(count)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    return results


def trimesh_copy(mesh: "boxwood.Mesh"):
    """The mesh as a trimesh.Trimesh (float64, unprocessed), or a clear skip without trimesh."""
    trimesh = pytest.importorskip("trimesh")
    return trimesh.Trimesh(mesh.vertices.astype(np.float64), mesh.faces, process=False)
