"""The compiled engine's entry points, the public face of :mod:`quasivel.sim._kernel` for the other subpackages.

Their data layouts are in :mod:`quasivel.sim.layout`; how the entries are built and cached is in
``docs/architecture.md`` ("The kernel"); :mod:`quasivel.sim.warmup` compiles them ahead of use.
"""

from __future__ import annotations

from ._kernel import (BATCH, BATCH_PLAIN, BOUND, NONFINITE, OK, RUN, RUN_PLAIN, SINGULAR, law_rt,  # noqa: F401
                      variant)

__all__ = ["RUN", "RUN_PLAIN", "BATCH", "BATCH_PLAIN", "law_rt", "variant", "OK", "NONFINITE", "SINGULAR", "BOUND"]
