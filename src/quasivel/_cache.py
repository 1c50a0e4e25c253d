"""Where Numba keeps the compiled kernel: one directory per compiled code, however quasivel is started.

Numba's default is a ``__pycache__`` next to the sources, and its cache checks only the file
that defines an entry point (numba issue 1833): edit a block the entry calls or inlines, or
install a version of quasivel where only a block changed, and the old machine code would be
loaded and run. Importing :mod:`quasivel` therefore sets ``NUMBA_CACHE_DIR``, unless the user
has set it, to ``<base>/<key>``: ``<base>`` is a per-user directory (:func:`default_cache_dir`)
and ``<key>`` (:func:`kernel_key`) a hash of every source file that goes into the compiled
kernel (the ``_kernel*`` modules, the allocation kernel and its C text ``qv_alloc.c``, and every
quasivel module they import, transitively), the numba and numpy versions, the CPU and which build
of the thrust allocation the engine calls (:func:`c_allocation`). A changed block, a new version or
another CPU compiles afresh into a directory of its own; two versions side by side do not
overwrite each other's code. ``quasivel``, ``python -m quasivel``, ``import quasivel`` and the
worker processes of a sweep (which inherit the environment) all read and write the same cache.

Directories of other keys not used for :data:`PRUNE_DAYS` days are removed when a new key's
directory is made; ``quasivel cache info`` and ``quasivel cache clear`` show and empty the base.
Only the standard library is imported here: ``import quasivel`` stays light.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import sys
import time
from importlib import metadata
from pathlib import Path

__all__ = ["configure_numba_cache", "default_cache_dir", "kernel_key", "kernel_sources", "cache_entries",
           "clear_cache", "c_compiler", "c_allocation", "PRUNE_DAYS"]

#: The environment variable Numba reads its cache directory from.
ENV = "NUMBA_CACHE_DIR"
#: The package's root directory.
ROOT = Path(__file__).resolve().parent
#: The modules that define compiled functions (globs relative to the package); what they import
#: from quasivel is added by :func:`kernel_sources`.
KERNEL_GLOBS = ("engine/_kernel*.py", "model/allocation_kernel.py", "model/qv_alloc.c")
#: Set to 0 to allocate with the numba form of the allocation instead of its C build (:func:`c_allocation`).
C_ALLOCATION_ENV = "QUASIVEL_C_ALLOCATION"
#: Directories of other keys unused for this many days are pruned.
PRUNE_DAYS = 30

_IMPORT = re.compile(r"^\s*from\s+(\.+)([\w.]*)\s+import\s+\(?([^)#\n]*)", re.M)


def default_cache_dir() -> Path:
    """The per-user base directory of the compiled kernel's caches.

    ``$XDG_CACHE_HOME/quasivel/numba`` (``~/.cache/quasivel/numba`` when
    ``XDG_CACHE_HOME`` is unset; ``%LOCALAPPDATA%\\quasivel\\numba`` on Windows).

    Returns
    -------
    pathlib.Path
        The directory (not created).
    """
    if os.name == "nt" and os.environ.get("LOCALAPPDATA"):
        base = Path(os.environ["LOCALAPPDATA"])
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quasivel" / "numba"


def _resolve(src: Path, dots: str, mod: str, names: str) -> list[Path]:
    """The quasivel source files that ``from <dots><mod> import <names>`` in ``src`` reads."""
    pkg = src.parent
    for _ in range(len(dots) - 1):
        pkg = pkg.parent
    target = pkg.joinpath(*mod.split(".")) if mod else pkg
    out = []
    if target.with_suffix(".py").is_file():
        out.append(target.with_suffix(".py"))
    elif target.is_dir():
        out.append(target / "__init__.py")
        for name in re.findall(r"\w+", names):  # from . import module
            if (target / f"{name}.py").is_file():
                out.append(target / f"{name}.py")
    return [p for p in out if p.is_file() and ROOT in p.parents]


def kernel_sources() -> list[Path]:
    """Every source file that goes into the compiled kernel: :data:`KERNEL_GLOBS` and, transitively,
    the quasivel modules they import from (relative imports, as the package writes them).

    Returns
    -------
    list of pathlib.Path
        Sorted.
    """
    todo = [p for g in KERNEL_GLOBS for p in ROOT.glob(g)]
    seen: set[Path] = set()
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        for dots, mod, names in _IMPORT.findall(p.read_text(encoding="utf-8")):
            todo.extend(_resolve(p, dots, mod, names))
    return sorted(seen)


def c_compiler() -> str | None:
    """The C compiler quasivel builds with: ``$CC``, else ``gcc``, else ``cc`` on the PATH; None if there is none."""
    return os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")


def c_allocation() -> str | None:
    """The compiler the engine's thrust allocation is built with (:mod:`quasivel.model.allocation_c`), or None.

    None, and the engine compiles the allocation's numba form, when there is no C compiler or
    ``$QUASIVEL_C_ALLOCATION`` is ``0``. Part of :func:`kernel_key`: the two builds of the engine
    never share a cache directory.
    """
    if os.environ.get(C_ALLOCATION_ENV, "").strip() == "0":
        return None
    return c_compiler()


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "none"


def _cpu() -> str:
    """The CPU's model name and flags, as the kernel is compiled for the host (numba's default)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            info = f.read(65536)
        model = re.search(r"^model name\s*:\s*(.*)$", info, re.M)
        flags = re.search(r"^flags\s*:\s*(.*)$", info, re.M)
        return f"{model.group(1) if model else ''}|{flags.group(1) if flags else ''}"
    except OSError:
        import platform

        return f"{platform.machine()}|{platform.processor()}"


