"""Vehicle files (TOML): the closed schema and loading (docs/vehicles.md).

Every error is one :class:`~quasivel.errors.ConfigError` naming the file and the key. A file whose
damping is not dissipative at some velocities loads with a one-line warning naming the region
(:func:`quasivel.model.dissipativity.damping_check`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pydantic

from .. import _config
from ..errors import ConfigError
from .dissipativity import DampingWarning, damping_check, parse_damping_terms
from .thrusters import thrusters_from_tables
from .vehicle import DOF_LABELS, PLANES, Vehicle

__all__ = ["vehicle_from_dict", "load_vehicle", "builtin_vehicles"]

Number = float
Matrix = list[list[Number]]


class ThrusterTable(_config.Closed):
    """One ``[[thrusters]]`` table (docs/vehicles.md)."""

    name: str | None = None
    position: list[Number]
    direction: list[Number]
    f_min: Number
    f_max: Number
    time_constant: Number = 0.0
    rate_limit: Number | None = None


class DampingTermTable(_config.Closed):
    """One ``[[damping_terms]]`` table: ``D(nu)[row, column] += value * |nu_by|**power``."""

    row: str
    column: str
    by: str
    power: int = pydantic.Field(strict=True)
    value: Number


class _VehicleFile(_config.Closed):
    """Schema of a vehicle TOML file (see README, "Your own vehicle")."""

    name: str | None = None
    description: str = ""
    dof: int = pydantic.Field(strict=True)
    mass: Number
    inertia: Number | list[Number] | Matrix
    r_g: list[Number] = [0.0, 0.0, 0.0]
    r_b: list[Number] = [0.0, 0.0, 0.0]
    weight: Number | None = None
    buoyancy: Number | None = None
    added_mass: list[Number] | Matrix
    linear_damping: list[Number] | Matrix
    quadratic_damping: list[Number] | Matrix | None = None
    tau_max: list[Number] | None = None
    plane: str | None = None
    damping_terms: list[DampingTermTable] = []
    thrusters: list[ThrusterTable] = []


def vehicle_from_dict(data: dict, *, source: str | None = None, name: str | None = None) -> Vehicle:
    """Build a Vehicle from the contents of a vehicle file; errors name ``source`` and the key.

    Parameters
    ----------
    data : dict
        The parsed TOML (docs/vehicles.md).
    source : str, optional
        The file it came from, named in errors.
    name : str, optional
        The vehicle's name when ``data`` has no ``name`` key.
    """
    spec = _config.parse(_VehicleFile, data, source=source)
    kwargs = spec.model_dump(exclude={"damping_terms", "thrusters"})
    kwargs["name"] = spec.name or name or "vehicle"
    if spec.plane is not None and spec.dof == 3 and spec.plane not in PLANES:
        raise ConfigError(f"must be \"horizontal\" or \"vertical\", got {spec.plane!r}", source=source, key="plane")
    if spec.damping_terms:
        labels = DOF_LABELS[6] if spec.dof == 6 else tuple(DOF_LABELS[6][i] for i in PLANES[spec.plane or "horizontal"])
        kwargs["damping_terms"] = parse_damping_terms([t.model_dump() for t in spec.damping_terms],
                                                      labels, source=source)
    kwargs["thrusters"] = thrusters_from_tables([t.model_dump() for t in spec.thrusters], source)
    try:
        vehicle = Vehicle(**kwargs)
    except ConfigError as exc:
        raise exc.located(source) from None
    _check_thrusters(vehicle, source)
    check = damping_check(vehicle)
    if check.message:
        warnings.warn(str(ConfigError(check.message, source=source, key="damping")), DampingWarning, stacklevel=2)
    return vehicle


def _check_thrusters(vehicle, source) -> None:
    """What the thruster layout can deliver: each axis's pure capacity against tau_max (an error naming the axis),
    and a warning when T is nearly singular (condition number above :data:`CONDITION_LIMIT`)."""
    if not vehicle.thrusters:
        return
    from .thrusters import CONDITION_LIMIT, axis_capacity

    T = np.asarray(vehicle.thruster_matrix, dtype=float)
    labels = vehicle_labels(vehicle)
    s = np.linalg.svd(T, compute_uv=False)
    if s[-1] <= 0 or s[0] / s[-1] > CONDITION_LIMIT:
        cond = "infinite" if s[-1] <= 0 else f"{s[0] / s[-1]:.3g}"
        warnings.warn(str(ConfigError(f"the thruster layout is nearly singular: condition number of T {cond} > "
                                      f"{CONDITION_LIMIT:g}; some directions of tau take far more thrust than others",
                                      source=source, key="thrusters")), UserWarning, stacklevel=3)
    if vehicle.tau_max is None:
        return
    f_min = np.array([t.f_min for t in vehicle.thrusters])
    f_max = np.array([t.f_max for t in vehicle.thrusters])
    cap = axis_capacity(T, f_min, f_max)
    for i, (lab, tm, c) in enumerate(zip(labels, vehicle.tau_max, cap)):
        if tm > c * (1.0 + 1e-3) + 1e-9:
            unit = "N" if lab in ("X", "Y", "Z") else "N m"
            raise ConfigError(f"axis {lab}: the thrusters give at most {c:.3g} {unit} along it (with the other "
                              f"components zero, within f_min..f_max), but tau_max[{i}] = {tm:.6g} {unit}",
                              source=source, key="thrusters")


def vehicle_labels(vehicle) -> tuple[str, ...]:
    """The generalized-force names of the vehicle's axes (X Y Z K M N, or a plane's three)."""
    six = ("X", "Y", "Z", "K", "M", "N")
    if vehicle.dof == 6:
        return six
    return tuple(six[i] for i in PLANES[getattr(vehicle, "plane", None) or "horizontal"])


def load_vehicle(name_or_path: str | Path, *, relative_to: Path | None = None) -> Vehicle:
    """Load a built-in vehicle by name (``quasivel vehicles`` lists them) or a TOML file by path.

    Parameters
    ----------
    name_or_path : str or Path
        A built-in name or a path to a TOML file.
    relative_to : Path, optional
        Folder against which a relative path is resolved first (a scenario's folder).

    Raises
    ------
    ConfigError
        Naming the file, the key and the problem.
    """
    path = _config.resolve("vehicles", name_or_path, relative_to=relative_to)
    return vehicle_from_dict(_config.read_toml(path), source=str(path), name=path.stem)


def builtin_vehicles() -> list[str]:
    """Names of the vehicles shipped with quasivel."""
    return _config.builtin_names("vehicles")
