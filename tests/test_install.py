"""eqcheck installs on its own, as the distribution named eqcheck: a bare venv with the core only.

The eqcheck distribution (packages/eqcheck/pyproject.toml, code in src/eqcheck/) depends on
``torch``, ``numpy``, ``hypothesis`` and ``pytest`` only. This test proves it without a network: a
new venv sees exactly the closure of those four distributions (symlinked from the project's venv,
through a ``.pth`` file), and ``pip install --no-index`` of a copy of the checkout's
``packages/eqcheck`` must succeed there, so a core dependency outside that closure would fail the
install (negative control: adding emlp does). In that venv: the installed distribution is named
eqcheck, at eqcheck's own version, and eqhand is not installed; a check runs on a plain torch
module; a pytest session lists ``plugins: eqcheck-<version>``, records the check, and says that
the HTML report needs ``pip install 'eqcheck[report]'`` (the venv has no matplotlib); escnn,
emlp and jax are neither importable nor imported.
"""

from __future__ import annotations

import importlib.metadata as md
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ("torch", "numpy", "hypothesis", "pytest")
BUILD = ("setuptools",)  # the build backend (pyproject [build-system]); --no-build-isolation
HEAVY = ("escnn", "emlp", "jax", "jaxlib", "e3nn", "objax")


def _name(requirement: str) -> str:
    return re.split(r"[\s;<>=!~\[(]", requirement, maxsplit=1)[0].lower().replace("_", "-")


def closure(roots: tuple[str, ...]) -> list[md.Distribution]:
    """The installed distributions ``roots`` need, transitively (markers and extras ignored: a superset)."""
    seen: dict[str, md.Distribution] = {}
    todo = list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        try:
            dist = md.distribution(name)
        except md.PackageNotFoundError:
            continue  # a marker-guarded requirement for another platform
        seen[name] = dist
        for req in dist.requires or []:
            if "extra ==" not in req:
                todo.append(_name(req))
    return list(seen.values())


def _link_distributions(dists: list[md.Distribution], site: Path) -> None:
    """Symlink each distribution's top-level files and its .dist-info into ``site``."""
    site.mkdir(parents=True)
    for dist in dists:
        tops = {Path(str(f)).parts[0] for f in dist.files or []}
        base = Path(dist.locate_file(""))
        for top in tops:
            if top.endswith(".pth") or top == ".." or top == "__pycache__":
                continue
            src = base / top
            if src.exists() and not (site / top).exists():
                (site / top).symlink_to(src)


def _version_of_source() -> str:
    """eqcheck.__version__ as written in src/eqcheck/__init__.py (the distribution's dynamic version)."""
    text = (ROOT / "src" / "eqcheck" / "__init__.py").read_text(encoding="utf-8")
    found = re.search(r'^__version__ = "([^"]+)"', text, re.M)
    assert found, "src/eqcheck/__init__.py sets no __version__"
    return found.group(1)


def _bare_venv_install(tmp_path: Path, extra_core_dependency: str | None = None) -> tuple[Path, dict, subprocess.CompletedProcess]:
    """A venv that sees only the core closure, and ``pip install --no-index`` of a copy of the
    checkout's eqcheck distribution (optionally with one more core dependency written into its
    pyproject.toml)."""
    dists = closure(CORE + BUILD)
    names = {d.metadata["Name"].lower() for d in dists}
    assert not names & set(HEAVY), f"the core closure pulls in {sorted(names & set(HEAVY))}"

    site, venv, project = tmp_path / "site", tmp_path / "venv", tmp_path / "project"
    _link_distributions(dists, site)
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    py = venv / "bin" / "python"
    venv_site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                                    check=True, capture_output=True, text=True).stdout.strip())
    (venv_site / "core-deps.pth").write_text(f"{site}\n")
    shutil.copytree(ROOT, project, ignore=shutil.ignore_patterns(
        ".venv", ".git", "reports", "data", "runs", "build", "*.egg-info", "__pycache__", "tests",
        "properties", "benchmarks", "docs", ".hypothesis"))
    if extra_core_dependency:
        toml = project / "packages" / "eqcheck" / "pyproject.toml"
        text = toml.read_text(encoding="utf-8")
        toml.write_text(text.replace('  "pytest>=8",\n]', f'  "pytest>=8",\n  "{extra_core_dependency}",\n]', 1),
                        encoding="utf-8")
        assert extra_core_dependency in toml.read_text(encoding="utf-8")

    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "PIP_"))}
    env.update(PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_NO_INPUT="1")
    install = subprocess.run(
        [sys.executable, "-m", "pip", "--python", str(py), "install", "--no-index", "--no-build-isolation",
         "-q", str(project / "packages" / "eqcheck")], capture_output=True, text=True, env=env, cwd=tmp_path)
    return py, env, install


