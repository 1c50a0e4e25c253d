"""Writers of a run's files, one module per file format.

:mod:`quasivel.io.mat` writes ``trajectory.mat`` (MATLAB 5), :mod:`quasivel.io.parquet`
``trajectory.parquet``; :mod:`quasivel.io.formats` parses ``quasivel run --format`` and writes
the chosen ones. The CSV and JSON forms stay with :class:`quasivel.Result` (``to_csv``,
``to_json``); the MAT and Parquet writers take a result (``write_mat(result, path)``,
``write_parquet(result, path)``), so that :mod:`quasivel.sim` does not import this subpackage.
Heavy libraries are imported inside the writers.
"""
