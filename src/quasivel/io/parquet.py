"""``trajectory.parquet``: the columns of ``trajectory.csv`` as an Apache Parquet file (pyarrow).

The columns, their names and order are exactly :meth:`quasivel.Result.columns` (``t``, eta's,
nu's, ``*_d``, tau's, ``L``, ``K1..Kn``, then ``f1..fk`` with thrusters and ``qw, qx, qy, qz`` with
quaternions), float64; with thrusters the allocated thrust follows as ``f1_cmd..fk_cmd`` (the CSV
leaves it out); the run's metadata is stored as JSON under the
schema metadata key ``quasivel`` (with ``quasivel_version``). Any Parquet reader opens it
(pandas, polars, DuckDB, Spark, MATLAB's ``parquetread``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

__all__ = ["write_parquet", "METADATA_KEY"]

#: Schema metadata key holding the run's metadata as JSON.
METADATA_KEY = b"quasivel"


def write_parquet(result, path) -> Path:
    """Write ``result``'s CSV columns to a Parquet file (zstd compression).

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
    import pyarrow as pa
    import pyarrow.parquet as pq

    from .._version import version

    path = Path(path)
    cols = result.columns()
    if result.thrust_cmd is not None:
        fc = np.asarray(result.thrust_cmd, dtype=float)
        cols.update({f"f{i + 1}_cmd": fc[:, i] for i in range(fc.shape[1])})
    table = pa.table({k: np.ascontiguousarray(v, dtype=float) for k, v in cols.items()})
    meta = json.dumps({**result.metadata, "quasivel_version": version()})
    table = table.replace_schema_metadata({METADATA_KEY: meta.encode()})
    pq.write_table(table, path, compression="zstd")
    return path