def test_a_heavy_core_dependency_fails_the_bare_install(tmp_path):
    """Negative control: were emlp a core dependency, the bare venv (no index) could not install."""
    _, _, install = _bare_venv_install(tmp_path, extra_core_dependency="emlp>=1.0.3")
    assert install.returncode != 0 and "emlp" in install.stderr, install.stdout + install.stderr


def test_core_install_in_a_bare_venv(tmp_path):
    py, env, install = _bare_venv_install(tmp_path)
    assert install.returncode == 0, f"core install failed:\n{install.stdout}\n{install.stderr}"

    probe = textwrap.dedent("""
        import importlib.metadata as md, importlib.util, sys
        import torch, eqcheck
        print("distribution", md.version("eqcheck"), eqcheck.__version__)
        print("eqhand installed", importlib.util.find_spec("eqhand") is not None)
        rot = eqcheck.ImageRotation(eqcheck.C(4))
        conv = torch.nn.Conv2d(1, 1, 3, padding=1)
        good = eqcheck.check_equivariance(torch.nn.Identity(), torch.rand(2, 1, 9, 9), rot, rot)
        bad = eqcheck.check_equivariance(conv, torch.rand(2, 1, 9, 9), rot, rot)
        print("statuses", good.status, bad.status)
        print("importable", [m for m in {heavy!r} if importlib.util.find_spec(m) is not None])
        print("imported", [m for m in {heavy!r} if m in sys.modules])
    """).format(heavy=HEAVY)
    out = subprocess.run([str(py), "-c", probe], capture_output=True, text=True, env=env, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    version = _version_of_source()
    assert f"distribution {version} {version}" in out.stdout, out.stdout
    assert "eqhand installed False" in out.stdout, out.stdout  # eqcheck's distribution carries no eqhand
    assert "statuses passed failed" in out.stdout, out.stdout  # the broken conv is caught
    assert "importable []" in out.stdout and "imported []" in out.stdout, out.stdout

    # the pytest plugin, from its entry point, in that venv
    (tmp_path / "suite").mkdir()
    (tmp_path / "suite" / "test_user.py").write_text(textwrap.dedent("""
        import sys, pytest, torch, eqcheck

        @pytest.mark.equivariance
        def test_identity_is_equivariant():
            rot = eqcheck.ImageRotation(eqcheck.C(4))
            eqcheck.assert_equivariant(torch.nn.Identity(), torch.rand(1, 1, 7, 7), rot, rot)

        def test_nothing_heavy_was_imported():
            assert not [m for m in ("escnn", "emlp", "jax") if m in sys.modules]
    """))
    run = subprocess.run([str(py), "-m", "pytest", "-p", "no:cacheprovider", "-m", "equivariance or not equivariance",
                          "--eqcheck-report-dir", str(tmp_path / "reports"), str(tmp_path / "suite")],
                         capture_output=True, text=True, env=env, cwd=tmp_path / "suite")
    assert run.returncode == 0, run.stdout + run.stderr
    assert "2 passed" in run.stdout, run.stdout
    assert re.search(rf"^plugins: .*\beqcheck-{re.escape(version)}\b", run.stdout, re.M), run.stdout
    assert "pip install 'eqcheck[report]'" in run.stdout, run.stdout  # no matplotlib here: the hint names eqcheck
    assert (tmp_path / "reports" / "results.json").is_file()  # the plugin recorded the check
