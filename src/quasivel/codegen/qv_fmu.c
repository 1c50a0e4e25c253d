/* qv_fmu.c: the FMI 2.0 co-simulation wrapper of `quasivel fmu` (quasivel.codegen.c_fmi2), one source for
 * the three parts: the plant, the controller and the closed loop, selected by QV_PART of the generated
 * qv_fmu_config.h, which also holds the variable table (value references, causality, start values).
 * C99, libm only. Build (linux64): cc -std=c99 -O2 -shared -fPIC -fvisibility=hidden qv_*.c -lm
 *
 * Semantics (docs/fmu.md): the plant's fmi2DoStep(t, h) does h / dt RK4 steps with tau held; the
 * controller's output tau is the law at the current inputs and z_k (direct feedthrough, computed on a
 * copy of the law's state) and its fmi2DoStep calls qv_law_step once (z_{k+1} = z_k + QV_PERIOD
 * (nu_d - nu)), h = QV_PERIOD; the closed loop does, per control period, QV_HOLD RK4 steps with tau
 * held, then the law at the new state and nu_d(t), as the package's simulator does. With a pose reference
 * (QV_POSE) nu_d and nu_d_dot are the guidance's (qv_guidance.h, the generated guidance of `quasivel codegen`:
 * the outer loop (G1)-(G2) at the measurement, then the reference model to the next tick), ticked at each
 * control tick before the law, in the controller at its inputs eta, nu. The law's gains are
 * parameters (QV_NGAINS of them from QV_VR_GAIN, block after block of QV_FMU_N): those set away from
 * their start values before fmi2ExitInitializationMode are applied by qv_law_set_gain.
 *
 * Checks (quasivel.codegen.checks, the scenario loader's rules): fmi2SetReal refuses a parameter value
 * its rule refuses (QV_RULE_*: a gain finite, > 0 or >= 0, <= 1e12; eta0 and nu0 finite and within the
 * loader's limits) with fmi2Error and one logged line naming the variable, the value and the rule; the
 * old value stays and the instance stays usable. fmi2ExitInitializationMode checks what depends on
 * several values: Theorem 1's dissipation on k_D (QV_DISSIPATION) and the initial pitch.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define QV_PART_PLANT 1
#define QV_PART_CONTROLLER 2
#define QV_PART_CLOSED 3

#include "qv_fmu_config.h"

#define QV_HAS_PLANT (QV_PART != QV_PART_CONTROLLER)
#define QV_HAS_LAW (QV_PART != QV_PART_PLANT)

#if QV_HAS_PLANT
#include "qv_plant.h"
#endif
#if QV_HAS_LAW
#include "qv_law.h"
#endif
#define QV_HAS_GUIDANCE (QV_HAS_LAW && QV_POSE)

#if QV_HAS_GUIDANCE
#include "qv_guidance.h"
#elif QV_PART == QV_PART_CLOSED
#include "qv_reference.h"
#endif
#if QV_HAS_PLANT && QV_NTHR > 0
#include "qv_thrusters.h"
#endif
#if QV_SENSORS
#include "qv_sensors.h"
#endif

#if QV_HAS_PLANT
#if QV_NTHR > 0
#define QV_VR_IN QV_VR_F   /* what the plant applies: the thrust commands f_cmd, through the thrusters */
#define QV_NIN QV_NTHR
#else
#define QV_VR_IN QV_VR_TAU /* what the plant applies: tau */
#define QV_NIN QV_FMU_N
#endif
#endif

#ifdef QV_FMI2_STANDARD_HEADERS
#include "fmi2Functions.h"
#else
/* The FMI 2.0 types, as fmi2TypesPlatform.h and fmi2FunctionTypes.h of the standard define them */
#define fmi2TypesPlatform "default"
#define fmi2Version "2.0"
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
#define fmi2True 1
#define fmi2False 0
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void *(*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void *);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);
typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackAllocateMemory allocateMemory;
    fmi2CallbackFreeMemory freeMemory;
    fmi2StepFinished stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#if defined(__GNUC__)
#define FMI2_Export __attribute__((visibility("default")))
#else
#define FMI2_Export
#endif
#endif

#define QV_OUTPUT 0
#define QV_INPUT 1
#define QV_PARAMETER 2

/* the variables by value reference: start values (0 for outputs), causality, names */
static const double qv_start[QV_NVR] = { QV_START_VALUES };
static const int qv_causality[QV_NVR] = { QV_CAUSALITIES };
static const char *const qv_names[QV_NVR] = {
    QV_NAMES
};

/* the rules of fmi2SetReal, by value reference (qv_fmu_config.h) */
static const int qv_ruled[QV_NVR] = { QV_RULED };
static const double qv_rule_lower[QV_NVR] = { QV_RULE_LOWER };
static const int qv_rule_strict[QV_NVR] = { QV_RULE_STRICT };
static const double qv_rule_upper[QV_NVR] = { QV_RULE_UPPER };
static const char *const qv_rule_below[QV_NVR] = { QV_RULE_BELOW };
static const char *const qv_rule_above[QV_NVR] = { QV_RULE_ABOVE };

