"""Compiled signal blocks of the closed loop: the desired velocity and the current as tables, the sensors, the thrusters.

Each block's constants are a named structure (numba compiles the tuple away):

* ``RefArrays(offset, terms, times, values, pose, K_p)``: ``nu_d(t) = offset + sum_k A_k sin(omega_k t + phi_k)
  e_{axis_k} + pwl(t)`` (:class:`quasivel.sim.references.VelocityReference`); with a pose reference
  (:class:`quasivel.guidance.PoseReference`) ``pose`` holds ``[eta_d, eta_d_dot, eta_d_ddot]`` at each control
  tick and ``K_p`` the outer loop's gains, and nu_d is the outer loop's (:mod:`quasivel.guidance.kernel`);
  no rows: a velocity reference;
* ``Env(times, values)``: the NED current ``v_c(t)``, piecewise linear through ``values`` (m x 3) at ``times``
  (:func:`quasivel.model.environment.current_table`); no rows: still water;
* ``Sens(noise, delay)``: per control tick k the measurement offsets ``[eta (n), nu (n)]`` (bias plus noise,
  :func:`quasivel.model.sensors.noise_table`) and the measurement delay in steps;
* ``Act(T, f_min, f_max, weights, alpha, rate, method)``: the configuration matrix (n x k), the thrust bounds, the
  allocation weights, the lag factor ``alpha = exp(-dt / T_c)`` (0: no lag), the rate limit times dt (N per step,
  inf: none) and the allocation method (0: exact, 1: clipped pseudo-inverse); ``k = 0``: no thrusters, tau applied
  directly.

The NumPy forms they are tested against: :meth:`VelocityReference.evaluate_numpy`,
:mod:`quasivel.model.environment`, :mod:`quasivel.model.sensors`, :func:`quasivel.model.thrusters.thrust_step`
and :func:`quasivel.model.allocation.allocate`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from ..model import allocation_c
from ..model.allocation_kernel import allocate_pinv, allocate_qp
from ._kernel_metrics import block, inline

if allocation_c.ENABLED:  # built once per cache directory, loaded before any compiled entry that calls it
    allocation_c.library()

RefArrays = namedtuple("RefArrays", "offset terms times values pose K_p")
Env = namedtuple("Env", "times values")
Sens = namedtuple("Sens", "noise delay")
Act = namedtuple("Act", "T f_min f_max weights alpha rate method")

#: Steps per block of the tabulated reference and current.
BLOCK = 1024


# ----------------------------------------------------------------------------- reference
@block
def reference_row(t, offset, terms, times, values, out, row, n):
    """Write ``[nu_d(t), nu_d_dot(t)]`` into ``out[row, :2n]``."""
    for i in range(n):
        out[row, i] = offset[i]
        out[row, n + i] = 0.0
    for k in range(terms.shape[0]):
        axis = int(terms[k, 0])
        A, w, ph = terms[k, 1], terms[k, 2], terms[k, 3]
        arg = w * t + ph
        out[row, axis] += A * math.sin(arg)
        out[row, n + axis] += A * w * math.cos(arg)
    m = times.shape[0]
    if m > 0:
        if t <= times[0]:
            for i in range(n):
                out[row, i] += values[0, i]
        elif t >= times[m - 1]:
            for i in range(n):
                out[row, i] += values[m - 1, i]
        else:
            j = np.searchsorted(times, t, side="right") - 1
            h = times[j + 1] - times[j]
            a = (t - times[j]) / h
            for i in range(n):
                dv = values[j + 1, i] - values[j, i]
                out[row, i] += values[j, i] + a * dv
                out[row, n + i] += dv / h


@block
def current_row(t, times, values, out, row):
    """Write ``[v_c(t) (3), v_c_dot(t) (3)]`` (NED, piecewise linear, constant beyond the table) into ``out[row]``."""
    m = times.shape[0]
    if m == 1 or t <= times[0]:
        for i in range(3):
            out[row, i] = values[0, i]
            out[row, 3 + i] = 0.0
    elif t >= times[m - 1]:
        for i in range(3):
            out[row, i] = values[m - 1, i]
            out[row, 3 + i] = 0.0
    else:
        j = np.searchsorted(times, t, side="right") - 1
        h = times[j + 1] - times[j]
        a = (t - times[j]) / h
        for i in range(3):
            dv = values[j + 1, i] - values[j, i]
            out[row, i] = values[j, i] + a * dv
            out[row, 3 + i] = dv / h


@block
def fill_table(t0, dt, i0, i1, ref, T, n):
    """Tabulate the reference at ``t_i`` (rows 2(i - i0)) and ``t_i + dt/2`` (rows 2(i - i0) + 1)."""
    for i in range(i0, i1 + 1):
        t = t0 + i * dt
        reference_row(t, ref.offset, ref.terms, ref.times, ref.values, T, 2 * (i - i0), n)
        if i < i1:
            reference_row(t + 0.5 * dt, ref.offset, ref.terms, ref.times, ref.values, T, 2 * (i - i0) + 1, n)


@block
def fill_current(t0, dt, i0, i1, env, CT):
    """Tabulate the current like :func:`fill_table` (nothing without one)."""
    if env.times.shape[0] > 0:
        for i in range(i0, i1 + 1):
            t = t0 + i * dt
            current_row(t, env.times, env.values, CT, 2 * (i - i0))
            if i < i1:
                current_row(t + 0.5 * dt, env.times, env.values, CT, 2 * (i - i0) + 1)


# ----------------------------------------------------------------------------- thrusters
if allocation_c.ENABLED:
    _allocate_c = allocation_c.allocate_c

    @block
    def allocate_into(act, tau, f_cmd):
        """``f_cmd`` = the allocation of the generalized force ``tau`` to the thrusters (``act.method``).

        The C build of the allocation (:mod:`quasivel.model.allocation_c`); every array C-contiguous.
        """
        _allocate_c(act.T.shape[0], act.T.shape[1], act.T.ctypes, act.f_min.ctypes, act.f_max.ctypes,
                    act.weights.ctypes, act.method, tau.ctypes, f_cmd.ctypes)
else:
    @block
    def allocate_into(act, tau, f_cmd):
        """``f_cmd`` = the allocation of the generalized force ``tau`` to the thrusters (``act.method``).

        The numba form of the allocation (:mod:`quasivel.model.allocation_kernel`): no C compiler, or
        ``QUASIVEL_C_ALLOCATION=0``.
        """
        if act.method == 1:
            allocate_pinv(act.T, tau, act.f_min, act.f_max, act.weights, f_cmd)
        else:
            allocate_qp(act.T, tau, act.f_min, act.f_max, act.weights, f_cmd)


@inline
def thrust_update(act, f, f_cmd, tau, n):
    """One step of the thruster dynamics, then ``tau = T f`` (:func:`quasivel.model.thrusters.thrust_step`).

    ``f <- f_cmd + (f - f_cmd) alpha`` (the first-order lag over dt), its change limited to ``rate``
    (N per step), then clipped to ``[f_min, f_max]``.
    """
    k = f.shape[0]
    for j in range(k):
        target = f_cmd[j] + (f[j] - f_cmd[j]) * act.alpha[j]
        step = min(max(target - f[j], -act.rate[j]), act.rate[j])
        f[j] = min(max(f[j] + step, act.f_min[j]), act.f_max[j])
    for i in range(n):
        acc = 0.0
        for j in range(k):
            acc += act.T[i, j] * f[j]
        tau[i] = acc


# ----------------------------------------------------------------------------- sensors
@inline
def record(ring, x, i, m):
    """Store ``x[:m]`` (true eta and nu at the start of step i) in the delay line ``ring``."""
    r = i % ring.shape[0]
    for j in range(m):
        ring[r, j] = x[j]
