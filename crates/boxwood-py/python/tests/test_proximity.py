"""closest_point() and signed_distance() against a numpy brute force, trimesh, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import boxwood
from conftest import brute_point_distances, icosphere, in_threads, soup, trimesh_copy

TIE = 1e-4  # distance gap under which two triangles count as equally close


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(31)
    vertices, faces = soup(rng, 250)
    points = rng.uniform(-3.0, 13.0, (600, 3))
    mesh = boxwood.Mesh(vertices, faces)
    # The oracle on the float32 vertices the BVH holds.
    return mesh, points, brute_point_distances(mesh.vertices, faces, points)


def check_closest(mesh, points, found, distances, max_distance=np.inf):
    """`found` (ClosestPoints) against the brute-force (points, triangles) distances."""
    best = distances.min(axis=1)
    has = best <= max_distance
    clear = np.abs(best - max_distance) > TIE * np.maximum(best, 1.0)
    np.testing.assert_array_equal(found.prim[clear] >= 0, has[clear])
    ok = found.prim >= 0
    np.testing.assert_allclose(found.distance[ok], best[ok], rtol=1e-5, atol=1e-6)
    # The reported triangle is a closest one (any one of a tie), and the point lies on it.
    np.testing.assert_allclose(distances[ok, found.prim[ok]], best[ok], rtol=1e-5, atol=1e-6)
    tri = mesh.vertices.astype(np.float64)[mesh.faces[found.prim[ok]]]
    u, v = found.u[ok, None], found.v[ok, None]
    assert ((u >= 0) & (v >= 0) & (u + v <= 1 + 1e-6)).all()
    np.testing.assert_allclose((1 - u - v) * tri[:, 0] + u * tri[:, 1] + v * tri[:, 2], found.points[ok],
                               atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(points[ok] - found.points[ok], axis=1), found.distance[ok],
                               rtol=1e-5, atol=1e-5)
    assert np.isnan(found.points[~ok]).all() and np.isinf(found.distance[~ok]).all()
    assert (found.prim[~ok] == -1).all() and (found.u[~ok] == 0).all()
    return ok


@pytest.mark.parametrize("layout", ["bvh2", "bvh8"])
def test_closest_point_matches_brute_force(scene, layout):
    mesh, points, distances = scene
    found = boxwood.MeshBVH(mesh, layout=layout).closest_point(points)
    assert found.points.shape == (len(points), 3) and found.points.dtype == np.float32
    assert found.prim.dtype == np.int64 and found.distance.dtype == np.float32 and len(found) == len(points)
    assert check_closest(mesh, points, found, distances).all()
    np.testing.assert_array_equal(found.found, found.prim >= 0)


@pytest.mark.parametrize("max_distance", [0.0, 0.3, 1.0, 2.5])
def test_max_distance_limits_the_search(scene, max_distance):
    mesh, points, distances = scene
    bvh = boxwood.MeshBVH(mesh)
    found = bvh.closest_point(points, max_distance)
    ok = check_closest(mesh, points, found, distances, max_distance)
    if max_distance >= 1.0:
        assert 0 < ok.sum() < len(points)
    anywhere = bvh.closest_point(points)
    np.testing.assert_array_equal(found.distance[ok], anywhere.distance[ok])


def test_points_on_the_surface_and_invalid_points():
    vertices, faces = icosphere(2)
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    on = bvh.closest_point(vertices)
    assert on.distance.max() < 1e-6 and (on.prim >= 0).all()
    bad = bvh.closest_point([[np.nan, 0, 0], [np.inf, 0, 0], [0, 0, 0]])
    assert bad.prim.tolist()[:2] == [-1, -1] and bad.prim[2] >= 0
    empty = boxwood.MeshBVH(boxwood.Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    assert empty.closest_point([[0, 0, 0]]).prim.tolist() == [-1]
    none = bvh.closest_point(np.zeros((0, 3)))
    assert len(none) == 0 and none.points.shape == (0, 3)
    assert bvh.signed_distance(np.zeros((0, 3))).shape == (0,)


def test_dtypes_layouts_and_threads_give_the_same_answers(scene):
    mesh, points, _ = scene
    bvh = boxwood.MeshBVH(mesh)
    reference = bvh.closest_point(points.astype(np.float32))
    strided = np.zeros((len(points), 6))
    strided[:, ::2] = points
    for variant in (points, np.asfortranarray(points), strided[:, ::2], points.tolist()):
        for threads in (None, 1, 2):
            got = bvh.closest_point(variant, num_threads=threads)
            np.testing.assert_array_equal(got.prim, reference.prim)
            np.testing.assert_array_equal(got.points, reference.points)


@pytest.mark.parametrize(
    ("points", "kwargs", "message"),
    [
        (np.zeros((4, 2)), {}, r"points must have shape \(n, 3\), got \(4, 2\)"),
        (np.zeros(3), {}, r"points must have shape \(n, 3\), got \(3,\)"),
        (np.zeros((2, 3), bool), {}, "points must hold real numbers"),
        (np.zeros((2, 3)), {"max_distance": float("nan")}, "max_distance must be a number"),
        (np.zeros((2, 3)), {"max_distance": -1.0}, "max_distance must not be negative"),
        (np.zeros((2, 3)), {"num_threads": -2}, "num_threads must be"),
    ],
)
def test_bad_arguments_are_value_errors(scene, points, kwargs, message):
    mesh, _, _ = scene
    with pytest.raises(ValueError, match=message):
        boxwood.MeshBVH(mesh).closest_point(points, **kwargs)


def closed_sphere():
    vertices, faces = icosphere(3)
    return boxwood.Mesh(vertices, faces), vertices, faces


def test_signed_distance_on_a_sphere_matches_brute_force():
    mesh, vertices, faces = closed_sphere()
    rng = np.random.default_rng(32)
    points = rng.uniform(-1.6, 1.6, (3000, 3))
    r = np.linalg.norm(points, axis=1)
    points = points[np.abs(r - 1) > 0.05]  # the facets lie within 0.01 of the unit sphere
    inside = np.linalg.norm(points, axis=1) < 1
    magnitude = brute_point_distances(mesh.vertices, faces, points).min(axis=1)
    for layout in ("bvh2", "bvh8"):
        bvh = boxwood.MeshBVH(mesh, layout=layout)
        d = bvh.signed_distance(points)
        assert d.dtype == np.float32 and d.shape == (len(points),)
        np.testing.assert_array_equal(d < 0, inside)
        np.testing.assert_allclose(np.abs(d), magnitude, rtol=1e-5, atol=1e-6)
        # Inward-facing triangles enclose the same volume: the sign follows the volume, not the winding.
        flipped = boxwood.MeshBVH(boxwood.Mesh(vertices, faces[:, ::-1]), layout=layout)
        again = flipped.signed_distance(points)
        np.testing.assert_array_equal(again < 0, inside)
        np.testing.assert_allclose(again, d, rtol=1e-6, atol=1e-7)
    # Points on corners, edges and faces (where the pseudo-normal matters) just off the surface.
    normals = vertices / np.linalg.norm(vertices, axis=1, keepdims=True)
    for s in (1e-3, -1e-3):
        np.testing.assert_array_equal(bvh.signed_distance(vertices + s * normals) > 0, s > 0)
    tri = mesh.vertices.astype(np.float64)[faces]
    mids = np.concatenate([(tri[:, 0] + tri[:, 1]) / 2, tri.mean(1)])
    for s in (1.001, 0.999):
        np.testing.assert_array_equal(bvh.signed_distance(s * mids) > 0, s > 1)


def test_signed_distance_needs_a_closed_mesh():
    vertices, faces = icosphere(2)
    open_mesh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces[1:]))
    for _ in range(2):  # the answer is kept: the same error every time
        with pytest.raises(ValueError, match="closed, consistently oriented mesh: .*not closed: edge"):
            open_mesh.signed_distance([[0, 0, 0]])
    mixed = faces.copy()
    mixed[0] = mixed[0, ::-1]
    with pytest.raises(ValueError, match="same direction|no opposite"):
        boxwood.MeshBVH(boxwood.Mesh(vertices, mixed)).signed_distance([[0, 0, 0]])
    # The rest of the BVH still works on an open mesh.
    assert open_mesh.closest_point([[0, 0, 0]]).prim[0] >= 0


def test_signed_distance_of_invalid_points_from_bytes_and_threads():
    mesh, _, _ = closed_sphere()
    bvh = boxwood.MeshBVH(mesh)
    d = bvh.signed_distance([[np.nan, 0, 0], [0, 0, 0], [2, 0, 0]])
    assert np.isnan(d[0]) and d[1] < -0.95 and 0.95 < d[2] <= 1.0
    loaded = boxwood.MeshBVH.from_bytes(bvh.to_bytes(), layout="bvh4")
    rng = np.random.default_rng(33)
    batches = [rng.uniform(-2, 2, (2000, 3)) for _ in range(6)]
    expected = [bvh.signed_distance(b, num_threads=1) for b in batches]
    # The first calls of several threads race to make the normals.
    results = in_threads(lambda i: loaded.signed_distance(batches[i], num_threads=1 + i % 2), len(batches))
    for i, e in enumerate(expected):
        np.testing.assert_array_equal(results[i], e)


@pytest.mark.parametrize("name", ["spot", "bunny"])
def test_closest_point_agrees_with_trimesh(name, request):
    mesh = request.getfixturevalue(name)
    reference = trimesh_copy(mesh)
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(34)
    lo, hi = mesh.bounds.astype(np.float64)
    points = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), (400, 3))
    found = boxwood.MeshBVH(mesh).closest_point(points)
    _, distance, _ = trimesh.proximity.closest_point(reference, points)
    # The margin is float32 rounding on small triangles.
    np.testing.assert_allclose(found.distance, distance, rtol=1e-4, atol=2e-5 * (hi - lo).max())


def test_signed_distance_agrees_with_trimesh_with_the_opposite_sign(spot):
    reference = trimesh_copy(spot)
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(35)
    lo, hi = spot.bounds.astype(np.float64)
    points = rng.uniform(lo, hi, (400, 3))
    ours = boxwood.MeshBVH(spot).signed_distance(points)
    theirs = trimesh.proximity.signed_distance(reference, points)  # positive inside
    np.testing.assert_allclose(np.abs(ours), np.abs(theirs), rtol=1e-4, atol=2e-5 * (hi - lo).max())
    away = np.abs(theirs) > 1e-4 * (hi - lo).max()
    # trimesh's sign comes from ray tests, which can err on rays through edges: a rare disagreement.
    assert (np.sign(ours[away]) == -np.sign(theirs[away])).mean() >= 0.995
    assert 0.05 < (ours < 0).mean() < 0.95