enum { QV_INSTANTIATED, QV_INITIALIZATION, QV_STEPPING, QV_TERMINATED, QV_ERROR };

/* everything fmi2GetFMUstate saves */
typedef struct {
    double r[QV_NVR];          /* the Real variables, by value reference */
#if QV_HAS_PLANT
    double x[QVP_NX];          /* plant state [eta, nu] (with a quaternion [p, q, nu]) */
#if QV_NTHR > 0
    double f[QV_NTHR];         /* the thrusters' state: the thrust delivered over the last RK4 step (N) */
#endif
#endif
#if QV_SENSORS
    double x0[QVP_NX];         /* the initial state: what the delayed sensors see before t = 0 */
    double ring[QVS_DELAY + 1][QVP_NX]; /* the state at the start of the last QVS_DELAY + 1 RK4 steps */
#endif
#if QV_HAS_LAW
    double law[QV_LAW_DOUBLES]; /* the law's state (z and a PID's memory), a qv_law */
    double nu_d_dot[QV_FMU_N]; /* closed loop: the reference's derivative at the current time */
#endif
#if QV_HAS_GUIDANCE
    double guidance[QV_GUIDANCE_DOUBLES]; /* the guidance's state (reference model, its start), a qv_guidance */
#endif
    double start_time;         /* s */
    double time;               /* s: start_time + count * QV_UNIT */
    long long count;           /* RK4 steps (plant, closed loop) or control periods (controller) */
    int mode;
    int fresh;                 /* controller: tau is up to date with the inputs */
} qv_state;

typedef struct {
    qv_state s;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
} qv_fmu;

static void qv_log(const qv_fmu *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    if (c == NULL || c->cb.logger == NULL)
        return;
    if (status == fmi2OK && !c->logging)
        return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, msg);
}

/* log an error (always, whatever the debug logging), formatted here: the importer gets the message alone */
static void qv_log_error(const qv_fmu *c, const char *fmt, va_list ap)
{
    char msg[1024];
    vsnprintf(msg, sizeof msg, fmt, ap);
    if (c->cb.logger != NULL)
        c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", msg);
}

