"""quasivel.engine: the compiled closed loop (numba) and its data contract.

It sits below :mod:`quasivel.control` and :mod:`quasivel.sim`: the laws pack their parameters
into the arrays :mod:`quasivel.engine.layout` describes, and the simulations call the entries
of :mod:`quasivel.engine.entries` with the structures :mod:`quasivel.engine.structures` builds.
It imports only :mod:`quasivel.model`, :mod:`quasivel.guidance` (the outer loop's compiled row)
and :mod:`quasivel.errors`.
"""
