"""The rooms of eqcheck's core (docs/EQCHECK_API.md): no private names imported across modules,
``__all__`` in each, none over 450 lines. Their layering (no upward import, no cycle) is
.importlinter's contract, checked by tests/test_architecture.py and `make verify`."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "eqcheck"

#: The rooms, lowest first (as in .importlinter).
LAYERS = [
    ["util/trees"], ["util/runtime"], ["results/jsonnum", "results/tolerance", "results/figures"],
    ["results/layers"], ["results/checks"], ["check/tolerance"],
    ["check/declarations", "check/draw", "check/elements", "check/measure"], ["check/settings"], ["check/plan"], ["check/run"],
    ["check/message", "check/precision"], ["check/api"], ["diagnose/blame", "diagnose/lie"],
    ["inputs/scene"], ["inputs/refinement"],
]
ROOMS = [m for layer in LAYERS for m in layer]


def _tree(name: str) -> ast.Module:
    return ast.parse((SRC / f"{name}.py").read_text(encoding="utf-8"))


def _imports(name: str) -> list[tuple[str, list[str]]]:
    """(module, imported names) of every ``from eqcheck.X import ...`` anywhere in the file."""
    out = []
    for node in ast.walk(_tree(name)):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("eqcheck"):
            out.append((node.module, [a.name for a in node.names]))
    return out


@pytest.mark.parametrize("name", ROOMS + ["actions/structured", "results/recorder"])
def test_each_room_is_small_and_says_what_it_exports(name):
    text = (SRC / f"{name}.py").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 450
    assert "__all__ = [" in text or "__all__ = (" in text


@pytest.mark.parametrize("name", ["check/plan", "check/run", "diagnose/blame", "inputs/scene", "inputs/refinement"])
def test_no_function_of_the_pipeline_is_over_80_lines(name):
    """issue 22: the entry points are short steps of one pipeline, not one long body each."""
    long = [(n.name, n.end_lineno - n.lineno + 1) for n in ast.walk(_tree(name))
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > 80]
    assert not long, f"eqcheck.{name.replace('/', '.')}: functions over 80 lines {long}"


@pytest.mark.parametrize("name", ROOMS)
def test_rooms_import_no_private_names(name):
    for module, names in _imports(name):
        private = [n for n in names if n.startswith("_")]
        assert not private, f"eqcheck.{name.replace('/', '.')} imports private names {private} from {module}"


def test_the_root_holds_only_the_front_doors():
    """A newcomer finds "the check" and "the result" by folder name (docs/ARCHITECTURE.md)."""
    modules = sorted(p.stem for p in SRC.glob("*.py"))
    assert modules == ["__init__", "cli", "errors", "plugin"]
    rooms = sorted(p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").exists())
    assert {"check", "results", "diagnose", "inputs", "strategies", "util"} <= set(rooms)


@pytest.mark.parametrize("old", sorted(__import__("eqcheck")._MOVED))
def test_round_two_paths_are_the_new_rooms_themselves(old):
    import importlib

    import eqcheck

    assert importlib.import_module(old) is importlib.import_module(eqcheck._MOVED[old])