def kernel_key() -> str:
    """The name of the cache directory of this code: ``<quasivel version>-<hash>``.

    The hash covers the bytes of :func:`kernel_sources` (with their paths inside the package), the
    numba, llvmlite and numpy versions, the Python version, the CPU (:func:`_cpu`) and the
    allocation's build (:func:`c_allocation`: the compiler's path, or numba).

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    for p in kernel_sources():
        h.update(p.relative_to(ROOT).as_posix().encode() + b"\0" + p.read_bytes() + b"\0")
    for dist in ("numba", "llvmlite", "numpy"):
        h.update(f"{dist} {_version(dist)}\0".encode())
    h.update(f"python {sys.version_info[:2]}\0{_cpu()}\0allocation {c_allocation() or 'numba'}".encode())
    version = _version("quasivel")
    return f"{version}-{h.hexdigest()[:16]}"


def _writable(path: Path) -> bool:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    return os.access(path, os.W_OK | os.X_OK)


def _prune(base: Path, keep: Path, days: float = PRUNE_DAYS) -> None:
    """Remove the key directories of ``base`` other than ``keep`` not modified for ``days`` days."""
    cutoff = time.time() - days * 86400.0
    try:
        for d in base.iterdir():
            if d.is_dir() and d != keep and d.stat().st_mtime < cutoff:
                shutil.rmtree(d, ignore_errors=True)
    except OSError:
        pass


def configure_numba_cache() -> str:
    """Set ``NUMBA_CACHE_DIR`` to ``default_cache_dir() / kernel_key()`` unless the user has set it.

    A cache directory that cannot be created falls back to one under the system's temporary
    directory. If Numba was imported before quasivel, its already-read configuration is updated
    too. A user's own ``NUMBA_CACHE_DIR`` is used as it is (and then the user keeps it fresh).

    Returns
    -------
    str
        The cache directory in use.
    """
    chosen = os.environ.get(ENV)
    if not chosen:
        key = kernel_key()
        base = default_cache_dir()
        path = base / key
        new = not path.exists()
        if not _writable(path):
            import tempfile

            base = Path(tempfile.gettempdir()) / f"quasivel-numba-{os.getuid() if hasattr(os, 'getuid') else 'user'}"
            path = base / key
            _writable(path)  # created here; if even that fails, Numba reports the directory it cannot use
        elif new:
            _prune(base, path)
        else:
            try:
                os.utime(path)  # in use: not pruned
            except OSError:
                pass
        chosen = os.environ[ENV] = str(path)
        numba = sys.modules.get("numba")
        if numba is not None and not getattr(numba.config, "CACHE_DIR", ""):
            numba.config.CACHE_DIR = chosen
    return chosen


def cache_entries(base: Path | None = None) -> list[tuple[Path, int, float]]:
    """The key directories under ``base`` (default :func:`default_cache_dir`): ``(path, bytes, mtime)``."""
    base = default_cache_dir() if base is None else base
    out = []
    if base.is_dir():
        for d in sorted(base.iterdir()):
            if d.is_dir():
                size = sum(f.stat().st_size for f in d.rglob("*") if f.is_file())
                out.append((d, size, d.stat().st_mtime))
    return out


def clear_cache(base: Path | None = None) -> int:
    """Remove every key directory under ``base`` (default :func:`default_cache_dir`); returns how many."""
    entries = cache_entries(base)
    for d, _, _ in entries:
        shutil.rmtree(d, ignore_errors=True)
    return len(entries)
