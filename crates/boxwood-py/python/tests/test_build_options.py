"""Build settings: the quality presets, the builders, the traversal layouts, and what survives bytes."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import boxwood
from conftest import random_rays, soup


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(21)
    vertices, faces = soup(rng, 400)
    origins, directions = random_rays(rng, 500, -1.0, 11.0)
    return boxwood.Mesh(vertices, faces), origins, directions


def test_quality_presets_are_their_builders(scene):
    mesh, _, _ = scene
    # A preset is a named build setting: fast is the LBVH, balanced (the default) the binned SAH.
    assert boxwood.MeshBVH(mesh, quality="fast").to_bytes() == boxwood.MeshBVH(mesh, "lbvh").to_bytes()
    balanced = boxwood.MeshBVH(mesh, quality="balanced").to_bytes()
    assert balanced == boxwood.MeshBVH(mesh).to_bytes() == boxwood.MeshBVH(mesh, "sah").to_bytes()
    cost = {q: boxwood.MeshBVH(mesh, quality=q).stats["sah_cost"] for q in ("fast", "balanced", "high")}
    # high = balanced improved by reinsertion: never worse, and a different tree on a random soup.
    assert cost["high"] < cost["balanced"], cost
    assert boxwood.MeshBVH(mesh, quality="high").to_bytes() != balanced


def test_every_setting_gives_the_same_hits(scene):
    mesh, origins, directions = scene
    reference = boxwood.MeshBVH(mesh).intersect(origins, directions)
    assert reference.hit.sum() > 100
    for quality in ("fast", "balanced", "high"):
        for layout in ("bvh2", "bvh4", "bvh8", "auto"):
            bvh = boxwood.MeshBVH(mesh, quality=quality, layout=layout, max_leaf_size=3)
            assert bvh.layout == ("bvh8" if layout == "auto" else layout)
            hits = bvh.intersect(origins, directions)
            np.testing.assert_array_equal(hits.prim, reference.prim)
            np.testing.assert_allclose(hits.t, reference.t, rtol=1e-6)
            assert bvh.stats["max_leaf_size"] <= 3


def test_layout_survives_bytes_and_pickling(scene):
    mesh, origins, directions = scene
    bvh = boxwood.MeshBVH(mesh, layout="bvh2")
    assert boxwood.MeshBVH.from_bytes(bvh.to_bytes()).layout == "bvh8"  # auto unless asked
    assert boxwood.MeshBVH.from_bytes(bvh.to_bytes(), layout="bvh4").layout == "bvh4"
    again = pickle.loads(pickle.dumps(bvh))
    assert again.layout == "bvh2"
    np.testing.assert_array_equal(again.intersect(origins, directions).prim,
                                  bvh.intersect(origins, directions).prim)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"builder": "sah", "quality": "high"}, "builder .* or quality .*, not both"),
        ({"quality": "best"}, "unknown quality \"best\" \\(known: fast, balanced, high\\)"),
        ({"layout": "bvh16"}, "unknown layout"),
        ({"builder": "octree"}, "unknown builder"),
        ({"quality": "fast", "max_leaf_size": 0}, "max_leaf_size must be 1 to 255"),
    ],
)
def test_bad_settings_are_value_errors(scene, kwargs, message):
    mesh, _, _ = scene
    with pytest.raises(ValueError, match=message):
        boxwood.MeshBVH(mesh, **kwargs)
    if "layout" in kwargs:
        with pytest.raises(ValueError, match=message):
            boxwood.MeshBVH.from_bytes(boxwood.MeshBVH(mesh).to_bytes(), layout=kwargs["layout"])
