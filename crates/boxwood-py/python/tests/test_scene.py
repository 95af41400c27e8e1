"""Scene: instanced meshes against a numpy brute force over the world-space triangles, staging, masks,
and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import boxwood
from conftest import brute_closest, icosphere, in_threads, random_rays, soup


def random_transform(rng, mirror=False):
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    scale = np.diag(rng.uniform(0.5, 1.5, 3) * (-1 if mirror else 1) ** np.array([1, 0, 0]))
    m = np.eye(4)
    m[:3, :3] = q @ scale
    m[:3, 3] = rng.uniform(-6, 6, 3)
    return m


class World:
    """The scene's instances as one world-space triangle soup, with each triangle's instance data."""

    def __init__(self):
        self.vertices, self.faces, self.instance, self.prim, self.user, self.geometry, self.mask = ([] for _ in range(7))

    def add(self, mesh, matrix, instance, user, geometry, mask):
        v = mesh.vertices.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
        self.faces.append(mesh.faces + sum(len(x) for x in self.vertices))
        self.vertices.append(v)
        n = len(mesh.faces)
        for column, value in ((self.instance, instance), (self.user, user), (self.geometry, geometry),
                              (self.mask, mask)):
            column.append(np.full(n, value, np.int64))
        self.prim.append(np.arange(n))

    def expect(self, origins, directions, ray_masks, t_min=0.0, t_max=np.inf):
        """(t, instance, prim, user, geometry, normal, clear) of the closest visible hit per ray."""
        vertices, faces = np.concatenate(self.vertices), np.concatenate(self.faces)
        mask = np.concatenate(self.mask)
        t = np.full(len(origins), np.inf)
        best = np.full(len(origins), -1)
        clear = np.ones(len(origins), bool)
        for m in np.unique(ray_masks):  # the triangles each mask sees
            rays = ray_masks == m
            visible = np.flatnonzero((mask & m) != 0)
            tt, prim, ambiguous = brute_closest(vertices, faces[visible], origins[rays], directions[rays], t_min, t_max)
            t[rays], clear[rays] = tt, ~ambiguous
            best[rays] = np.where(prim >= 0, visible[np.maximum(prim, 0)], -1)
        pick = lambda column: np.where(best >= 0, np.concatenate(column)[best], -1)  # noqa: E731
        tri = vertices[faces[np.maximum(best, 0)]]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        normal /= np.linalg.norm(normal, axis=1, keepdims=True)
        normal[best < 0] = 0
        return t, pick(self.instance), pick(self.prim), pick(self.user), pick(self.geometry), normal, clear


def check(hits, expected):
    t, instance, prim, user, geometry, normal, clear = expected
    assert clear.mean() > 0.9 and (instance[clear] >= 0).sum() > 50
    np.testing.assert_array_equal(hits.instance[clear], instance[clear])
    np.testing.assert_array_equal(hits.prim[clear], prim[clear])
    np.testing.assert_array_equal(hits.user_id[clear], user[clear])
    np.testing.assert_array_equal(hits.geometry[clear], geometry[clear])
    np.testing.assert_allclose(hits.t[clear], t[clear], rtol=1e-4)
    np.testing.assert_allclose(hits.normal[clear], normal[clear], atol=1e-4)
    assert isinstance(hits, boxwood.RayHits) and hits.instance.dtype == np.int64


@pytest.fixture(scope="module")
def built():
    rng = np.random.default_rng(61)
    sphere = boxwood.Mesh(*icosphere(2))
    pieces = boxwood.Mesh(*soup(rng, 60, extent=3.0, size=0.8))
    scene, world = boxwood.Scene(), World()
    meshes = [sphere, pieces]
    assert [scene.add_mesh(sphere), scene.add_mesh(pieces, quality="fast")] == [0, 1]
    for k in range(12):
        g = k % 2
        matrix = random_transform(rng, mirror=k % 5 == 0)
        user, mask = 100 + k, 1 << (k % 3)
        instance = scene.add_instance(g, matrix if k % 2 else matrix[:3], user_id=user, mask=mask)
        world.add(meshes[g], matrix, instance, user, g, mask)
    assert scene.needs_commit
    scene.commit()
    assert not scene.needs_commit
    origins, directions = random_rays(rng, 1500, -8.0, 8.0)
    return scene, world, meshes, origins, directions, rng


def test_intersect_and_occluded_match_brute_force(built):
    scene, world, _, origins, directions, _ = built
    everything = np.full(len(origins), 0xFFFFFFFF)
    expected = world.expect(origins, directions, everything)
    check(scene.intersect(origins, directions), expected)
    clear, hit = expected[-1], expected[1] >= 0
    np.testing.assert_array_equal(scene.occluded(origins, directions)[clear], hit[clear])
    # A t range.
    check(scene.intersect(origins, directions, 1.0, 6.0), world.expect(origins, directions, everything, 1.0, 6.0))
    stats = scene.stats
    assert stats["geometries"] == 2 and stats["instances"] == 12 and stats["tlas_leaves"] == 12
    assert stats["blas_bytes"] > 0 and stats["tlas_bytes"] > 0
    # Room for two 48-byte builder records and a 64-byte staged entry per instance, kept for the
    # next commit.
    assert stats["tlas_build_bytes"] >= (2 * 48 + 64) * 12


def test_masks_per_ray_and_for_all(built):
    scene, world, _, origins, directions, rng = built
    masks = rng.choice([0b001, 0b010, 0b100, 0b011, 0b111], len(origins))
    check(scene.intersect(origins, directions, mask=masks), world.expect(origins, directions, masks))
    one = np.full(len(origins), 0b010)
    expected = world.expect(origins, directions, one)
    check(scene.intersect(origins, directions, mask=0b010, num_threads=1), expected)
    clear = expected[-1]
    np.testing.assert_array_equal(scene.occluded(origins, directions, mask=masks)[clear],
                                  (world.expect(origins, directions, masks)[1] >= 0)[clear])
    assert not scene.occluded(origins, directions, mask=0b1000).any()


def test_edits_are_staged_until_commit():
    rng = np.random.default_rng(62)
    mesh = boxwood.Mesh(*icosphere(2))
    scene = boxwood.Scene(tlas_builder="lbvh")
    g = scene.add_mesh(mesh)
    place = lambda x: np.array([[1, 0, 0, x], [0, 1, 0, 0], [0, 0, 1, 0.0]])  # noqa: E731
    a, b = scene.add_instance(g, place(0)), scene.add_instance(g, place(5))
    origins = np.array([[0.0, 0, -5], [5, 0, -5], [10, 0, -5]])
    up = np.tile([0.0, 0, 1], (3, 1))
    assert scene.intersect(origins, up).instance.tolist() == [-1, -1, -1]  # nothing committed yet
    scene.commit()
    assert scene.intersect(origins, up).instance.tolist() == [a, b, -1]
    scene.set_transform(b, place(10))
    scene.remove_instance(a)
    assert scene.intersect(origins, up).instance.tolist() == [a, b, -1]  # still the committed state
    scene.commit()
    hits = scene.intersect(origins, up)
    assert hits.instance.tolist() == [-1, -1, b] and hits.geometry.tolist() == [-1, -1, g]
    assert (hits.user_id == [-1, -1, 0]).all() and np.isinf(hits.t[:2]).all()
    scene.set_mask(b, 0b10)
    scene.commit()
    assert scene.intersect(origins, up, mask=0b01).instance.tolist() == [-1, -1, -1]
    with pytest.raises(ValueError, match=f"instance {a} is not in this scene"):
        scene.set_transform(a, place(0))
    # Queries from several threads at once.
    o, d = random_rays(rng, 2000, -2, 12)
    expected = scene.intersect(o, d)
    for got in in_threads(lambda i: scene.intersect(o, d, num_threads=1 + i % 2), 6):
        np.testing.assert_array_equal(got.instance, expected.instance)
        np.testing.assert_array_equal(got.t, expected.t)


def test_batch_instances_are_the_single_ones(built):
    scene, world, meshes, origins, directions, rng = built
    matrices = np.array([random_transform(rng, mirror=k == 2) for k in range(6)])
    batch = boxwood.Scene()
    batch.add_mesh(meshes[0])
    ids = batch.add_instances(0, matrices[:, :3], user_ids=np.arange(6) + 40, masks=0b01)
    assert ids.dtype == np.int64 and ids.tolist() == list(range(6))
    single = boxwood.Scene()
    single.add_mesh(meshes[0])
    for k, m in enumerate(matrices):
        single.add_instance(0, m, user_id=40 + k, mask=0b01)
    moved = matrices.copy()
    moved[:, :3, 3] += rng.uniform(-2, 2, (6, 3))
    batch.set_transforms(ids[::-1], moved[::-1])
    for k in range(6):
        single.set_transform(k, moved[k])
    for s in (batch, single):
        s.commit()
    a, b = batch.intersect(origins, directions), single.intersect(origins, directions)
    assert (a.instance >= 0).sum() > 50
    for column in ("t", "prim", "instance", "user_id", "geometry", "normal"):
        np.testing.assert_array_equal(getattr(a, column), getattr(b, column))
    assert batch.intersect(origins, directions, mask=0b10).instance.max() == -1
    # Nothing changes on an error.
    bad = moved.copy()
    bad[4, :3, :3] = 0
    with pytest.raises(ValueError, match="transforms for instance 4: the transform is singular"):
        batch.set_transforms(ids, bad)
    with pytest.raises(ValueError, match="the transform is singular"):
        batch.add_instances(0, bad)
    with pytest.raises(ValueError, match="instance 9 is not in this scene"):
        batch.set_transforms([0, 9], moved[:2])
    with pytest.raises(ValueError, match=r"transforms must have shape \(n, 3, 4\) or \(n, 4, 4\)"):
        batch.add_instances(0, moved[0])
    with pytest.raises(ValueError, match=r"user_ids must have shape \(\) or \(6,\)"):
        batch.add_instances(0, moved, user_ids=[1, 2])
    with pytest.raises(ValueError, match="same length"):
        batch.set_transforms(ids[:2], moved)
    assert not batch.needs_commit and batch.stats["instances"] == 6
    assert batch.add_instances(0, np.zeros((0, 4, 4))).shape == (0,)


def test_empty_scene_and_empty_batches():
    scene = boxwood.Scene()
    scene.commit()
    hits = scene.intersect([[0, 0, 0]], [[1, 0, 0]])
    assert hits.instance.tolist() == [-1] and hits.prim.tolist() == [-1]
    none = scene.intersect(np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(none) == 0 and none.instance.shape == (0,) and none.normal.shape == (0, 3)
    assert scene.occluded(np.zeros((0, 3)), np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda s: s.add_instance(5, np.eye(4)), "geometry 5 is not one of this scene's \\(1 added\\)"),
        (lambda s: s.add_instance(-1, np.eye(4)), "geometry -1 is not one of"),
        (lambda s: s.add_instance(0, np.zeros((3, 4))), "the transform is singular or nearly so"),
        (lambda s: s.add_instance(0, np.eye(3)), r"transform must have shape \(3, 4\) or \(4, 4\)"),
        (lambda s: s.add_instance(0, np.eye(4), user_id=-1), "user_id must be 0 to 2\\^32 - 1"),
        (lambda s: s.add_instance(0, np.eye(4), mask=2**32), "mask must be 0 to 2\\^32 - 1"),
        (lambda s: s.remove_instance(7), "instance 7 is not in this scene"),
        (lambda s: s.intersect(np.zeros((2, 3)), np.ones((2, 3)), mask=[1, 2, 3]), r"mask must have shape \(\) or \(2,\)"),
        (lambda s: s.intersect(np.zeros((1, 3)), np.ones((1, 3)), mask=0.5), "mask must hold integers"),
        (lambda s: s.occluded(np.zeros((1, 2)), np.ones((1, 3))), r"origins must have shape \(n, 3\)"),
        (lambda s: s.intersect(np.zeros((1, 3)), np.ones((1, 3)), num_threads=-1), "num_threads must be"),
        (lambda s: s.add_mesh(boxwood.Mesh(*icosphere(1)), "sah", quality="high"), "not both"),
        (lambda s: boxwood.Scene(tlas_builder="octree"), "unknown builder"),
    ],
)
def test_bad_arguments_are_value_errors(call, message):
    scene = boxwood.Scene()
    scene.add_mesh(boxwood.Mesh(*icosphere(1)))
    with pytest.raises(ValueError, match=message):
        call(scene)
