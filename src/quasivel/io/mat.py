"""``trajectory.mat``: a run as a MATLAB 5 MAT-file (``scipy.io.savemat``, compressed).

Readable by MATLAB (``load trajectory.mat``), Octave and ``scipy.io.loadmat``. Variables:

* ``t`` (K x 1, s) and ``lyapunov`` (K x 1, J: L of (20)/(30));
* ``eta``, ``nu``, ``nu_d``, ``tau``, ``tau_cmd``, ``z`` (K x n), the arrays of :class:`quasivel.Result`;
* ``quasi_velocity_energy`` (K x n, J: ``K_i = 1/2 N_i xi_i^2``) when the run records the plant's
  decomposition (3);
* ``thrust`` and ``thrust_cmd`` (K x k, N: actual and allocated thrust of each thruster) with thruster
  allocation, ``quaternion`` (K x 4, ``[q_w, q_x, q_y, q_z]``) with quaternion attitude;
* ``metadata``, a struct: ``scenario``, ``vehicle``, ``controller``, ``dt``, ``dof``, the
  component ``labels`` (struct of cell arrays ``eta``, ``nu``, ``tau``, and ``thrust`` and
  ``quaternion`` when present; ``x, z, theta`` / ``u, w, q`` / ``X, Z, M`` in the vertical plane), the ``units`` of every
  variable (struct of cell arrays, one unit per column), ``quasivel_version`` and every other
  entry of ``Result.metadata`` (gains, tau_max, t_final, ...; a missing value is ``[]``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["write_mat", "mat_metadata", "ARRAYS"]

#: The per-sample variables, in file order.
ARRAYS = ("t", "eta", "nu", "nu_d", "tau", "tau_cmd", "z", "lyapunov")

_ETA_UNITS = {6: ("m", "m", "m", "rad", "rad", "rad"), 3: ("m", "m", "rad")}
_NU_UNITS = {6: ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s"), 3: ("m/s", "m/s", "rad/s")}
_TAU_UNITS = {6: ("N", "N", "N", "N m", "N m", "N m"), 3: ("N", "N", "N m")}


def _cell(strings) -> np.ndarray:
    """A 1 x k MATLAB cell array of strings."""
    strings = list(strings)
    out = np.empty((1, len(strings)), dtype=object)
    out[0, :] = strings
    return out


def _field(key: str) -> str:
    """``key`` as a valid MATLAB field name (letters, digits, underscores; starts with a letter; <= 31)."""
    name = re.sub(r"\W", "_", str(key))
    if not name or not name[0].isalpha():
        name = "x" + name
    return name[:31]


def _mat_value(v):
    """A value of ``Result.metadata`` in a form ``savemat`` stores (None as ``[]``, dicts as structs)."""
    if v is None:
        return np.zeros((0, 0))
    if isinstance(v, dict):
        return {_field(k): _mat_value(x) for k, x in v.items()}
    if isinstance(v, (str, bool, int, float, np.generic)):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        try:
            return np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            return _cell([_mat_value(x) for x in v])
    return str(v)


def mat_metadata(result) -> dict:
    """The ``metadata`` struct of ``trajectory.mat`` as a dict (field -> value).

    Parameters
    ----------
    result : Result
        The run.
    """
    from .._version import version

    n = result.dof
    meta = {_field(k): _mat_value(v) for k, v in result.metadata.items()}
    meta.update(
        scenario=str(result.metadata.get("scenario") or ""),
        vehicle=str(result.metadata.get("vehicle") or ""),
        controller=str(result.metadata.get("controller") or ""),
        dt=float(result.metadata["dt"]) if result.metadata.get("dt") is not None else np.zeros((0, 0)),
        dof=n,
        samples=len(result.t),
        labels={"eta": _cell(result.eta_labels), "nu": _cell(result.labels), "tau": _cell(result.tau_labels)},
        units={
            "t": "s", "eta": _cell(_ETA_UNITS[n]), "nu": _cell(_NU_UNITS[n]), "nu_d": _cell(_NU_UNITS[n]),
            "tau": _cell(_TAU_UNITS[n]), "tau_cmd": _cell(_TAU_UNITS[n]),
            "z": _cell(u.removesuffix("/s") for u in _NU_UNITS[n]), "lyapunov": "J",
            "quasi_velocity_energy": "J",
        },
        quasivel_version=version(),
    )
    if result.thrust is not None:
        k = result.n_thrusters
        meta["labels"]["thrust"] = _cell(result.thruster_names)
        meta["units"]["thrust"] = meta["units"]["thrust_cmd"] = _cell(["N"] * k)
    if result.quaternion is not None:
        meta["labels"]["quaternion"] = _cell(("qw", "qx", "qy", "qz"))
        meta["units"]["quaternion"] = _cell(["1"] * 4)
    return meta


def write_mat(result, path) -> Path:
    """Write ``result`` to a MATLAB 5 MAT-file (compressed; see the module docstring for its variables).

    Parameters
    ----------
    result : Result
        The run.
    path : str or Path
        The file (overwritten).

    Returns
    -------
    Path
        ``path``.
    """
    from scipy.io import savemat

    path = Path(path)
    data = {k: np.asarray(getattr(result, k), dtype=float) for k in ARRAYS}
    data["t"] = data["t"].reshape(-1, 1)
    data["lyapunov"] = data["lyapunov"].reshape(-1, 1)
    if result.has_plant_decomposition:
        data["quasi_velocity_energy"] = result.quasi_velocity_energy
    for k in ("thrust", "thrust_cmd", "quaternion"):
        if getattr(result, k) is not None:
            data[k] = np.asarray(getattr(result, k), dtype=float).reshape(len(result.t), -1)
    data["metadata"] = mat_metadata(result)
    savemat(path, data, format="5", do_compression=True, oned_as="column", long_field_names=False)
    return path
