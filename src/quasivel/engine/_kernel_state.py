"""The closed loop's memory besides x, and the scratch of one thread, as named structures.

:data:`Loop` is explicit closed-loop state of one run (the law's output and its own state, the
thrusters' actual and commanded thrust, the sensors' delay line); :data:`Work` is scratch,
reused by every run a thread advances.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ._kernel_metrics import block

#: Scratch of one thread: RK4 slopes and stage state, the model's and the law's work vectors.
Work = namedtuple("Work", "K xs a rhs w e R nuc nucd vr tmp y yt lnuc")
#: Memory of one closed loop besides x: the law's output, its state, the thrusters, the sensors' delay line,
#: the outer loop's ``[nu_d, nu_d_dot]`` held over the control period (a pose reference).
Loop = namedtuple("Loop", "tau_cmd tau L cs f f_cmd tau_app ring nud")


@block
def new_work(n, ne):
    m = ne + 2 * n
    return Work(np.empty(4 * m), np.empty(m), np.empty(n), np.empty(n), np.empty(3 * n), np.empty(n), np.zeros(9),
                np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.zeros(3 * n), np.zeros(3 * n), np.zeros(n))
