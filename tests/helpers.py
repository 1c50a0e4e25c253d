"""Helpers shared by the test modules: built-in files as dicts, TOML files written from dicts."""

from __future__ import annotations

import tomllib
from pathlib import Path

import tomli_w

import quasivel

DATA = Path(quasivel.__file__).resolve().parent / "data"


def builtin_text(kind: str, name: str) -> str:
    return (DATA / kind / f"{name}.toml").read_text()


def builtin_dict(kind: str, name: str) -> dict:
    return tomllib.loads(builtin_text(kind, name))


def dump_toml(d: dict) -> str:
    return tomli_w.dumps(d)


def write(path: Path, data) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(data if isinstance(data, str) else dump_toml(data))
    return path


def diverging_scenario(tmp_path: Path) -> Path:
    """Case 3 with enormous gains at a coarse step: the state blows up within seconds."""
    d = builtin_dict("scenarios", "case3")
    d["name"] = "diverging"
    d["controller"]["k_D"] = [1e6] * 6
    d["controller"]["k_I"] = [1e6] * 6
    d["dt"] = 0.5
    d["t_final"] = 20.0
    return write(tmp_path / "diverging.toml", d)


def loduha_ravani(M):
    """N_k = M_kk - sum_j L_kj^2 N_j, L_ik = (M_ik - sum_j L_ij L_kj N_j) / N_k (M = L N L^T); Upsilon = L^-T.

    The decomposition (3) written out independently of the package, for the tests that recompute a vehicle.
    """
    import numpy as np

    n = len(M)
    L = np.eye(n)
    N = np.zeros(n)
    for k in range(n):
        N[k] = M[k, k] - np.sum(L[k, :k] ** 2 * N[:k])
        for i in range(k + 1, n):
            L[i, k] = (M[i, k] - np.sum(L[i, :k] * L[k, :k] * N[:k])) / N[k]
    return np.linalg.inv(L.T), N
