import os

os.environ.setdefault("MPLBACKEND", "Agg")
# Batches run on the scalar engine unless a test asks for the vectorized one (engine="soa"/"auto":
# tests/test_batch_soa.py, tests/test_batch.py). Each vectorized entry takes minutes to compile cold
# (LLVM's SLP vectorizer on W unrolled lanes); compiled in every test process that happens to run a
# batch, they were most of a cold `make test`. Subprocesses (sweep workers) inherit the setting.
os.environ.setdefault("QUASIVEL_BATCH_ENGINE", "scalar")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import quasivel as qv  # noqa: E402

BUILTIN_VEHICLES = qv.builtin_vehicles()


@pytest.fixture(scope="session", params=BUILTIN_VEHICLES)
def vehicle(request):
    return qv.load_vehicle(request.param)


def random_spd(rng, n, cond=1e3):
    """A random symmetric positive definite matrix with condition number about ``cond``."""
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    lam = np.logspace(0, np.log10(cond), n)
    rng.shuffle(lam)
    return (Q * lam) @ Q.T
