"""No module under slungload/ reaches into another object's private members.

A private member is a name with one leading underscore (``_state``; dunders such as
``__init__`` are not private). Only ``self`` and ``cls`` may read or write their own:
a fast path lives in the layer whose state it changes, behind a public method
(docs/conventions.md, "State interfaces"). The check reads the source (AST), so it also
covers code no test runs.
"""

from __future__ import annotations

import ast
from pathlib import Path

import slungload

PACKAGE = Path(slungload.__file__).parent
OWNERS = ("self", "cls")
BY_NAME = ("getattr", "setattr", "delattr", "hasattr")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def private_accesses(source: str, module: str) -> list[tuple[int, str]]:
    """``(line, expression)`` of every access of another object's private member in `source`.

    `module` is the dotted name of the module the source is, for its relative imports.
    """
    found = []
    package = module.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Attribute) and _private(node.attr):
            if not (isinstance(node.value, ast.Name) and node.value.id in OWNERS):
                found.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in BY_NAME:
            target, name = (node.args + [None, None])[:2]
            if (isinstance(name, ast.Constant) and isinstance(name.value, str) and _private(name.value)
                    and not (isinstance(target, ast.Name) and target.id in OWNERS)):
                found.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.ImportFrom):
            source_module = node.module or ""
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                source_module = f"{base}.{source_module}" if source_module else base
            if source_module.split(".")[0] == "slungload":
                for alias in node.names:
                    if _private(alias.name) or any(_private(part) for part in source_module.split(".")):
                        found.append((node.lineno, f"from {source_module} import {alias.name}"))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "slungload" and any(_private(part) for part in parts):
                    found.append((node.lineno, f"import {alias.name}"))
    return sorted(found)


def test_the_check_finds_each_kind_of_private_access():
    source = "\n".join([
        "from slungload.plant.integrator import _hidden",
        "from .basis import _affine",
        "import slungload._internal",
        "plant._state = x",
        "y = plant._sensors.noise",
        "z = getattr(agent, '_theta')",
        "setattr(wind, '_gust', g)",
        "super()._helper()",
    ])
    found = private_accesses(source, "slungload.controllers.lspi.quadratic")
    assert [line for line, _ in found] == [1, 2, 3, 4, 5, 6, 7, 8]
    assert "from slungload.controllers.lspi.basis import _affine" in dict(found).values()


def test_the_check_lets_an_object_use_its_own_privates_and_anyone_use_dunders():
    source = "\n".join([
        "self._state = x",
        "y = cls._registry",
        "z = type(plant).__name__",
        "f = getattr(step, '__func__', None)",
        "from slungload.plant import Plant",
        "from collections import _private_thing_of_the_standard_library",
        "n = getattr(self, '_cache')",
    ])
    assert private_accesses(source, "slungload.example") == []


def test_no_module_reads_or_writes_another_objects_private_members():
    offences = []
    for path in sorted(PACKAGE.rglob("*.py")):
        module = ".".join(("slungload", *path.relative_to(PACKAGE).with_suffix("").parts))
        for line, expression in private_accesses(path.read_text(), module):
            offences.append(f"{path.relative_to(PACKAGE.parent)}:{line}: {expression}")
    assert not offences, ("modules reach into other objects' private members (give the owner a public "
                          "method or property instead):\n" + "\n".join(offences))