#if defined(__GNUC__)
static fmi2Status qv_fail(qv_fmu *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static fmi2Status qv_refuse(const qv_fmu *c, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
#endif
/* log an error and put the instance in the error state */
static fmi2Status qv_fail(qv_fmu *c, const char *fmt, ...)
{
    va_list ap;
    if (c == NULL)
        return fmi2Error;
    va_start(ap, fmt);
    qv_log_error(c, fmt, ap);
    va_end(ap);
    c->s.mode = QV_ERROR;
    return fmi2Error;
}

/* log an error and refuse the call, which changed nothing: the instance stays usable */
static fmi2Status qv_refuse(const qv_fmu *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    qv_log_error(c, fmt, ap);
    va_end(ap);
    return fmi2Error;
}

/* x as the messages print it: the shortest of %.15g, %.16g, %.17g that reads back (quasivel.codegen.checks.format_value) */
static const char *qv_format(double x, char buf[32])
{
    int digits;
    if (isnan(x))
        return "nan";
    if (isinf(x))
        return x > 0 ? "inf" : "-inf";
    for (digits = 15; digits < 17; ++digits) {
        snprintf(buf, 32, "%.*g", digits, x);
        if (strtod(buf, NULL) == x)
            return buf;
    }
    snprintf(buf, 32, "%.17g", x);
    return buf;
}

/* why the rule of variable vr refuses value v, or NULL: it accepts v (or vr has no rule) */
static const char *qv_refusal(fmi2ValueReference vr, double v)
{
    if (!qv_ruled[vr])
        return NULL;
    if (isfinite(v) && (qv_rule_strict[vr] ? v > qv_rule_lower[vr] : v >= qv_rule_lower[vr]) && v <= qv_rule_upper[vr])
        return NULL;
    return isfinite(v) && v > qv_rule_upper[vr] ? qv_rule_above[vr] : qv_rule_below[vr];
}

static void *qv_alloc(const qv_fmu *c, size_t size)
{
    if (c->cb.allocateMemory != NULL)
        return c->cb.allocateMemory(1, size);
    return calloc(1, size);
}

static void qv_free(const qv_fmu *c, void *p)
{
    if (p == NULL)
        return;
    if (c->cb.freeMemory != NULL)
        c->cb.freeMemory(p);
    else
        free(p);
}

/* the first non-finite entry of block v (value references vr0 .. vr0 + count - 1), or -1 */
static int qv_nonfinite(const double *v, int count)
{
    int i;
    for (i = 0; i < count; ++i)
        if (!isfinite(v[i]))
            return i;
    return -1;
}

static void qv_reset_state(qv_fmu *c)
{
    memset(&c->s, 0, sizeof c->s);
    memcpy(c->s.r, qv_start, sizeof qv_start);
#if QV_HAS_LAW
    qv_law_init((qv_law *)c->s.law);
#endif
#if QV_HAS_GUIDANCE
    qv_guidance_init((qv_guidance *)c->s.guidance);
#endif
    c->s.mode = QV_INSTANTIATED;
}

#if QV_HAS_LAW
static const char *const qv_law_inputs[] = { "", "eta", "nu", "nu_d", "nu_d_dot", "result" };

/* tau = the law at (eta, nu, nu_d, nu_d_dot) on law (committed or a copy) */
static fmi2Status qv_law_at(qv_fmu *c, double *law, const double *eta, const double *nu, const double *nu_d,
                            const double *nu_d_dot)
{
    const int code = qv_law_step((qv_law *)law, eta, nu, nu_d, nu_d_dot, c->s.r + QV_VR_TAU);
    if (code == QV_ERR_RESULT)
        return qv_fail(c, "the control law gave a non-finite force or integral at t = %.17g s", c->s.time);
    if (code != QV_OK) {
        const double *in[] = { eta, eta, nu, nu_d, nu_d_dot };
        return qv_fail(c, "input %s_%d is not finite at t = %.17g s", qv_law_inputs[code],
                       qv_nonfinite(in[code], QV_FMU_N) + 1, c->s.time);
    }
#if QV_NTHR > 0
    qv_law_thrust((const qv_law *)law, c->s.r + QV_VR_F);  /* the allocation of that tau: f_cmd */
#endif
    return fmi2OK;
}

/* the gain parameters that differ from their start values, applied to a law's state */
static fmi2Status qv_apply_gains(qv_fmu *c, double *law)
{
#if QV_NGAINS > 0
    int j;
    for (j = 0; j < QV_NGAINS; ++j) {
        const double v = c->s.r[QV_VR_GAIN + j];
        if (v != qv_start[QV_VR_GAIN + j] && qv_law_set_gain((qv_law *)law, j / QV_FMU_N, j % QV_FMU_N, v) != 0)
            return qv_fail(c, "parameter %s = %.17g is refused by qv_law_set_gain", qv_names[QV_VR_GAIN + j], v);
    }
#else
    (void)c;
    (void)law;
#endif
    return fmi2OK;
}

#if QV_DISSIPATION
#if QV_DISS_ONE_POINT
static const double qv_diss_S[QV_FMU_N * QV_FMU_N] = { QV_DISS_S };

/* whether qv_diss_S + diag(k) is positive definite: its Cholesky factorization (checks.positive_definite) */
static int qv_diss_positive_definite(const double *k)
{
    double a[QV_FMU_N * QV_FMU_N];
    int i, j, p;
    memcpy(a, qv_diss_S, sizeof a);
    for (i = 0; i < QV_FMU_N; ++i)
        a[i * QV_FMU_N + i] += k[i];
    for (j = 0; j < QV_FMU_N; ++j) {
        double d = a[j * QV_FMU_N + j];
        for (p = 0; p < j; ++p)
            d -= a[j * QV_FMU_N + p] * a[j * QV_FMU_N + p];
        if (!(d > 0.0))
            return 0;
        d = sqrt(d);
        a[j * QV_FMU_N + j] = d;
        for (i = j + 1; i < QV_FMU_N; ++i) {
            double t = a[i * QV_FMU_N + j];
            for (p = 0; p < j; ++p)
                t -= a[i * QV_FMU_N + p] * a[j * QV_FMU_N + p];
            a[i * QV_FMU_N + j] = t / d;
        }
    }
    return 1;
}
#endif

/* Theorem 1's dissipation on the reference's range, on the whole k_D vector (quasivel.codegen.checks.DissipationRule) */
static fmi2Status qv_check_dissipation(qv_fmu *c)
{
    char text[QV_FMU_N * 26 + 4], buf[32];
    const double *k = c->s.r + QV_VR_K_D;
    double low = HUGE_VAL;
    size_t used = 0;
    int i;
    for (i = 0; i < QV_FMU_N; ++i)
        low = k[i] < low ? k[i] : low;
    if (QV_DISS_MARGIN0 + low > 0.0)
        return fmi2OK;
#if QV_DISS_ONE_POINT
    if (qv_diss_positive_definite(k))
        return fmi2OK;
#else
    {
        double low_change = HUGE_VAL;
        for (i = 0; i < QV_FMU_N; ++i)
            low_change = k[i] - qv_start[QV_VR_K_D + i] < low_change ? k[i] - qv_start[QV_VR_K_D + i] : low_change;
        if (QV_DISS_MARGIN + low_change > 0.0)
            return fmi2OK;
    }
#endif
    text[0] = '\0';
    for (i = 0; i < QV_FMU_N && used < sizeof text; ++i)
        used += (size_t)snprintf(text + used, sizeof text - used, "%s%s", i ? ", " : "", qv_format(k[i], buf));
    return qv_fail(c, "k_D = (%s): %s", text, QV_DISS_WHY);
}
#endif

/* before initialization is done, the law's outputs use the gain parameters as set so far */
static fmi2Status qv_gains_if_initializing(qv_fmu *c, double *law)
{
    if (c->s.mode != QV_INSTANTIATED && c->s.mode != QV_INITIALIZATION)
        return fmi2OK;
    return qv_apply_gains(c, law);
}
#endif

#if QV_HAS_GUIDANCE || QV_PART == QV_PART_CLOSED
/* nu_d and nu_d_dot of tick time t for the law: with a pose reference the guidance's at the measurement
 * (eta, nu), which advances guidance (the committed state or a copy) to the next tick and puts eta_d in
 * the outputs; else the reference nu_d(t) */
static fmi2Status qv_desired(qv_fmu *c, double *guidance, double t, const double *eta, const double *nu,
                             double *nu_d, double *nu_d_dot)
{
#if QV_HAS_GUIDANCE
    const int code = qv_guidance_step((qv_guidance *)guidance, t, eta, nu, nu_d, nu_d_dot);
    if (code == QV_G_ERR_ETA || code == QV_G_ERR_NU)
        return qv_fail(c, "input %s_%d is not finite at t = %.17g s", code == QV_G_ERR_ETA ? "eta" : "nu",
                       qv_nonfinite(code == QV_G_ERR_ETA ? eta : nu, QV_FMU_N) + 1, t);
    if (code == QV_G_ERR_SINGULAR)
        return qv_fail(c, "the guidance's outer loop: the pitch theta = %.17g rad is at the Euler-angle "
                       "singularity of J(eta) at t = %.17g s", eta[QV_FMU_N == 6 ? 4 : 2], t);
    if (code == QV_G_ERR_T)
        return qv_fail(c, "the guidance's time t = %.17g s is not finite", t);
    if (code != QV_G_OK)
        return qv_fail(c, "the guidance gave a non-finite desired velocity at t = %.17g s", t);
    qv_guidance_desired_pose((const qv_guidance *)guidance, c->s.r + QV_VR_ETA_D);
#else
    (void)c;
    (void)guidance;
    (void)eta;
    (void)nu;
    qv_reference(t, nu_d, nu_d_dot);
#endif
    return fmi2OK;
}
#endif

#if QV_PART == QV_PART_CONTROLLER
/* tau at the current inputs and z_k, on a copy of the law's state: fmi2GetReal may be called any number of times */
#if QV_HAS_GUIDANCE
/* the law's inputs nu_d, nu_d_dot (outputs here): the guidance at the inputs eta, nu, at the time of tick
 * count as the kernel takes it (t_0 + i dt, i = count QV_G_HOLD), on guidance (committed or a copy) */
static fmi2Status qv_controller_desired(qv_fmu *c, double *guidance)
{
    const double t = c->s.start_time + (double)(c->s.count * QV_G_HOLD) * QV_G_DT;
    return qv_desired(c, guidance, t, c->s.r + QV_VR_ETA, c->s.r + QV_VR_NU, c->s.r + QV_VR_NU_D,
                      c->s.r + QV_VR_NU_D_DOT);
}
#endif

static fmi2Status qv_refresh(qv_fmu *c)
{
    double copy[QV_LAW_DOUBLES];
    fmi2Status st;
    if (c->s.fresh)
        return fmi2OK;
    memcpy(copy, c->s.law, sizeof copy);
    st = qv_gains_if_initializing(c, copy);
    if (st != fmi2OK)
        return st;
#if QV_HAS_GUIDANCE
    {
        double guidance[QV_GUIDANCE_DOUBLES];
        memcpy(guidance, c->s.guidance, sizeof guidance);
        st = qv_controller_desired(c, guidance);
        if (st != fmi2OK)
            return st;
    }
#endif
    st = qv_law_at(c, copy, c->s.r + QV_VR_ETA, c->s.r + QV_VR_NU, c->s.r + QV_VR_NU_D, c->s.r + QV_VR_NU_D_DOT);
    c->s.fresh = st == fmi2OK;
    return st;
}
#else
#if QV_SENSORS
/* the sensors' delay line: [eta, nu] at the start of RK4 step count (the kernel's record) */
static void qv_record(qv_fmu *c)
{
    memcpy(c->s.ring[c->s.count % (QVS_DELAY + 1)], c->s.x, sizeof c->s.ring[0]);
}

/* y = [eta, nu](t - delay) + the offsets of this control tick (the kernel's measure, Euler angles; with a
 * quaternion the angle offsets are a rotation) */
static fmi2Status qv_measure(qv_fmu *c, double y[2 * QV_FMU_N])
{
    const long long i = c->s.count;
    const double *row = qv_sensor_row(i / QV_HOLD), *src;
    if (row == NULL)
        return qv_fail(c, "the sensors' noise table of this FMU ends at t = %.17g s (the scenario's t_final): "
                       "build it from the scenario with a longer t_final to go on", c->s.start_time +
                       (double)((long long)(QVS_TICKS - 1) * QV_HOLD) * QVP_DT);
    if (i == 0)
        memcpy(c->s.x0, c->s.x, sizeof c->s.x0);
    qv_record(c);
    src = i >= QVS_DELAY ? c->s.ring[(i - QVS_DELAY) % (QVS_DELAY + 1)] : c->s.x0;
    qv_plant_measure(src, row, y);
    return fmi2OK;
}
#endif

static void qv_outputs_from_state(qv_fmu *c)
{
    double y[2 * QV_FMU_N];
    qv_plant_view(c->s.x, y);  /* eta with Euler angles, nu */
    memcpy(c->s.r + QV_VR_ETA, y, QV_FMU_N * sizeof(double));
    memcpy(c->s.r + QV_VR_NU, y + QV_FMU_N, QV_FMU_N * sizeof(double));
}

#if QV_PART == QV_PART_PLANT && QV_SENSORS
/* the plant's measured outputs eta_m, nu_m (contiguous): the sensors at a control tick, held in between */
static fmi2Status qv_measured_outputs(qv_fmu *c)
{
    if (c->s.count % QV_HOLD != 0)
        return fmi2OK;
    return qv_measure(c, c->s.r + QV_VR_ETA_M);
}
#endif

static fmi2Status qv_check_initial(qv_fmu *c)
{
    int i = qv_nonfinite(c->s.r + QV_VR_ETA0, QV_FMU_N), k = qv_nonfinite(c->s.r + QV_VR_NU0, QV_FMU_N);
    if (i >= 0 || k >= 0) {
        const int vr = i >= 0 ? QV_VR_ETA0 + i : QV_VR_NU0 + k;
        return qv_fail(c, "parameter %s is not finite (%.17g)", qv_names[vr], c->s.r[vr]);
    }
#if !QVP_QUATERNION  /* a unit quaternion has no singularity */
    if (QV_FMU_N == 6 && fabs(cos(c->s.r[QV_VR_ETA0 + 4])) < QVP_COS_MIN)
        return qv_fail(c, "parameter %s: initial pitch theta = %.17g rad is at the Euler-angle singularity "
                       "(|cos theta| < %g)", qv_names[QV_VR_ETA0 + 4], c->s.r[QV_VR_ETA0 + 4], QVP_COS_MIN);
#endif
    return fmi2OK;
}

#if QV_PART == QV_PART_CLOSED
/* nu_d and tau at the current RK4 step: the law committed (commit = 1) or on a copy; with sensors the law
 * sees their measurement of the state */
static fmi2Status qv_sample(qv_fmu *c, int commit)
{
    double copy[QV_LAW_DOUBLES];
    double *law = c->s.law;
#if QV_HAS_GUIDANCE
    double guidance_copy[QV_GUIDANCE_DOUBLES];
    double *guidance = c->s.guidance;
#else
    double *guidance = NULL;
#endif
    double y[2 * QV_FMU_N];
    fmi2Status st;
#if QV_SENSORS
    if (qv_measure(c, y) != fmi2OK)
        return fmi2Error;
#else
    qv_plant_view(c->s.x, y);
#endif
    if (!commit) {
        memcpy(copy, c->s.law, sizeof copy);
        law = copy;
        st = qv_gains_if_initializing(c, copy);
        if (st != fmi2OK)
            return st;
#if QV_HAS_GUIDANCE
        memcpy(guidance_copy, c->s.guidance, sizeof guidance_copy);
        guidance = guidance_copy;
#endif
    }
    st = qv_desired(c, guidance, c->s.start_time + (double)c->s.count * QVP_DT, y, y + QV_FMU_N,
                    c->s.r + QV_VR_NU_D, c->s.nu_d_dot);
    if (st != fmi2OK)
        return st;
    return qv_law_at(c, law, y, y + QV_FMU_N, c->s.r + QV_VR_NU_D, c->s.nu_d_dot);
}
#endif

/* before initialization is done the outputs follow the parameters */
static fmi2Status qv_refresh(qv_fmu *c)
{
    if (c->s.mode != QV_INSTANTIATED && c->s.mode != QV_INITIALIZATION)
        return fmi2OK;
    qv_plant_state(c->s.r + QV_VR_ETA0, c->s.r + QV_VR_NU0, c->s.x);
    qv_outputs_from_state(c);
#if QV_PART == QV_PART_CLOSED
    return qv_sample(c, 0);
#elif QV_SENSORS
    return qv_measured_outputs(c);
#else
    return fmi2OK;
#endif
}

/* one RK4 step of the plant from step count: with thrusters, first their update from the commands (the
 * kernel's thrust_update, then tau = T f), then x(t + dt) with that tau held; in (QV_NIN values) is what the
 * plant applies: tau, or the thrust commands f_cmd */
static fmi2Status qv_advance(qv_fmu *c, const double *in)
{
    const double t = c->s.start_time + (double)c->s.count * QVP_DT;
    const double t_next = c->s.start_time + (double)(c->s.count + 1) * QVP_DT;
    int code;
#if QV_NTHR > 0
    double tau[QV_FMU_N];
    qv_thrust_update(c->s.f, in, tau);
    memcpy(c->s.r + QV_VR_THRUST, c->s.f, sizeof c->s.f);
#else
    const double *tau = in;
#endif
#if QV_SENSORS
    qv_record(c);
#endif
    code = qv_plant_step_at(c->s.x, tau, t, t_next);
    if (code == QVP_ERR_SINGULAR)
        return qv_fail(c, "the pitch theta reached the Euler-angle singularity (|cos theta| < %g) in the RK4 step "
                       "from t = %.17g s", QVP_COS_MIN, t);
    if (code != QVP_OK)
        return qv_fail(c, "the state became non-finite (diverged) in the RK4 step from t = %.17g s", t);
    c->s.count += 1;
    return fmi2OK;
}
#endif

/* ------------------------------------------------------------------ FMI 2.0 common functions */
FMI2_Export const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

FMI2_Export const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                           const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    if (c == NULL)
        return fmi2Error;
    ((qv_fmu *)c)->logging = loggingOn != fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                          fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    qv_fmu probe, *c;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&probe, 0, sizeof probe);
    if (functions != NULL)
        probe.cb = *functions;
    snprintf(probe.name, sizeof probe.name, "%s", instanceName != NULL ? instanceName : "?");
    if (fmuType != fmi2CoSimulation) {
        qv_log(&probe, fmi2Error, "logStatusError", "this FMU is for co-simulation only (fmuType = %d)", (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, QV_GUID) != 0) {
        qv_log(&probe, fmi2Error, "logStatusError", "GUID %s does not match this FMU's %s",
               fmuGUID != NULL ? fmuGUID : "(null)", QV_GUID);
        return NULL;
    }
    c = (qv_fmu *)qv_alloc(&probe, sizeof *c);
    if (c == NULL)
        return NULL;
    memset(c, 0, sizeof *c);
    c->cb = probe.cb;
    memcpy(c->name, probe.name, sizeof c->name);
    c->logging = loggingOn != fmi2False;
    qv_reset_state(c);
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c)
{
    if (c != NULL) {
        qv_fmu *f = (qv_fmu *)c;
        fmi2CallbackFunctions cb = f->cb;
        if (cb.freeMemory != NULL)
            cb.freeMemory(f);
        else
            free(f);
    }
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                           fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    qv_fmu *f = (qv_fmu *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (f == NULL)
        return fmi2Error;
    if (f->s.mode != QV_INSTANTIATED)
        return qv_fail(f, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
    if (!isfinite(startTime))
        return qv_fail(f, "startTime must be finite, got %.17g", startTime);
    if (stopTimeDefined && !(isfinite(stopTime) && stopTime >= startTime))
        return qv_fail(f, "stopTime must be finite and >= startTime = %.17g s, got %.17g", startTime, stopTime);
    f->s.start_time = startTime;
    f->s.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL)
        return fmi2Error;
    if (f->s.mode != QV_INSTANTIATED)
        return qv_fail(f, "fmi2EnterInitializationMode is allowed only after fmi2Instantiate");
    f->s.mode = QV_INITIALIZATION;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    qv_fmu *f = (qv_fmu *)c;
    fmi2Status st = fmi2OK;
    if (f == NULL)
        return fmi2Error;
    if (f->s.mode != QV_INITIALIZATION)
        return qv_fail(f, "fmi2ExitInitializationMode is allowed only in initialization mode");
    f->s.time = f->s.start_time;
    f->s.count = 0;
#if QV_HAS_LAW
    qv_law_init((qv_law *)f->s.law);
#if QV_HAS_GUIDANCE
    qv_guidance_init((qv_guidance *)f->s.guidance);  /* started by the first tick, at the first measurement */
#endif
    f->s.fresh = 0;
    st = qv_apply_gains(f, f->s.law);
    if (st != fmi2OK)
        return st;
#if QV_DISSIPATION
    st = qv_check_dissipation(f);
    if (st != fmi2OK)
        return st;
#endif
#endif
#if QV_HAS_PLANT
    st = qv_check_initial(f);
    if (st != fmi2OK)
        return st;
    qv_plant_state(f->s.r + QV_VR_ETA0, f->s.r + QV_VR_NU0, f->s.x);
    qv_outputs_from_state(f);
#if QV_PART == QV_PART_PLANT && QV_SENSORS
    st = qv_measured_outputs(f);
    if (st != fmi2OK)
        return st;
#endif
#endif
#if QV_PART == QV_PART_CLOSED
    st = qv_sample(f, 1);  /* tau_0 = the law at x(t_0), z_0 = 0: z_1 is then integrated */
    if (st != fmi2OK)
        return st;
#endif
    f->s.mode = QV_STEPPING;
    return st;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL)
        return fmi2Error;
    f->s.mode = QV_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL)
        return fmi2Error;
    qv_reset_state(f);
    return fmi2OK;
}

