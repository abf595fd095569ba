import re
import tomllib
from pathlib import Path

import eqcheck
import eqhand

ROOT = Path(__file__).resolve().parents[1]


def test_versions_are_strings():
    assert eqcheck.__version__.count(".") == 2
    assert eqhand.__version__.count(".") == 2


def _toml(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_two_distributions_from_one_checkout():
    """The root project is eqhand, packages/eqcheck is eqcheck (code in src/eqcheck/); eqhand pins
    the eqcheck of the same checkout, so the two versions cannot drift apart."""
    root, harness = _toml(ROOT / "pyproject.toml"), _toml(ROOT / "packages" / "eqcheck" / "pyproject.toml")
    assert root["project"]["name"] == "eqhand" and harness["project"]["name"] == "eqcheck"
    assert harness["tool"]["setuptools"]["package-dir"] == {"": "../../src"}
    assert (ROOT / "packages" / "eqcheck" / "../../src/eqcheck/__init__.py").resolve() == \
        (ROOT / "src" / "eqcheck" / "__init__.py").resolve()
    pins = [r for r in root["project"]["dependencies"] + root["project"]["optional-dependencies"]["test"]
            if re.match(r"eqcheck\b", r)]
    assert pins, "eqhand must depend on eqcheck"
    for pin in pins:
        assert pin.endswith(f"=={eqcheck.__version__}"), (pin, eqcheck.__version__)
    # the entry points belong to the distribution whose code they run
    assert harness["project"]["scripts"] == {"eqcheck": "eqcheck.cli:main"}
    assert harness["project"]["entry-points"]["pytest11"] == {"eqcheck": "eqcheck.plugin"}
    assert root["project"]["scripts"] == {"eqhand": "eqhand.apps.cli:main"}
    assert "entry-points" not in root["project"]
