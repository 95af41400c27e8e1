"""The examples in the package's docstrings run and give what they show."""

from __future__ import annotations

import doctest

import boxwood
import boxwood.trimesh


def test_docstring_examples():
    for module in (boxwood, boxwood.trimesh):
        result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert result.failed == 0, f"{module.__name__}: {result}"
    assert doctest.testmod(boxwood).attempted >= 5, "the examples of Mesh, MeshBVH and the module run"


def test_type_stubs_name_every_public_member():
    import ast
    from pathlib import Path

    stub = ast.parse((Path(boxwood.__file__).parent / "_boxwood.pyi").read_text())
    classes = {node.name: node for node in stub.body if isinstance(node, ast.ClassDef)}
    for name in boxwood.__all__:
        value = getattr(boxwood, name)
        if not isinstance(value, type):
            continue
        assert name in classes, f"{name} has no stub"
        stubbed = {n.name for n in classes[name].body if isinstance(n, ast.FunctionDef)}
        public = {m for m in vars(value) if not m.startswith("_")}
        assert public <= stubbed, f"{name}: not in the stub: {sorted(public - stubbed)}"
