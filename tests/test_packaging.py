"""Issue 9 point 7: a wheel and an sdist people can install, with the package data inside.

``python -m build`` turns a copy of the source tree into an sdist and a wheel built from
that sdist (so the sdist is complete too). The wheel is installed with ``pip --no-deps``
into a fresh virtual environment that sees the test environment's site-packages through
a ``.pth`` file (NumPy, SciPy, Numba and Matplotlib are not downloaded again); quasivel
itself must then come from the installed wheel, not from ``src/``. ``quasivel paper``
runs there on a short horizon. The kernel runs with ``NUMBA_DISABLE_JIT=1``: the wheel is
pure Python, so compiling it proves nothing about packaging and would cost a cold
compile (the installed sources are at a new path, so Numba's cache does not apply).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import tarfile
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "quasivel"
#: Files the build must leave out (byte code, Numba's cache, compiled objects).
BUILD_JUNK = {".pyc", ".nbi", ".nbc", ".so", ".o"}
#: The licence warnings of setuptools >= 77 that the SPDX ``license`` string removes.
LICENCE_WARNINGS = ("License classifiers are deprecated", "project.license` as a TOML table is deprecated")


def _package_files(top: Path) -> set[str]:
    """Every file of the package tree under ``top``, as ``quasivel/...`` paths, build junk left out."""
    return {
        "quasivel/" + p.relative_to(top).as_posix()
        for p in top.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts and p.suffix not in BUILD_JUNK
    }


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(dist directory, build log, source copy) of ``python -m build`` run on a copy of the tree."""
    tmp = tmp_path_factory.mktemp("packaging")
    src = tmp / "src-copy"
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", *(f"*{s}" for s in BUILD_JUNK))
    shutil.copytree(ROOT / "src", src / "src", ignore=ignore)
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy2(ROOT / name, src / name)
    dist = tmp / "dist"
    # --no-isolation: the test extra provides setuptools >= 77, so the build needs no network
    proc = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist), str(src)],
                          capture_output=True, text=True, timeout=300)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-3000:]
    return dist, log, src


def _version() -> str:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]


def test_build_makes_wheel_and_sdist_without_licence_warning(built):
    dist, log, _ = built
    version = _version()
    assert sorted(p.name for p in dist.iterdir()) == sorted(
        [f"quasivel-{version}-py3-none-any.whl", f"quasivel-{version}.tar.gz"])
    for warning in LICENCE_WARNINGS:
        assert warning not in log


def test_wheel_holds_every_file_of_the_package_and_nothing_else(built):
    dist, _, src = built
    with zipfile.ZipFile(next(dist.glob("*.whl"))) as whl:
        names = whl.namelist()
    in_wheel = {n for n in names if n.startswith("quasivel/")}
    in_tree = _package_files(src / "src" / "quasivel")
    assert any(not n.endswith(".py") for n in in_tree), "the package has data files (scenarios, vehicles)"
    assert sorted(in_tree - in_wheel) == [], "missing from the wheel"
    assert sorted(in_wheel - in_tree) == [], "in the wheel but not in the source tree"
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)


def test_sdist_holds_the_package_data_and_licence(built):
    dist, _, src = built
    with tarfile.open(next(dist.glob("*.tar.gz"))) as sd:
        names = {n.split("/", 1)[1] for n in sd.getnames() if "/" in n}
    data = {"src/" + n for n in _package_files(src / "src" / "quasivel") if not n.endswith(".py")}
    assert data and sorted(data - names) == []
    assert {"LICENSE", "README.md", "pyproject.toml"} <= names


def _fresh_venv(where: Path) -> Path:
    """A virtual environment with pip whose sys.path ends with the test environment's site-packages."""
    venv.EnvBuilder(with_pip=False).create(where)
    py = where / "bin" / "python"
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "_test_env_deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    return py


def test_installed_wheel_runs_paper(built, tmp_path):
    dist, _, _ = built
    py = _fresh_venv(tmp_path / "venv")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env.update(NUMBA_DISABLE_JIT="1", MPLBACKEND="Agg", NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--quiet", "--no-deps",
                    "--no-index", str(next(dist.glob("*.whl")))], check=True, env=env, timeout=300)

    probe = subprocess.run([str(py), "-c", "import quasivel; print(quasivel.__file__); print(quasivel.__version__)"],
                           capture_output=True, text=True, env=env, cwd=tmp_path, check=True).stdout.split("\n")
    assert Path(probe[0]).resolve().is_relative_to((tmp_path / "venv").resolve()), probe[0]
    assert probe[1] == _version()

    script = tmp_path / "venv" / "bin" / "quasivel"
    version = subprocess.run([str(script), "--version"], capture_output=True, text=True, env=env, check=True)
    assert _version() in version.stdout

    out = tmp_path / "paper"
    proc = subprocess.run([str(script), "paper", "--out", str(out), "--t-final", "0.1", "--dt", "0.01"],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "report.md").is_file()
    for case in ("case1", "case2", "case3"):
        assert (out / case / "trajectory.csv").stat().st_size > 0
        assert list((out / case).glob("*.png")), f"{case} has no figures"
