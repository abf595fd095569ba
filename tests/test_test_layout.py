"""Every test module pytest imports by its bare name has a name of its own.

pytest's default ("prepend") import mode imports a test file in a folder without ``__init__.py``
under its basename alone, so two such files called ``test_errors.py`` (one under
``tests/eqcheck``, one under ``tests/eqhand``) collide: the second is an *import file mismatch*
error at collection and ``make verify`` stops. Only a clean clone shows it (a stale
``__pycache__`` can hide it locally), so it is checked here from the tree itself. The negative
control builds such a pair in a temporary tree.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _import_names(root: Path) -> dict[str, list[Path]]:
    """The module name pytest gives each test file under ``tests/`` and ``properties/``."""
    names: dict[str, list[Path]] = defaultdict(list)
    for top in ("tests", "properties"):
        for path in sorted((root / top).rglob("*.py")):
            if "__pycache__" in path.parts or path.name == "__init__.py":
                continue
            parts = [path.stem]
            folder = path.parent
            while (folder / "__init__.py").exists():
                parts.insert(0, folder.name)
                folder = folder.parent
            names[".".join(parts)].append(path.relative_to(root))
    return names


def _collisions(root: Path) -> dict[str, list[Path]]:
    """Names given to more than one file (pytest loads each conftest.py apart, so those may repeat)."""
    return {name: paths for name, paths in _import_names(root).items()
            if len(paths) > 1 and name.split(".")[-1] != "conftest"}


def test_no_two_test_modules_share_an_import_name():
    clashes = _collisions(ROOT)
    assert not clashes, ("these test files would be imported under the same module name; "
                         f"rename one of each pair or give its folder an __init__.py: {clashes}")


def test_a_clash_is_found(tmp_path):
    for room in ("eqcheck", "eqhand"):
        (tmp_path / "tests" / room).mkdir(parents=True)
        (tmp_path / "tests" / room / "test_errors.py").write_text("", encoding="utf-8")
    (tmp_path / "properties").mkdir()
    assert set(_collisions(tmp_path)) == {"test_errors"}
