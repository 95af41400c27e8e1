"""contains(): ray parity against analytic shapes and against trimesh on real meshes."""

from __future__ import annotations

import numpy as np
import pytest

import boxwood
from conftest import icosphere, trimesh_copy


def test_sphere_and_hollow_ball_match_the_analytic_answer():
    vertices, faces = icosphere(4)
    ball = boxwood.MeshBVH(boxwood.Mesh(vertices, faces))
    # A hollow ball: an inward-facing sphere of radius 0.5 inside the unit sphere.
    hollow = boxwood.MeshBVH(boxwood.Mesh(np.vstack([vertices, 0.5 * vertices]),
                                          np.vstack([faces, faces[:, ::-1] + len(vertices)])))
    rng = np.random.default_rng(8)
    points = rng.uniform(-1.5, 1.5, (20_000, 3))
    r = np.linalg.norm(points, axis=1)
    points, r = points[(np.abs(r - 1) > 0.01) & (np.abs(r - 0.5) > 0.01)], r[(np.abs(r - 1) > 0.01) & (np.abs(r - 0.5) > 0.01)]
    np.testing.assert_array_equal(ball.contains(points), r < 1)
    np.testing.assert_array_equal(hollow.contains(points), (r < 1) & (r > 0.5))


def test_grid_cube_with_points_on_its_symmetry_planes():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box(extents=(1, 1, 1))
    box = box.subdivide().subdivide()
    bvh = boxwood.MeshBVH(box)
    axis = np.array([-0.75, -0.375, -0.25, 0.0, 0.125, 0.25, 0.375, 0.75])  # grid lines, none on a face
    points = np.stack(np.meshgrid(axis, axis, axis), -1).reshape(-1, 3)
    np.testing.assert_array_equal(bvh.contains(points), (np.abs(points) < 0.5).all(axis=1))


@pytest.mark.parametrize("name", ["spot", "bunny"])
def test_real_meshes_agree_with_trimesh(name, request):
    mesh = request.getfixturevalue(name)
    reference = trimesh_copy(mesh)
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(9)
    lo, hi = mesh.bounds.astype(np.float64)
    points = rng.uniform(lo, hi, (3000, 3))
    ours = boxwood.MeshBVH(mesh).contains(points)
    pytest.importorskip("embreex")  # trimesh's pure numpy intersector is far too slow on these meshes
    theirs = trimesh.ray.ray_pyembree.RayMeshIntersector(reference).contains_points(points)
    agree = (ours == theirs).mean()
    # bunny has holes in its base: there "inside" depends on the ray directions and the two
    # implementations may answer differently; spot is closed.
    assert agree >= (0.999 if name == "spot" else 0.97), agree
    assert 0.05 < ours.mean() < 0.95
