"""Issue 9 point 7: a light ``quasivel --help``, a lazy package, one Numba cache directory.

Only what is deterministic is asserted: which modules ``--help`` imports (not how long it
takes; ``benchmarks/cli_startup.py`` measures that), that the lazily registered commands'
listing equals the one their own definitions give, that every public name of
``quasivel`` still resolves, and that the console script, ``python -m quasivel`` and
``import quasivel`` hand Numba the same cache directory.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import quasivel
from quasivel import _cache
from quasivel.cli import main

#: Libraries ``quasivel --help`` must not import (about 0.7 s and 200 MB between them).
HEAVY = ("numpy", "numba", "matplotlib", "scipy", "pandas", "pyarrow", "pydantic")

BIN = Path(sys.executable).parent


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(extra)
    return env


def _imported_by(args: list[str]) -> list[str]:
    """The heavy top-level modules imported while ``quasivel ARGS`` runs (in a fresh interpreter)."""
    code = ("import sys, json\n"
            "from quasivel.cli import main\n"
            "try:\n"
            f"    main({args!r}, prog_name='quasivel')\n"
            "except SystemExit:\n"
            "    pass\n"
            f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({list(HEAVY)!r}))))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("args", [["--help"], ["--version"], ["run", "--help"], ["paper", "--help"]])
def test_help_imports_no_heavy_library(args):
    assert _imported_by(args) == [], (
        "a module imported at start-up imports a heavy library at its top: register commands with "
        "main.add_lazy_command in cli.py and import heavy libraries inside the command functions")


#: Every lazily registered command: its ``--help`` imports only its CLI module (issue 9 point 7).
LAZY_HELP = ["sweep", "sweep-report", "tune", "robust-bound", "certificate", "codegen", "fmu"]


def test_the_help_list_names_lazy_commands():
    assert set(LAZY_HELP) <= set(main.lazy_commands), sorted(main.lazy_commands)


@pytest.mark.parametrize("command", LAZY_HELP)
def test_subcommand_help_imports_no_heavy_library(command):
    """``quasivel COMMAND --help`` loads the command's module, but neither numpy nor numba, scipy, ..."""
    assert _imported_by([command, "--help"]) == [], (
        f"quasivel {command} --help imports a heavy library: move the import into the function that needs it")


def test_cli_modules_defaults_equal_their_sources():
    """The CLI modules write out the defaults of numpy-importing modules for ``--help``; they must agree."""
    from quasivel.studies import certificate, robust, robust_cli, sweep_cli

    assert sweep_cli.DEFAULT_TOLERANCE == certificate.DEFAULT_TOLERANCE
    assert (robust_cli.DEFAULT_MARGIN, robust_cli.DEFAULT_SAFETY) == (robust.DEFAULT_MARGIN, robust.DEFAULT_SAFETY)


def test_import_quasivel_is_light_and_public_names_resolve():
    code = ("import sys, json, quasivel\n"
            "light = sorted({m.split('.')[0] for m in sys.modules} & set(%r))\n"
            "missing = [n for n in quasivel.__all__ if getattr(quasivel, n, None) is None]\n"
            "print(json.dumps([light, missing, 'numpy' in sys.modules]))\n" % (list(HEAVY),))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    light, missing, numpy_after = json.loads(proc.stdout)
    assert light == []
    assert missing == []
    assert numpy_after  # the names really were imported on access


def test_lazy_names_are_the_modules_objects():
    import quasivel.control
    import quasivel.sim.api

    assert quasivel.simulate is quasivel.sim.api.simulate  # cached in the module after the first access
    assert quasivel.RealTimeLaw is quasivel.control.RealTimeLaw
    assert set(quasivel.__all__) <= set(dir(quasivel))
    assert callable(quasivel.simulate)  # the function, not a submodule
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        quasivel.no_such_name  # noqa: B018


def test_a_submodule_named_like_a_public_name_does_not_shadow_it():
    code = ("import quasivel\nimport quasivel.sim.simulate\nfrom quasivel.sim.api import simulate\n"
            "print(quasivel.simulate is simulate)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    assert proc.stdout.split() == ["True"]


def test_lazy_commands_list_their_own_short_help():
    """``quasivel --help`` before any command module is imported equals the listing after."""
    code = ("import json, click\n"
            "from click.testing import CliRunner\n"
            "from quasivel.cli import main\n"
            "before = CliRunner().invoke(main, ['--help'], prog_name='quasivel').output\n"
            "ctx = click.Context(main, info_name='quasivel')\n"
            "loaded = [main.get_command(ctx, n) is not None for n in main.lazy_commands]\n"
            "after = CliRunner().invoke(main, ['--help'], prog_name='quasivel').output\n"
            "print(json.dumps([before, after, loaded, sorted(main.lazy_commands), sorted(main.commands)]))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_env(), check=True)
    before, after, loaded, lazy, commands = json.loads(proc.stdout)
    assert lazy and all(loaded)
    assert set(lazy) <= set(commands)
    assert before == after, ("a lazily registered command's short help in cli.py (add_lazy_command) differs "
                             "from the first line of its docstring: make them the same")
    for name in lazy:
        assert f"\n  {name} " in before


def _cache_dirs(env) -> dict[str, str]:
    probe = "import numba.core.config as c; print(c.CACHE_DIR)"
    ways = {
        "import quasivel": [sys.executable, "-c", f"import quasivel; {probe}"],
        "python -m quasivel": [sys.executable, "-c",
                               "import runpy, sys; sys.argv = ['quasivel', '--version']\n"
                               "try:\n    runpy.run_module('quasivel', run_name='__main__')\n"
                               f"except SystemExit:\n    pass\n{probe}"],
        "console script": [sys.executable, "-c",
                           "import sys; from importlib.metadata import entry_points\n"
                           "main = entry_points(group='console_scripts')['quasivel'].load()\n"
                           "try:\n    main(['--version'])\n"
                           f"except SystemExit:\n    pass\n{probe}"],
    }
    return {way: subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout.split()[-1]
            for way, cmd in ways.items()}


def test_one_numba_cache_directory_however_started(tmp_path):
    env = _env(XDG_CACHE_HOME=str(tmp_path / "xdg"))
    dirs = _cache_dirs(env)
    expected = str(tmp_path / "xdg" / "quasivel" / "numba" / _cache.kernel_key())
    assert dirs == dict.fromkeys(dirs, expected)
    assert Path(expected).is_dir()


def test_user_numba_cache_dir_wins(tmp_path):
    mine = str(tmp_path / "mine")
    dirs = _cache_dirs(_env(NUMBA_CACHE_DIR=mine, XDG_CACHE_HOME=str(tmp_path / "xdg")))
    assert set(dirs.values()) == {mine}


def test_unwritable_cache_home_falls_back(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    chosen = _cache.configure_numba_cache()
    assert not chosen.startswith(str(blocker))
    assert os.environ["NUMBA_CACHE_DIR"] == chosen
    assert os.access(chosen, os.W_OK)


def test_console_script_is_installed_next_to_python():
    """The entry point of pyproject.toml is the group the tests drive."""
    assert (BIN / "quasivel").exists()
    assert quasivel.cli.main is main