static fmi2Status qv_check_vr(qv_fmu *f, const fmi2ValueReference vr[], size_t nvr)
{
    size_t k;
    for (k = 0; k < nvr; ++k)
        if (vr[k] >= QV_NVR)
            return qv_fail(f, "unknown value reference %u (this FMU has %d Real variables)", vr[k], QV_NVR);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    qv_fmu *f = (qv_fmu *)c;
    size_t k;
    if (f == NULL || f->s.mode == QV_ERROR)
        return fmi2Error;
    if (qv_check_vr(f, vr, nvr) != fmi2OK)
        return fmi2Error;
    for (k = 0; k < nvr; ++k)
        if (qv_causality[vr[k]] == QV_OUTPUT) {
            if (qv_refresh(f) != fmi2OK)
                return fmi2Error;
            break;
        }
    for (k = 0; k < nvr; ++k)
        value[k] = f->s.r[vr[k]];
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    qv_fmu *f = (qv_fmu *)c;
    size_t k;
    if (f == NULL || f->s.mode == QV_ERROR)
        return fmi2Error;
    if (qv_check_vr(f, vr, nvr) != fmi2OK)
        return fmi2Error;
    for (k = 0; k < nvr; ++k) {
        const int kind = qv_causality[vr[k]];
        if (kind == QV_OUTPUT)
            return qv_fail(f, "%s is an output: it cannot be set", qv_names[vr[k]]);
        if (kind == QV_PARAMETER && f->s.mode != QV_INSTANTIATED && f->s.mode != QV_INITIALIZATION)
            return qv_fail(f, "parameter %s can be set only before fmi2ExitInitializationMode",
                           qv_names[vr[k]]);
    }
    for (k = 0; k < nvr; ++k) {  /* every value checked before any is written: a refused call changes nothing */
        const char *why = qv_refusal(vr[k], value[k]);
        if (why != NULL) {
            char buf[32], old[32];
            return qv_refuse(f, "%s = %s: %s; %s stays %s", qv_names[vr[k]], qv_format(value[k], buf), why,
                             qv_names[vr[k]], qv_format(f->s.r[vr[k]], old));
        }
    }
    for (k = 0; k < nvr; ++k)
        f->s.r[vr[k]] = value[k];
    f->s.fresh = 0;
    return fmi2OK;
}

