"""The FMI 2.0 co-simulation wrapper in C around the generated plant and law.

The wrapper ``qv_fmu.c`` (next to this module, plain C) is one source for the three parts
(plant, controller, closed loop), selected by ``QV_PART`` of the header ``qv_fmu_config.h``
written here, which also holds the variable table (value references, causality, start values)
from the one Python description in :mod:`quasivel.codegen.fmu` that modelDescription.xml is
written from too.

The wrapper declares the FMI 2.0 types itself, from the standard (fmi2TypesPlatform.h,
fmi2FunctionTypes.h), so that the FMU builds with a C compiler alone; compiled with
``-DQV_FMI2_STANDARD_HEADERS`` it includes the standard's ``fmi2Functions.h`` instead, whose
prototypes then check every definition (tests/test_fmu.py does that with FMPy's copy).

Semantics (docs/fmu.md):

* plant: ``fmi2DoStep(t, h)`` does ``h / dt`` RK4 steps with the input tau held; a step that is
  not a whole multiple of dt is refused (fmi2Error, logged);
* controller: the output tau is the law at the current inputs and the current integral z_k
  (direct feedthrough, computed on a copy of the state); ``fmi2DoStep`` calls ``qv_law_step``
  once with the inputs of the step's start, which integrates ``z_{k+1} = z_k + h (nu_d - nu)``;
  the communication step must equal ``QV_PERIOD``;
* closed loop: per control period ``QV_PERIOD``, ``QV_HOLD`` RK4 steps with tau held, then the
  law at the new state and ``nu_d(t)``, as the package's simulator does; the communication step
  is a whole number of control periods.

With a pose reference (``QV_POSE``) the controller and the closed loop include the guidance of
:mod:`quasivel.codegen.c_guidance` (``qv_guidance.h``) in place of the closed loop's
``qv_reference.h``: ``qv_guidance_step`` at each control tick (the outer loop at the measurement,
then the reference model to the next tick) gives the law its nu_d and nu_d_dot; the controller's
reads run it on a copy of its state, as the law's; ``QV_VR_ETA_D`` holds the desired pose.

The controller and the closed loop compile the law with ``tunable=True``
(:mod:`quasivel.codegen.c_gains`): its gains are parameters (``QV_NGAINS`` of them from
``QV_VR_GAIN``); those set away from their start values before ``fmi2ExitInitializationMode``
are applied with ``qv_law_set_gain``.

A real vehicle's features are configured by ``QV_NTHR`` (thrusters: the plant applies
``qv_thrust_update`` of ``qv_thrusters.h`` to its inputs or the law's ``qv_law_thrust`` each RK4
step; ``QV_VR_F``, ``QV_VR_THRUST``) and ``QV_SENSORS`` (``qv_sensors.h``: a delay line of the state
and the noise table; the plant's ``eta_m``, ``nu_m`` at ``QV_VR_ETA_M``, the closed loop's law input);
a current is inside the plant (``qv_plant_step_at`` with the step's times).

Checks, the scenario loader's (:mod:`quasivel.codegen.checks`, written into the header as
``QV_RULE_*`` and ``QV_DISS_*``): ``fmi2SetReal`` refuses a parameter value its rule refuses
(fmi2Error, one logged line naming the variable, the value and the rule; nothing written, the
instance stays usable); ``fmi2ExitInitializationMode`` checks Theorem 1's dissipation on the
whole ``k_D`` vector and the initial pitch; ``fmi2SetupExperiment`` and ``fmi2DoStep`` refuse
non-finite times and steps.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["PARTS", "fmi2_config", "fmi2_wrapper"]

#: The parts and their ``QV_PART`` numbers.
PARTS = {"plant": 1, "controller": 2, "closed-loop": 3}


def fmi2_wrapper() -> str:
    """The C source ``qv_fmu.c`` of the wrapper (the same for every part and scenario)."""
    return Path(__file__).with_name("qv_fmu.c").read_text()


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def fmi2_config(part: str, n: int, guid: str, variables, defines: dict[str, str], rules=None,
                dissipation=None) -> str:
    """The header ``qv_fmu_config.h`` that configures ``qv_fmu.c`` for one part of one scenario.

    Parameters
    ----------
    part : {"plant", "controller", "closed-loop"}
    n : int
        Degrees of freedom.
    guid : str
        The FMU's GUID (``fmi2Instantiate`` refuses another).
    variables : sequence of FmuVariable
        In value-reference order 0, 1, ...: ``name``, ``causality``, ``start``.
    defines : dict
        Extra ``#define NAME VALUE`` lines (the value references of the blocks, the unit step).
    rules : sequence of Rule or None, optional
        One per variable (:mod:`quasivel.codegen.checks`): what ``fmi2SetReal`` accepts for it;
        None (and by default for all): no rule.
    dissipation : DissipationRule, optional
        Checked on the ``k_D_*`` parameters (``QV_VR_K_D``) at ``fmi2ExitInitializationMode``.
    """
    from .c_literals import c_double

    rules = list(rules) if rules is not None else [None] * len(variables)
    kinds = {"output": "QV_OUTPUT", "input": "QV_INPUT", "parameter": "QV_PARAMETER"}
    starts = ", ".join(c_double(v.start if v.start is not None else 0.0) for v in variables)
    causality = ", ".join(kinds[v.causality] for v in variables)
    names = ", ".join(f'"{v.name}"' for v in variables)
    lines = [f"/* qv_fmu_config.h: the {part} FMU's configuration of qv_fmu.c, generated by `quasivel fmu` */",
             "#ifndef QV_FMU_CONFIG_H", "#define QV_FMU_CONFIG_H", "",
             f"#define QV_PART {PARTS[part]}  /* {part} */", f"#define QV_FMU_N {n}  /* degrees of freedom */",
             f'#define QV_GUID "{guid}"', f"#define QV_NVR {len(variables)}  /* Real variables */",
             *(f"#define {k} {v}" for k, v in defines.items()), "",
             "/* the variables by value reference: start values (0 for outputs), causality, names */",
             f"#define QV_START_VALUES {starts}", f"#define QV_CAUSALITIES {causality}", f"#define QV_NAMES {names}",
             "",
             "/* the rules fmi2SetReal applies, by value reference (quasivel.codegen.checks, the scenario loader's):",
             " * where QV_RULED is 1, a value is accepted when finite, > (QV_RULE_STRICT 1) or >= QV_RULE_LOWER and",
             " * <= QV_RULE_UPPER; else refused with the reason QV_RULE_BELOW or QV_RULE_ABOVE */",
             f"#define QV_RULED {', '.join('0' if r is None else '1' for r in rules)}",
             f"#define QV_RULE_LOWER {', '.join('0.0' if r is None else c_double(r.lower) for r in rules)}",
             f"#define QV_RULE_STRICT {', '.join('0' if r is None or not r.strict else '1' for r in rules)}",
             f"#define QV_RULE_UPPER {', '.join('0.0' if r is None else c_double(r.upper) for r in rules)}",
             f"#define QV_RULE_BELOW {', '.join(_c_string('' if r is None else r.below) for r in rules)}",
             f"#define QV_RULE_ABOVE {', '.join(_c_string('' if r is None else r.above) for r in rules)}",
             ""]
    if dissipation is None:
        lines += ["#define QV_DISSIPATION 0  /* no condition on several parameters */"]
    else:
        S = dissipation.S
        lines += ["/* Theorem 1's dissipation on the reference's range, checked on k_D_* at fmi2ExitInitializationMode",
                  " * (quasivel.codegen.checks.DissipationRule): accepted when QV_DISS_MARGIN0 + min(k_D) > 0, else",
                  " * with QV_DISS_S (the loader's grid is one point) when QV_DISS_S + diag(k_D) is positive definite,",
                  " * else when QV_DISS_MARGIN + min(k_D - the start values) > 0 */",
                  "#define QV_DISSIPATION 1",
                  f"#define QV_DISS_MARGIN0 {c_double(dissipation.margin0)}  /* without k_D */",
                  f"#define QV_DISS_MARGIN {c_double(dissipation.margin)}  /* with the scenario's k_D */",
                  f"#define QV_DISS_ONE_POINT {0 if S is None else 1}",
                  f"#define QV_DISS_S {', '.join(c_double(x) for x in (S if S is not None else [0.0]))}"
                  "  /* sym(Upsilon^T D(nu) Upsilon) at the point, row-major */",
                  f"#define QV_DISS_WHY {_c_string(dissipation.why)}"]
    lines += ["", "#endif /* QV_FMU_CONFIG_H */", ""]
    return "\n".join(lines)
