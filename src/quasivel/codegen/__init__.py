"""Code generation: the control law of a scenario as plain C for an embedded control loop.

:func:`c_law` / :func:`write_c_law` (module :mod:`quasivel.codegen.c_law`) and the
``quasivel codegen`` command (:mod:`quasivel.codegen.cli`). See docs/codegen.md.
"""

from .c_law import CLaw, c_law, control_period, write_c_law

__all__ = ["CLaw", "c_law", "control_period", "write_c_law"]
