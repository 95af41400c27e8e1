"""overlap(), overlap_spheres(), intersecting_pairs() and self_intersections() against a numpy brute
force, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import boxwood
from conftest import brute_point_distances, brute_triangle_pairs, csr_sets, icosphere, soup


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(41)
    vertices, faces = soup(rng, 300)
    return boxwood.Mesh(vertices, faces), rng


def random_boxes(rng, n):
    lo = rng.uniform(-1.0, 11.0, (n, 3))
    return np.stack([lo, lo + rng.uniform(0.0, 2.5, (n, 3))], axis=1)  # (n, 2, 3)


def check_csr(found, expected_sets):
    assert found.offsets[0] == 0 and found.offsets[-1] == len(found.prim) and len(found) == len(expected_sets)
    np.testing.assert_array_equal(found.counts, np.diff(found.offsets))
    np.testing.assert_array_equal(found.query, np.repeat(np.arange(len(expected_sets)), found.counts))
    for i, expected in enumerate(expected_sets):
        mine = found.prim[found.offsets[i]:found.offsets[i + 1]]
        assert (np.diff(mine) > 0).all(), "each query's triangles ascending"
        assert set(mine.tolist()) == expected, i


@pytest.mark.parametrize("layout", ["bvh2", "bvh8"])
def test_boxes_match_brute_force(scene, layout):
    mesh, rng = scene
    bvh = boxwood.MeshBVH(mesh, layout=layout)
    boxes = random_boxes(rng, 400).astype(np.float32)
    tri = mesh.vertices[mesh.faces]  # float32, as the BVH holds them
    tri_lo, tri_hi = tri.min(1), tri.max(1)
    overlaps = ((boxes[:, None, 0] <= tri_hi[None]) & (tri_lo[None] <= boxes[:, None, 1])).all(-1)
    expected = [set(np.flatnonzero(row).tolist()) for row in overlaps]
    assert sum(map(len, expected)) > 400, "the boxes must overlap something"
    found = bvh.overlap(boxes)
    check_csr(found, expected)
    assert found.prim.dtype == np.int64 and found.offsets.dtype == np.int64
    # The flat (n, 6) form, float64, lists and more threads give the same.
    for variant in (boxes.reshape(-1, 6), boxes.astype(np.float64), boxes.tolist()):
        for threads in (None, 1, 2):
            got = bvh.overlap(variant, num_threads=threads)
            np.testing.assert_array_equal(got.offsets, found.offsets)
            np.testing.assert_array_equal(got.prim, found.prim)


def test_box_edge_cases():
    # A triangle, a degenerate one (a line) and a far one.
    mesh = boxwood.Mesh([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2], [3, 3, 3], [5, 5, 5], [6, 5, 5], [5, 6, 5]],
                        [[0, 1, 2], [3, 4, 4], [5, 6, 7]])
    bvh = boxwood.MeshBVH(mesh)
    boxes = [
        [[1, 1, 0], [2, 2, 0]],  # touches the first's box at a corner
        [[0, 0, 0], [10, 10, 10]],  # everything but the degenerate one
        [[1, 1, 1], [0, 0, 0]],  # inverted: nothing
        [[np.nan, 0, 0], [1, 1, 1]],  # NaN: nothing
        [[-np.inf, -np.inf, -np.inf], [np.inf, np.inf, np.inf]],  # everything
        [[2.5, 2.5, 2.5], [2.6, 2.6, 2.6]],  # only the degenerate one's box: nothing
    ]
    found = bvh.overlap(boxes)
    assert csr_sets(found.offsets, found.prim) == [{0}, {0, 2}, set(), set(), {0, 2}, set()]
    empty = bvh.overlap(np.zeros((0, 6)))
    assert empty.offsets.tolist() == [0] and empty.prim.shape == (0,) and len(empty) == 0
    nothing = boxwood.MeshBVH(boxwood.Mesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    assert nothing.overlap(boxes).counts.tolist() == [0] * len(boxes)


@pytest.mark.parametrize("layout", ["bvh2", "bvh8"])
def test_spheres_match_brute_force(scene, layout):
    mesh, rng = scene
    bvh = boxwood.MeshBVH(mesh, layout=layout)
    centers = rng.uniform(-1.0, 11.0, (300, 3))
    radii = rng.uniform(0.0, 1.5, 300)
    distances = brute_point_distances(mesh.vertices, mesh.faces, centers)
    found = bvh.overlap_spheres(centers, radii)
    clear = (np.abs(distances - radii[:, None]) > 1e-4).all(axis=1)
    assert clear.mean() > 0.95 and found.counts.sum() > 100
    expected = [set(np.flatnonzero(row).tolist()) for row in distances <= radii[:, None]]
    sets = csr_sets(found.offsets, found.prim)
    for i in np.flatnonzero(clear):
        assert sets[i] == expected[i], i
    # One radius for all.
    one = bvh.overlap_spheres(centers, 0.7, num_threads=1)
    for i, row in enumerate(csr_sets(one.offsets, one.prim)):
        if (np.abs(distances[i] - 0.7) > 1e-4).all():
            assert row == set(np.flatnonzero(distances[i] <= 0.7).tolist()), i


def test_sphere_edge_cases(scene):
    mesh, _ = scene
    bvh = boxwood.MeshBVH(mesh)
    bad = bvh.overlap_spheres([[5, 5, 5], [np.nan, 5, 5], [5, 5, 5]], [-1.0, 3.0, np.nan])
    assert bad.counts.tolist() == [0, 0, 0]
    assert bvh.overlap_spheres(np.zeros((0, 3)), 1.0).offsets.tolist() == [0]
    assert bvh.overlap_spheres(np.zeros((0, 3)), np.zeros(0)).offsets.tolist() == [0]


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda b: b.overlap(np.zeros((3, 3))), r"boxes must have shape \(n, 2, 3\) or \(n, 6\), got \(3, 3\)"),
        (lambda b: b.overlap(np.zeros((3, 2, 2))), r"boxes must have shape .* got \(3, 2, 2\)"),
        (lambda b: b.overlap(np.zeros(6)), r"boxes must have shape .* got \(6,\)"),
        (lambda b: b.overlap(np.zeros((2, 6), bool)), "boxes must hold real numbers"),
        (lambda b: b.overlap([["a"] * 6]), "boxes must hold real numbers"),
        (lambda b: b.overlap(np.zeros((2, 6)), num_threads=-1), "num_threads must be"),
        (lambda b: b.overlap_spheres(np.zeros((2, 3)), [1.0, 2.0, 3.0]), r"radii must have shape \(\) or \(2,\)"),
        (lambda b: b.overlap_spheres(np.zeros((0, 3)), [1.0]), r"radii must have shape \(\) or \(0,\)"),
        (lambda b: b.overlap_spheres(np.zeros((2, 2)), 1.0), r"centers must have shape \(n, 3\)"),
        (lambda b: b.intersecting_pairs(b, np.eye(3)), r"transform must have shape \(3, 4\) or \(4, 4\)"),
        (lambda b: b.intersecting_pairs(b, np.ones((4, 4))), "last row must be"),
        (lambda b: b.intersecting_pairs(b, np.full((3, 4), np.nan)), "transform must be finite"),
    ],
)
def test_bad_arguments_are_value_errors(scene, call, message):
    mesh, _ = scene
    with pytest.raises(ValueError, match=message):
        call(boxwood.MeshBVH(mesh))


def rotation_about_z(angle, shift):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, shift[0]], [s, c, 0, shift[1]], [0, 0, 1, shift[2]], [0, 0, 0, 1.0]])


@pytest.mark.parametrize("layout", ["bvh2", "bvh8"])
def test_intersecting_pairs_match_brute_force(layout):
    rng = np.random.default_rng(42)
    va, fa = soup(rng, 150, extent=6.0)
    vb, fb = soup(rng, 120, extent=6.0)
    a = boxwood.MeshBVH(boxwood.Mesh(va, fa), layout=layout)
    b = boxwood.MeshBVH(boxwood.Mesh(vb, fb), layout=layout)
    matrix = rotation_about_z(0.4, (0.5, -0.3, 0.2))
    placed = b.mesh.vertices.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    hit, near = brute_triangle_pairs(a.mesh.vertices, fa, placed, fb)
    assert hit.sum() > 50 and near.mean() < 0.01
    for transform in (matrix, matrix[:3], matrix.tolist(), matrix.astype(np.float32)):
        pairs = a.intersecting_pairs(b, transform)
        assert pairs.dtype == np.int64 and pairs.shape[1] == 2
        assert pairs.tolist() == sorted(pairs.tolist())
        found = np.zeros_like(hit)
        found[pairs[:, 0], pairs[:, 1]] = True
        np.testing.assert_array_equal(found[~near], hit[~near])
    # No transform: the identity.
    hit, near = brute_triangle_pairs(a.mesh.vertices, fa, b.mesh.vertices, fb)
    pairs = a.intersecting_pairs(b, num_threads=1)
    found = np.zeros_like(hit)
    found[pairs[:, 0], pairs[:, 1]] = True
    np.testing.assert_array_equal(found[~near], hit[~near])
    np.testing.assert_array_equal(a.intersecting_pairs(b, None), pairs)
    # Far apart: nothing, as a (0, 2) array.
    assert a.intersecting_pairs(b, rotation_about_z(0, (100, 0, 0))).shape == (0, 2)


def test_self_intersections_match_brute_force():
    rng = np.random.default_rng(43)
    vertices, faces = soup(rng, 200, extent=8.0)
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    v32 = bvh.mesh.vertices
    hit, near = brute_triangle_pairs(v32, faces, v32, faces)
    upper = np.triu(np.ones_like(hit), 1)
    for skip in (True, False):  # the soup shares no corners: the same pairs either way
        pairs = bvh.self_intersections(skip)
        assert (pairs[:, 0] < pairs[:, 1]).all() and pairs.tolist() == sorted(pairs.tolist())
        found = np.zeros_like(hit)
        found[pairs[:, 0], pairs[:, 1]] = True
        clear = ~near & upper
        np.testing.assert_array_equal(found[clear], hit[clear])
        assert not found[~upper].any()
    assert hit[upper].sum() > 20


def test_self_intersections_of_a_closed_sphere_are_its_neighbours():
    vertices, faces = icosphere(2)
    bvh = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    assert bvh.self_intersections().shape == (0, 2)
    # Without skipping: exactly the pairs of triangles that share a corner.
    share = (faces[:, None, :, None] == faces[None, :, None, :]).any((2, 3))
    expected = np.argwhere(np.triu(share, 1))
    np.testing.assert_array_equal(bvh.self_intersections(skip_neighbours=False), expected)
