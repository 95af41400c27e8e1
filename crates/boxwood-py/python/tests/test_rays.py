"""Ray queries against a numpy brute force, and the handling of shapes, dtypes, limits and threads."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

import boxwood
from conftest import brute_closest, brute_hits, icosphere, in_threads, random_rays, soup

BUILDERS = ["sah", "median", "lbvh"]


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(1)
    vertices, faces = soup(rng, 300)
    origins, directions = random_rays(rng, 800, -1.0, 11.0)
    return vertices, faces, origins, directions


def normals_of(vertices, faces, prim):
    tri = np.asarray(vertices, np.float64)[faces[prim]]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.mark.parametrize("builder", BUILDERS)
@pytest.mark.parametrize(("t_min", "t_max"), [(0.0, np.inf), (2.0, np.inf), (0.0, 6.0), (1.0, 4.0)])
def test_intersect_matches_brute_force(scene, builder, t_min, t_max):
    vertices, faces, origins, directions = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces), builder)
    hits = bvh.intersect(origins, directions, t_min, t_max)
    t, prim, ambiguous = brute_closest(vertices, faces, origins, directions, t_min, t_max)
    clear = ~ambiguous
    assert clear.sum() > 0.9 * len(t), "too many ambiguous rays for the test to mean anything"
    assert (prim[clear] >= 0).sum() > 100, "the rays must hit"
    np.testing.assert_array_equal(hits.prim[clear], prim[clear])
    np.testing.assert_allclose(hits.t[clear], t[clear], rtol=1e-4)
    hit = clear & (prim >= 0)
    # Barycentrics reproduce the hit point; the normal is the triangle's, unit length, in its winding.
    tri = np.asarray(vertices, np.float64)[faces[prim[hit]]]
    u, v = hits.u[hit, None], hits.v[hit, None]
    point = (1 - u - v) * tri[:, 0] + u * tri[:, 1] + v * tri[:, 2]
    np.testing.assert_allclose(point, origins[hit] + t[hit, None] * directions[hit], atol=1e-3)
    np.testing.assert_allclose(hits.normal[hit], normals_of(vertices, faces, prim[hit]), atol=1e-5)
    miss = prim == -1
    assert np.isinf(hits.t[miss & clear]).all()
    assert (hits.normal[hits.prim == -1] == 0).all() and (hits.u[hits.prim == -1] == 0).all()
    # Dtypes of the results.
    assert hits.t.dtype == np.float32 and hits.prim.dtype == np.int64 and hits.normal.shape == (len(t), 3)
    np.testing.assert_array_equal(hits.hit, hits.prim >= 0)


@pytest.mark.parametrize(("t_min", "t_max"), [(0.0, np.inf), (1.0, 4.0)])
def test_occluded_and_intersect_all_match_brute_force(scene, t_min, t_max):
    vertices, faces, origins, directions = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    t, margin, hit = brute_hits(vertices, faces, origins, directions, t_min, t_max)
    clear = ~(np.abs(margin) < 1e-4).any(axis=1)
    assert clear.sum() > 0.9 * len(origins)
    occluded = bvh.occluded(origins, directions, t_min, t_max)
    np.testing.assert_array_equal(occluded[clear], hit[clear].any(axis=1))

    every = bvh.intersect_all(origins, directions, t_min, t_max)
    assert every.offsets[0] == 0 and every.offsets[-1] == len(every.t) and len(every) == len(origins)
    np.testing.assert_array_equal(every.counts, np.diff(every.offsets))
    np.testing.assert_array_equal(every.ray, np.repeat(np.arange(len(origins)), every.counts))
    for i in np.flatnonzero(clear):
        mine = slice(every.offsets[i], every.offsets[i + 1])
        expected = np.flatnonzero(hit[i])
        expected = expected[np.argsort(t[i, expected], kind="stable")]
        np.testing.assert_allclose(every.t[mine], t[i, expected], rtol=1e-4)
        assert sorted(every.prim[mine]) == sorted(expected), i
        assert (np.diff(every.t[mine]) >= 0).all()
    assert np.isin(every.prim, np.arange(len(faces))).all()


def test_ray_through_a_closed_sphere_hits_it_twice():
    vertices, faces = icosphere(3)
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    rng = np.random.default_rng(2)
    origins = rng.normal(size=(200, 3))
    origins *= 3 / np.linalg.norm(origins, axis=1, keepdims=True)
    directions = rng.uniform(-0.3, 0.3, (200, 3)) - origins
    every = bvh.intersect_all(origins, directions)
    assert (every.counts >= 2).all()
    first = bvh.intersect(origins, directions)
    np.testing.assert_array_equal(first.t, every.t[every.offsets[:-1]])


def test_dtypes_and_layouts_give_the_same_answers(scene):
    vertices, faces, origins, directions = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    o32, d32 = origins.astype(np.float32), directions.astype(np.float32)
    reference = bvh.intersect(o32, d32)
    reference_blocked = bvh.occluded(o32, d32)
    reference_all = bvh.intersect_all(o32, d32)
    wide_o = np.zeros((len(origins), 6), np.float32)
    wide_o[:, 1::2] = origins
    frozen_o, frozen_d = o32.copy(), d32.copy()
    frozen_o.flags.writeable = frozen_d.flags.writeable = False
    variants = [
        (origins, directions),  # float64
        (np.asfortranarray(origins), np.asfortranarray(directions)),
        # float32 but column-major: read in place only when C-ordered
        (np.asfortranarray(o32), np.asfortranarray(d32)),
        (wide_o[:, 1::2], directions[::1]),  # strided
        (frozen_o, frozen_d),  # read-only float32, read in place
        (o32.astype(">f4"), d32.astype(">f4")),  # big-endian float32: converted, not read in place
        (origins.tolist(), directions.tolist()),
    ]
    for o, d in variants:
        got = bvh.intersect(o, d)
        for name in ("t", "prim", "u", "v", "normal"):
            np.testing.assert_array_equal(getattr(got, name), getattr(reference, name), err_msg=name)
        np.testing.assert_array_equal(bvh.occluded(o, d), reference_blocked)
        every = bvh.intersect_all(o, d)
        np.testing.assert_array_equal(every.offsets, reference_all.offsets)
        np.testing.assert_array_equal(every.prim, reference_all.prim)


def test_results_are_copies_of_nothing_the_caller_owns(scene):
    # The rays are read in place; the results must not alias them, and changing the rays afterwards
    # must not change the results.
    vertices, faces, origins, directions = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    o32, d32 = origins.astype(np.float32), directions.astype(np.float32)
    hits = bvh.intersect(o32, d32)
    t, normal = hits.t.copy(), hits.normal.copy()
    o32[:] = np.nan
    d32[:] = 0.0
    np.testing.assert_array_equal(hits.t, t)
    np.testing.assert_array_equal(hits.normal, normal)
    assert not np.shares_memory(hits.t, o32) and not np.shares_memory(hits.normal, d32)
    assert (bvh.intersect(o32, d32).prim == -1).all()


def test_empty_inputs(scene):
    vertices, faces, _, _ = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    none = np.zeros((0, 3))
    hits = bvh.intersect(none, none)
    assert len(hits) == 0 and hits.t.shape == (0,) and hits.normal.shape == (0, 3)
    assert bvh.occluded(none, none).shape == (0,)
    every = bvh.intersect_all(none, none)
    assert every.offsets.tolist() == [0] and len(every.t) == 0
    assert bvh.contains(none).shape == (0,)
    empty = boxwood.MeshBVH(boxwood.Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    miss = empty.intersect([[0, 0, 0]], [[1, 0, 0]])
    assert miss.prim.tolist() == [-1] and np.isinf(miss.t).all()
    assert empty.stats["nodes"] == 0 and len(empty) == 0


def test_invalid_rays_miss(scene):
    vertices, faces, _, _ = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    origins = np.array([[5.0, 5, 5], [np.nan, 5, 5], [5, 5, 5]])
    directions = np.array([[0.0, 0, 0], [1.0, 0, 0], [np.nan, 0, 1]])
    assert bvh.intersect(origins, directions).prim.tolist() == [-1, -1, -1]
    assert not bvh.occluded(origins, directions).any()


@pytest.mark.parametrize(
    ("origins", "directions", "kwargs", "message"),
    [
        (np.zeros((4, 2)), np.zeros((4, 3)), {}, r"origins must have shape \(n, 3\), got \(4, 2\)"),
        (np.zeros((4, 3)), np.zeros(3), {}, r"directions must have shape \(n, 3\), got \(3,\)"),
        (np.zeros((4, 3)), np.zeros((5, 3)), {}, "same shape"),
        (np.zeros((4, 3)), np.zeros((4, 3, 1)), {}, "directions must have shape"),
        (np.zeros((1, 3)), np.ones((1, 3)), {"t_min": 2.0, "t_max": 1.0}, "t_min .* must not exceed t_max"),
        (np.zeros((1, 3)), np.ones((1, 3)), {"t_max": float("nan")}, "t_max must be a number"),
        (np.zeros((1, 3)), np.ones((1, 3)), {"num_threads": -1}, "num_threads must be"),
        (np.zeros((1, 3), bool), np.ones((1, 3)), {}, "origins must hold real numbers"),
        ([["a", "b", "c"]], np.ones((1, 3)), {}, "origins must hold real numbers"),
    ],
)
def test_bad_arguments_are_value_errors_naming_the_argument(scene, origins, directions, kwargs, message):
    vertices, faces, _, _ = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    for query in (bvh.intersect, bvh.occluded, bvh.intersect_all):
        with pytest.raises(ValueError, match=message):
            query(origins, directions, **kwargs)


def test_build_options_and_stats(scene):
    vertices, faces, _, _ = scene
    mesh = boxwood.Mesh(vertices, faces)
    for builder in BUILDERS:
        stats = boxwood.MeshBVH(mesh, builder, max_leaf_size=2, num_threads=1).stats
        assert stats["primitives"] == len(faces) and stats["max_leaf_size"] <= 2
        assert stats["nodes"] == 2 * stats["leaves"] - 1 and stats["depth"] > 0
        assert stats["sah_cost"] > 0 and stats["bytes"] > 0
    with pytest.raises(ValueError, match="unknown builder"):
        boxwood.MeshBVH(mesh, "octree")
    with pytest.raises(ValueError, match="max_leaf_size must be 1 to 255"):
        boxwood.MeshBVH(mesh, max_leaf_size=0)
    with pytest.raises(ValueError, match="bins must be"):
        boxwood.MeshBVH(mesh, bins=1)
    with pytest.raises(ValueError, match="boxwood.Mesh or have vertices and faces"):
        boxwood.MeshBVH(42)


def test_accepts_objects_with_vertices_and_faces(scene):
    vertices, faces, origins, directions = scene

    class Duck:
        pass

    duck = Duck()
    duck.vertices, duck.faces = vertices, faces
    a = boxwood.MeshBVH(duck).intersect(origins, directions)
    b = boxwood.MeshBVH(boxwood.Mesh(vertices, faces)).intersect(origins, directions)
    np.testing.assert_array_equal(a.prim, b.prim)


def test_results_do_not_depend_on_the_thread_count(scene):
    vertices, faces, origins, directions = scene
    origins, directions = np.tile(origins, (20, 1)), np.tile(directions, (20, 1))  # several chunks
    mesh = boxwood.Mesh(vertices, faces)
    runs = []
    for threads in (1, 2, 3, 0, None):
        bvh = boxwood.MeshBVH(mesh, num_threads=threads)
        hits = bvh.intersect(origins, directions, num_threads=threads)
        every = bvh.intersect_all(origins, directions, num_threads=threads)
        runs.append((hits.t, hits.prim, bvh.occluded(origins, directions, num_threads=threads), every.t,
                     every.prim, bvh.contains(origins, num_threads=threads), bvh.to_bytes()))
    for run in runs[1:]:
        for a, b in zip(runs[0], run):
            np.testing.assert_array_equal(a, b)


def test_many_python_threads_query_one_bvh_at_once(scene):
    vertices, faces, origins, directions = scene
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    rng = np.random.default_rng(5)
    batches = [random_rays(rng, 3000, -1.0, 11.0) for _ in range(8)]
    expected = [bvh.intersect(o, d) for o, d in batches]

    def work(i: int):
        return [bvh.intersect(*batches[i], num_threads=1 + i % 2) for _ in range(3)][-1]

    results = in_threads(work, len(batches))
    for i, e in enumerate(expected):
        np.testing.assert_array_equal(results[i].t, e.t)
        np.testing.assert_array_equal(results[i].prim, e.prim)


QUERIES = {
    "intersect_all": lambda bvh, scene, o, d: bvh.intersect_all(o, d, num_threads=1),
    "closest_point": lambda bvh, scene, o, d: bvh.closest_point(o, num_threads=1),
    "signed_distance": lambda bvh, scene, o, d: bvh.signed_distance(o, num_threads=1),
    "overlap_spheres": lambda bvh, scene, o, d: bvh.overlap_spheres(o, 0.05, num_threads=1),
    "scene.intersect": lambda bvh, scene, o, d: scene.intersect(o, d, num_threads=1),
}


@pytest.fixture(scope="module")
def big_sphere():
    mesh = boxwood.Mesh(*icosphere(5))
    scene = boxwood.Scene()
    scene.add_instance(scene.add_mesh(mesh), np.eye(4))
    scene.commit()
    rng = np.random.default_rng(6)
    return boxwood.MeshBVH(mesh), scene, *random_rays(rng, 300_000, -2.0, 2.0)


@pytest.mark.parametrize("name", QUERIES)
def test_queries_release_the_gil(big_sphere, name):
    bvh, scene, origins, directions = big_sphere
    run = QUERIES[name]
    start = time.perf_counter()
    run(bvh, scene, origins, directions)
    alone = time.perf_counter() - start
    done = threading.Event()

    def query() -> None:
        run(bvh, scene, origins, directions)
        done.set()

    worker = threading.Thread(target=query)
    last = time.perf_counter()
    longest_stall = 0.0
    worker.start()
    while not done.is_set():
        now = time.perf_counter()
        longest_stall = max(longest_stall, now - last)
        last = now
    worker.join()
    # Were the GIL held through the query, this loop would stall for the whole query; released, it
    # stalls only while the arrays are read and written (a few percent of the query).
    assert longest_stall < 0.5 * alone, (longest_stall, alone)
