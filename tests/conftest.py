import os

os.environ.setdefault("MPLBACKEND", "Agg")
# Batches run on the engine users get (``engine="auto"``: the vectorized kernel wherever it carries
# the scenario). `make test` compiles every entry first (`quasivel warmup`), so no test process
# pays for a vectorized entry's compile; tests that need one engine ask for it (engine="scalar").

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import quasivel as qv  # noqa: E402

BUILTIN_VEHICLES = qv.builtin_vehicles()


@pytest.fixture
def numba_single_run(monkeypatch):
    """Single runs on the numba entries (``QUASIVEL_RUN_ENGINE=numba``), for the tests that hold the scalar
    batch to the single run bit for bit: the same compiled computation. The default single run is the C
    one (``tests/test_run_c.py`` holds the two together)."""
    from quasivel.engine import run_c

    monkeypatch.setenv(run_c.ENGINE_ENV, "numba")


@pytest.fixture(scope="session", params=BUILTIN_VEHICLES)
def vehicle(request):
    return qv.load_vehicle(request.param)


def random_spd(rng, n, cond=1e3):
    """A random symmetric positive definite matrix with condition number about ``cond``."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = np.logspace(0, np.log10(cond), n)
    rng.shuffle(lam)
    return (Q * lam) @ Q.T