static fmi2Status qv_no_variables(fmi2Component c, size_t nvr, const char *type)
{
    if (nvr == 0)
        return fmi2OK;
    return qv_fail((qv_fmu *)c, "this FMU has no %s variables", type);
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "Integer");
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "Boolean");
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "String");
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "Integer");
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                      const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "Boolean");
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                     const fmi2String value[])
{
    (void)vr;
    (void)value;
    return qv_no_variables(c, nvr, "String");
}

/* ------------------------------------------------------------------ FMU state */
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    qv_fmu *f = (qv_fmu *)c;
    qv_state *s;
    if (f == NULL || FMUstate == NULL)
        return fmi2Error;
    s = (qv_state *)(*FMUstate != NULL ? *FMUstate : qv_alloc(f, sizeof *s));
    if (s == NULL)
        return qv_fail(f, "out of memory");
    *s = f->s;
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL || FMUstate == NULL)
        return fmi2Error;
    f->s = *(const qv_state *)FMUstate;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL || FMUstate == NULL)
        return fmi2Error;
    qv_free(f, *FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    if (c == NULL || size == NULL)
        return fmi2Error;
    *size = sizeof(qv_state) + sizeof QV_GUID;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                             size_t size)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL || FMUstate == NULL || serializedState == NULL)
        return fmi2Error;
    if (size != sizeof(qv_state) + sizeof QV_GUID)
        return qv_fail(f, "the serialized state buffer has %lu bytes, expected %lu", (unsigned long)size,
                       (unsigned long)(sizeof(qv_state) + sizeof QV_GUID));
    memcpy(serializedState, QV_GUID, sizeof QV_GUID);
    memcpy(serializedState + sizeof QV_GUID, FMUstate, sizeof(qv_state));
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    qv_fmu *f = (qv_fmu *)c;
    qv_state *s;
    if (f == NULL || serializedState == NULL || FMUstate == NULL)
        return fmi2Error;
    if (size != sizeof(qv_state) + sizeof QV_GUID || memcmp(serializedState, QV_GUID, sizeof QV_GUID) != 0)
        return qv_fail(f, "the serialized state is not one of this FMU (%lu bytes)", (unsigned long)size);
    s = (qv_state *)(*FMUstate != NULL ? *FMUstate : qv_alloc(f, sizeof *s));
    if (s == NULL)
        return qv_fail(f, "out of memory");
    memcpy(s, serializedState + sizeof QV_GUID, sizeof *s);
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return qv_fail((qv_fmu *)c, "directional derivatives are not provided");
}

