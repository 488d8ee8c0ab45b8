"""The type stubs name exactly what the compiled module has."""

import ast
import pathlib

import ssr
from ssr import _ssr

STUBS = pathlib.Path(ssr.__file__).with_name("_ssr.pyi")


def _stub_classes():
    tree = ast.parse(STUBS.read_text())
    classes = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            names = set()
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not item.name.startswith("__"):
                    names.add(item.name)
                elif isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name):
                    names.add(item.target.id)
            classes[node.name] = names
    return classes


def test_every_class_and_member_has_a_stub():
    stubs = _stub_classes()
    public = {name for name in dir(_ssr) if not name.startswith("_") and isinstance(getattr(_ssr, name), type)}
    assert public == set(stubs)
    for name, stubbed in stubs.items():
        cls = getattr(_ssr, name)
        if issubclass(cls, BaseException):
            continue
        members = {m for m in dir(cls) if not m.startswith("_")}
        assert members == stubbed, (name, members ^ stubbed)


def test_every_public_item_has_a_docstring():
    for name in ssr.__all__:
        item = getattr(ssr, name)
        if isinstance(item, type):
            assert item.__doc__, name
            for member in dir(item):
                if not member.startswith("_") and not issubclass(item, BaseException):
                    assert getattr(item, member).__doc__ or member == "TEST_EPISODES", (name, member)
