"""Bridges from quasivel's models to other control tools, one module per tool.

:mod:`quasivel.interop.control` builds python-control systems (:func:`to_iosystem`);
:mod:`quasivel.interop.lqr` designs LQR state feedback on the linearized plant and runs it
next to the GVC law. Each module imports its tool lazily, so ``import quasivel`` does not
load it.
"""
