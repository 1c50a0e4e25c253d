"""The compiled engine's entry points and the named structures they take: its public face.

The other subpackages call the kernel through this module and :mod:`quasivel.engine.layout`
(the data layouts) only; the ``_kernel*`` modules are this subpackage's own. How the entries
are built and cached is in ``docs/architecture.md`` ("The kernel"); :mod:`quasivel.sim.warmup`
compiles them ahead of use.

* ``RUN``, ``RUN_PLAIN``: one closed loop, by variant (with and without the real-vehicle
  features); ``BATCH``, ``BATCH_PLAIN``: B closed loops on the scalar engine;
  ``run_batch_soa`` (and ``soa_supported``): B closed loops on the vectorized engine;
  ``law_rt``: one tick of the law (:class:`quasivel.control.RealTimeLaw`).
* The variants ``E6, Q6, H3, V3`` (``variant``, ``eta_length``), the status codes
  ``OK, NONFINITE, SINGULAR, BOUND``, and the structures an entry takes: ``Plant``
  (``plant_structure``), ``Env``, ``Act``, ``Sens``, ``LawX``, ``RefArrays``
  (``reference_table``); their builders from a scenario's parts are in
  :mod:`quasivel.engine.structures`.
* The per-run metrics' names (``AXIS_METRICS``, ``SCALAR_METRICS``, ``metrics_size``), the
  metrics block ``accumulate`` and the length ``LAST`` (s) of the last window.
"""

from __future__ import annotations

from ._kernel import (BATCH, BATCH_PLAIN, BOUND, NONFINITE, OK, RUN, RUN_PLAIN, SINGULAR, law_rt,  # noqa: F401
                      n_log_samples, log_width)
from ._kernel_blocks import Act, Env, RefArrays, Sens  # noqa: F401
from ._kernel_law import LawX  # noqa: F401
from ._kernel_metrics import AXIS_METRICS, LAST, SCALAR_METRICS, accumulate, metrics_size  # noqa: F401
from ._kernel_plant import E6, H3, Q6, V3, Plant, eta_length, variant  # noqa: F401
from ._kernel_single import reference_table  # noqa: F401
from ._kernel_soa import run_batch_soa, soa_supported  # noqa: F401
from .structures import plant_structure  # noqa: F401

__all__ = ["RUN", "RUN_PLAIN", "BATCH", "BATCH_PLAIN", "run_batch_soa", "soa_supported", "law_rt", "variant",
           "eta_length", "E6", "Q6", "H3", "V3", "OK", "NONFINITE", "SINGULAR", "BOUND", "Plant", "plant_structure",
           "Env", "Act", "Sens", "LawX", "RefArrays", "reference_table", "AXIS_METRICS", "SCALAR_METRICS", "LAST",
           "metrics_size", "accumulate", "n_log_samples", "log_width"]