/* ------------------------------------------------------------------ co-simulation */
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0)
        return fmi2OK;
    return qv_fail((qv_fmu *)c, "inputs are held over a step: input derivatives are not used "
                   "(canInterpolateInputs = false)");
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    if (nvr == 0)
        return fmi2OK;
    return qv_fail((qv_fmu *)c, "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    qv_fmu *f = (qv_fmu *)c;
    const double h = communicationStepSize, t = currentCommunicationPoint;
    double m_real;
    long long m, k;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (f == NULL)
        return fmi2Error;
    if (f->s.mode != QV_STEPPING)
        return qv_fail(f, "fmi2DoStep is allowed only after fmi2ExitInitializationMode");
    if (!(fabs(t - f->s.time) <= 1e-6 * QV_UNIT + 1e-12 * fabs(t)))
        return qv_fail(f, "fmi2DoStep from t = %.17g s, but this FMU is at t = %.17g s", t, f->s.time);
    m_real = h / QV_UNIT;
    if (!(m_real >= 0.5 && m_real < 1e15))  /* also NaN, inf: not cast to an integer */
        return qv_fail(f, "communication step h = %.17g s is not %s = %.17g s", h, QV_STEP_RULE, QV_UNIT);
    m = (long long)floor(m_real + 0.5);
    if (!(m >= 1 && fabs(h - (double)m * QV_UNIT) <= 1e-6 * QV_UNIT) || (QV_PART == QV_PART_CONTROLLER && m != 1))
        return qv_fail(f, "communication step h = %.17g s is not %s = %.17g s", h, QV_STEP_RULE, QV_UNIT);
#if QV_PART == QV_PART_PLANT
    k = qv_nonfinite(f->s.r + QV_VR_IN, QV_NIN);
    if (k >= 0)
        return qv_fail(f, "input %s is not finite (%.17g) at t = %.17g s", qv_names[QV_VR_IN + k],
                       f->s.r[QV_VR_IN + k], f->s.time);
    for (k = 0; k < m; ++k) {
        if (qv_advance(f, f->s.r + QV_VR_IN) != fmi2OK)
            return fmi2Error;
#if QV_SENSORS
        if (qv_measured_outputs(f) != fmi2OK)
            return fmi2Error;
#endif
    }
    qv_outputs_from_state(f);
    f->s.time = f->s.start_time + (double)f->s.count * QVP_DT;
#elif QV_PART == QV_PART_CONTROLLER
    (void)k;
    /* one law step with the inputs of the step's start: tau_k and z_{k+1} = z_k + QV_PERIOD (nu_d - nu);
     * with a pose reference the guidance's tick first (its nu_d, nu_d_dot; its reference model to t_{k+1}) */
#if QV_HAS_GUIDANCE
    if (qv_controller_desired(f, f->s.guidance) != fmi2OK)
        return fmi2Error;
#endif
    if (qv_law_at(f, f->s.law, f->s.r + QV_VR_ETA, f->s.r + QV_VR_NU, f->s.r + QV_VR_NU_D,
                  f->s.r + QV_VR_NU_D_DOT) != fmi2OK)
        return fmi2Error;
    f->s.count += 1;
    f->s.fresh = 0;  /* the output is now the law at z_{k+1} and the next inputs */
    f->s.time = f->s.start_time + (double)f->s.count * QV_PERIOD;
#else
    for (k = 0; k < m; ++k) {
        int i;
        for (i = 0; i < QV_HOLD; ++i)  /* tau (or the thrust commands) held over the control period */
            if (qv_advance(f, f->s.r + QV_VR_IN) != fmi2OK)
                return fmi2Error;
        if (qv_sample(f, 1) != fmi2OK)  /* the law at the new state and nu_d(t) */
            return fmi2Error;
    }
    qv_outputs_from_state(f);
    f->s.time = f->s.start_time + (double)f->s.count * QVP_DT;
#endif
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c)
{
    return qv_fail((qv_fmu *)c, "fmi2CancelStep: steps are never asynchronous");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL || value == NULL || s != fmi2LastSuccessfulTime)
        return fmi2Discard;
    *value = f->s.time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    qv_fmu *f = (qv_fmu *)c;
    if (f == NULL || value == NULL || s != fmi2Terminated)
        return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}
