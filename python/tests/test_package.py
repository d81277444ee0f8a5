"""The package itself: its type stubs describe the extension module as built."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import tawdi
from tawdi import _tawdi


def stub_names():
    tree = ast.parse((Path(tawdi.__file__).parent / "_tawdi.pyi").read_text())
    top, members = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            members[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
    return top, members


def test_the_stubs_name_every_class_and_function_of_the_module_and_no_others():
    top, members = stub_names()
    built = {n for n, v in vars(_tawdi).items() if not n.startswith("_") and (inspect.isclass(v) or callable(v))}
    assert top == built
    for cls, names in members.items():
        public = {n for n in dir(getattr(_tawdi, cls)) if not n.startswith("_")}
        if cls != "TawdiError":
            assert names - {"__init__", "__call__", "__len__"} == public, cls


def test_the_package_ships_its_stubs_and_marker():
    here = Path(tawdi.__file__).parent
    assert (here / "py.typed").is_file() and (here / "_tawdi.pyi").is_file()
    assert tawdi.__version__ == _tawdi.__version__
