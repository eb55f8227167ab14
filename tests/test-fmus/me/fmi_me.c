/* FMI 2.0 and FMI 3.0 Model Exchange plumbing for the test models (model.h): compiled
 * together with one model file into a binary that exports FMI 2.0's common and Model
 * Exchange functions and none of co-simulation (FMI 2.0 lets an ME-only binary leave them out,
 * so an importer must not need fmi2DoStep to take it), and all 75 functions of FMI 3.0 (which
 * asks every binary for them; those of the other interfaces refuse every call). With
 * -DOMIT_CS3 the FMI 3.0 co-simulation functions are left out too. Calls out of sequence and
 * unknown value references are refused with a logged error, as the standard asks. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

#define EXPORT __attribute__((visibility("default")))
enum { OK, WARNING, DISCARD, ERROR, FATAL };
enum { INSTANTIATED, INIT, EVENT, CONT, TERMINATED };

typedef struct {
    void (*logger)(void *, const char *, int, const char *, const char *, ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, int);
    void *componentEnvironment;
} fmi2CallbackFunctions;
typedef struct {
    int newDiscreteStatesNeeded, terminateSimulation, nominalsOfContinuousStatesChanged,
        valuesOfContinuousStatesChanged, nextEventTimeDefined;
    double nextEventTime;
} fmi2EventInfo;
typedef void (*fmi3LogMessageCallback)(void *env, int status, const char *category, const char *message);

typedef struct {
    Model m;
    int state;
    int initial;                     /* the next event update is the one of initialization */
    char name[64];
    const fmi2CallbackFunctions *cb; /* FMI 2.0 */
    fmi3LogMessageCallback log3;     /* FMI 3.0 */
    void *env3;
} Inst;

static void logf_(Inst *s, int status, const char *fmt, ...) {
    char text[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    const char *cat = status >= ERROR ? "logStatusError" : "logEvents";
    if (s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, s->name, status, cat, "%s", text);
    if (s->log3) s->log3(s->env3, status, cat, text);
}

/* Refuses a call outside the states in `allowed` (a bit mask). */
static int in(Inst *s, const char *f, int allowed) {
    if (!s) return 0;
    if (allowed & (1 << s->state)) return 1;
    logf_(s, ERROR, "%s: not allowed in state %d", f, s->state);
    return 0;
}
#define ANY ((1 << INSTANTIATED) | (1 << INIT) | (1 << EVENT) | (1 << CONT) | (1 << TERMINATED))
#define RUNNING ((1 << INIT) | (1 << EVENT) | (1 << CONT))

static Inst *make(const char *name, const char *token) {
    if (!token || strcmp(token, MODEL_GUID) != 0) return NULL;
    Inst *s = calloc(1, sizeof(Inst));
    snprintf(s->name, sizeof s->name, "%s", name ? name : "?");
    model_reset(&s->m);
    return s;
}

static int get_reals(Inst *s, const unsigned *vr, size_t n, double *v) {
    if (!in(s, "get", RUNNING | (1 << TERMINATED))) return ERROR;
    s->m.r[VR_TIME] = s->m.time;
    model_calc(&s->m);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR) { logf_(s, ERROR, "unknown value reference %u", vr[i]); return ERROR; }
        v[i] = s->m.r[vr[i]];
    }
    return OK;
}

static int set_reals(Inst *s, const unsigned *vr, size_t n, const double *v) {
    if (!in(s, "set", ANY)) return ERROR;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NR || vr[i] == VR_TIME) { logf_(s, ERROR, "cannot set value reference %u", vr[i]); return ERROR; }
        s->m.r[vr[i]] = v[i];
    }
    return OK;
}

static int vector(Inst *s, const char *f, size_t n, size_t want) {
    if (n == want) return 1;
    logf_(s, ERROR, "%s: %zu values, the model has %zu", f, n, want);
    return 0;
}

/* A model without continuous states answers every call of a state vector with an error, as
 * the Reference FMUs built without states do (their fmi3GetContinuousStates returns fmi3Error
 * whatever n is): an importer that calls one anyway fails on such FMUs. */
static int states(Inst *s, const char *f, size_t n) {
    if (MODEL_NX == 0) {
        logf_(s, ERROR, "%s: the model has no continuous states", f);
        return 0;
    }
    return vector(s, f, n, MODEL_NX);
}

static int get_states(Inst *s, double *x, size_t n) {
    if (!in(s, "getContinuousStates", RUNNING | (1 << TERMINATED)) || !states(s, "getContinuousStates", n)) return ERROR;
    for (size_t i = 0; i < n; i++) x[i] = s->m.r[STATE_VR[i]];
    return OK;
}

static int set_states(Inst *s, const double *x, size_t n) {
    if (!in(s, "setContinuousStates", 1 << CONT) || !states(s, "setContinuousStates", n)) return ERROR;
    for (size_t i = 0; i < n; i++) s->m.r[STATE_VR[i]] = x[i];
    return OK;
}

static int get_derivatives(Inst *s, double *dx, size_t n) {
    if (!in(s, "getDerivatives", RUNNING) || !states(s, "getDerivatives", n)) return ERROR;
    model_calc(&s->m);
    for (size_t i = 0; i < n; i++) dx[i] = s->m.r[DER_VR[i]];
    return OK;
}

static int get_indicators(Inst *s, double *z, size_t n) {
    if (!in(s, "getEventIndicators", RUNNING) || !vector(s, "getEventIndicators", n, MODEL_NZ)) return ERROR;
    if (n) model_indicators(&s->m, z);
    return OK;
}

static int get_nominals(Inst *s, double *x, size_t n) {
    if (!in(s, "getNominalsOfContinuousStates", ANY) || !states(s, "getNominalsOfContinuousStates", n)) return ERROR;
    for (size_t i = 0; i < n; i++) x[i] = 1.0;
    return OK;
}

static int set_time(Inst *s, double t) {
    if (!in(s, "setTime", (1 << EVENT) | (1 << CONT))) return ERROR;
    s->m.time = t;
    return OK;
}

static int exit_init(Inst *s) {
    if (!in(s, "exitInitializationMode", 1 << INIT)) return ERROR;
    s->state = EVENT;
    s->initial = 1;
    return OK;
}

static int update(Inst *s, EventOut *out) {
    memset(out, 0, sizeof *out);
    if (!in(s, "updateDiscreteStates", 1 << EVENT)) return ERROR;
    model_event(&s->m, out, s->initial);
    s->initial = 0;
    if (out->next_defined) logf_(s, OK, "t = %g: next time event at %g", s->m.time, out->next_time);
    return OK;
}

static int completed(Inst *s, int *enter, int *terminate) {
    if (!in(s, "completedIntegratorStep", 1 << CONT)) return ERROR;
    *enter = model_step_event(&s->m);
    *terminate = 0;
    return OK;
}

static int enter_mode(Inst *s, const char *f, int from, int to) {
    if (!in(s, f, from)) return ERROR;
    s->state = to;
    return OK;
}

/* ---- FMI 2.0 ---- */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT int fmi2SetDebugLogging(void *c, int on, size_t n, const char *const cats[]) { (void)on; (void)n; (void)cats; return in(c, "fmi2SetDebugLogging", ANY) ? OK : ERROR; }
EXPORT void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res, const fmi2CallbackFunctions *cb, int visible, int loggingOn) {
    (void)res; (void)visible; (void)loggingOn;
    if (type != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, ERROR, "logStatusError", "only Model Exchange is supported (type %d)", type);
        return NULL;
    }
    Inst *s = make(name, guid);
    if (!s) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, ERROR, "logStatusError", "GUID mismatch: this binary is %s", MODEL_GUID);
        return NULL;
    }
    s->cb = cb;
    return s;
}
EXPORT void fmi2FreeInstance(void *c) { free(c); }
EXPORT int fmi2SetupExperiment(void *c, int tolDef, double tol, double start, int stopDef, double stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (!in(c, "fmi2SetupExperiment", 1 << INSTANTIATED)) return ERROR;
    ((Inst *)c)->m.time = start;
    return OK;
}
EXPORT int fmi2EnterInitializationMode(void *c) { return enter_mode(c, "fmi2EnterInitializationMode", 1 << INSTANTIATED, INIT); }
EXPORT int fmi2ExitInitializationMode(void *c) { return exit_init(c); }
EXPORT int fmi2Terminate(void *c) { return enter_mode(c, "fmi2Terminate", (1 << EVENT) | (1 << CONT), TERMINATED); }
EXPORT int fmi2Reset(void *c) {
    Inst *s = c;
    model_reset(&s->m);
    s->state = INSTANTIATED;
    return OK;
}
EXPORT int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *v) { return get_reals(c, vr, n, v); }
EXPORT int fmi2SetReal(void *c, const unsigned *vr, size_t n, const double *v) { return set_reals(c, vr, n, v); }
static int no_vr(void *c, const char *f, size_t n) {
    if (n == 0) return OK;
    logf_(c, ERROR, "%s: the model has only Real variables", f);
    return ERROR;
}
EXPORT int fmi2GetInteger(void *c, const unsigned *vr, size_t n, int *v) { (void)vr; (void)v; return no_vr(c, "fmi2GetInteger", n); }
EXPORT int fmi2GetBoolean(void *c, const unsigned *vr, size_t n, int *v) { (void)vr; (void)v; return no_vr(c, "fmi2GetBoolean", n); }
EXPORT int fmi2GetString(void *c, const unsigned *vr, size_t n, const char **v) { (void)vr; (void)v; return no_vr(c, "fmi2GetString", n); }
EXPORT int fmi2SetInteger(void *c, const unsigned *vr, size_t n, const int *v) { (void)vr; (void)v; return no_vr(c, "fmi2SetInteger", n); }
EXPORT int fmi2SetBoolean(void *c, const unsigned *vr, size_t n, const int *v) { (void)vr; (void)v; return no_vr(c, "fmi2SetBoolean", n); }
EXPORT int fmi2SetString(void *c, const unsigned *vr, size_t n, const char *const *v) { (void)vr; (void)v; return no_vr(c, "fmi2SetString", n); }
static int unsupported(void *c, const char *f) {
    logf_(c, ERROR, "%s is not supported (the model description does not declare it)", f);
    return ERROR;
}
EXPORT int fmi2GetFMUstate(void *c, void **st) { (void)st; return unsupported(c, "fmi2GetFMUstate"); }
EXPORT int fmi2SetFMUstate(void *c, void *st) { (void)st; return unsupported(c, "fmi2SetFMUstate"); }
EXPORT int fmi2FreeFMUstate(void *c, void **st) { (void)st; return unsupported(c, "fmi2FreeFMUstate"); }
EXPORT int fmi2SerializedFMUstateSize(void *c, void *st, size_t *n) { (void)st; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize"); }
EXPORT int fmi2SerializeFMUstate(void *c, void *st, char *b, size_t n) { (void)st; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate"); }
EXPORT int fmi2DeSerializeFMUstate(void *c, const char *b, size_t n, void **st) { (void)st; (void)b; (void)n; return unsupported(c, "fmi2DeSerializeFMUstate"); }
EXPORT int fmi2GetDirectionalDerivative(void *c, const unsigned *a, size_t na, const unsigned *b, size_t nb, const double *dv, double *df) {
    (void)a; (void)na; (void)b; (void)nb; (void)dv; (void)df;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
EXPORT int fmi2EnterEventMode(void *c) { return enter_mode(c, "fmi2EnterEventMode", 1 << CONT, EVENT); }
EXPORT int fmi2NewDiscreteStates(void *c, fmi2EventInfo *info) {
    EventOut out;
    int status = update(c, &out);
    info->newDiscreteStatesNeeded = out.needs_update;
    info->terminateSimulation = out.terminate;
    info->nominalsOfContinuousStatesChanged = 0;
    info->valuesOfContinuousStatesChanged = out.values_changed;
    info->nextEventTimeDefined = out.next_defined;
    info->nextEventTime = out.next_time;
    return status;
}
EXPORT int fmi2EnterContinuousTimeMode(void *c) { return enter_mode(c, "fmi2EnterContinuousTimeMode", 1 << EVENT, CONT); }
EXPORT int fmi2CompletedIntegratorStep(void *c, int noSetPrior, int *enter, int *terminate) { (void)noSetPrior; return completed(c, enter, terminate); }
EXPORT int fmi2SetTime(void *c, double t) { return set_time(c, t); }
EXPORT int fmi2SetContinuousStates(void *c, const double *x, size_t n) { return set_states(c, x, n); }
EXPORT int fmi2GetDerivatives(void *c, double *dx, size_t n) { return get_derivatives(c, dx, n); }
EXPORT int fmi2GetEventIndicators(void *c, double *z, size_t n) { return get_indicators(c, z, n); }
EXPORT int fmi2GetContinuousStates(void *c, double *x, size_t n) { return get_states(c, x, n); }
EXPORT int fmi2GetNominalsOfContinuousStates(void *c, double *x, size_t n) { return get_nominals(c, x, n); }

/* ---- FMI 3.0 ---- */

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }
EXPORT int fmi3SetDebugLogging(void *c, unsigned char on, size_t n, const char *const cats[]) { (void)on; (void)n; (void)cats; return in(c, "fmi3SetDebugLogging", ANY) ? OK : ERROR; }
EXPORT void *fmi3InstantiateModelExchange(const char *name, const char *token, const char *res, unsigned char visible, unsigned char loggingOn, void *env, fmi3LogMessageCallback log) {
    (void)res; (void)visible; (void)loggingOn;
    Inst *s = make(name, token);
    if (!s) {
        if (log) log(env, ERROR, "logStatusError", "instantiation token mismatch");
        return NULL;
    }
    s->log3 = log;
    s->env3 = env;
    return s;
}
EXPORT void fmi3FreeInstance(void *c) { free(c); }
EXPORT int fmi3EnterInitializationMode(void *c, unsigned char tolDef, double tol, double start, unsigned char stopDef, double stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (!in(c, "fmi3EnterInitializationMode", 1 << INSTANTIATED)) return ERROR;
    ((Inst *)c)->m.time = start;
    ((Inst *)c)->state = INIT;
    return OK;
}
EXPORT int fmi3ExitInitializationMode(void *c) { return exit_init(c); }
EXPORT int fmi3EnterEventMode(void *c) { return enter_mode(c, "fmi3EnterEventMode", 1 << CONT, EVENT); }
EXPORT int fmi3Terminate(void *c) { return enter_mode(c, "fmi3Terminate", (1 << EVENT) | (1 << CONT), TERMINATED); }
EXPORT int fmi3Reset(void *c) { return fmi2Reset(c); }
EXPORT int fmi3GetFloat64(void *c, const unsigned *vr, size_t n, double *v, size_t nv) {
    if (n != nv) return unsupported(c, "fmi3GetFloat64 of arrays");
    return get_reals(c, vr, n, v);
}
EXPORT int fmi3SetFloat64(void *c, const unsigned *vr, size_t n, const double *v, size_t nv) {
    if (n != nv) return unsupported(c, "fmi3SetFloat64 of arrays");
    return set_reals(c, vr, n, v);
}
EXPORT int fmi3EnterConfigurationMode(void *c) { return unsupported(c, "fmi3EnterConfigurationMode"); }
EXPORT int fmi3ExitConfigurationMode(void *c) { return unsupported(c, "fmi3ExitConfigurationMode"); }
EXPORT int fmi3GetInt32(void *c, const unsigned *vr, size_t n, int *v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3GetInt32", n); }
EXPORT int fmi3SetInt32(void *c, const unsigned *vr, size_t n, const int *v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3SetInt32", n); }
EXPORT int fmi3GetBoolean(void *c, const unsigned *vr, size_t n, unsigned char *v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3GetBoolean", n); }
EXPORT int fmi3SetBoolean(void *c, const unsigned *vr, size_t n, const unsigned char *v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3SetBoolean", n); }
EXPORT int fmi3GetString(void *c, const unsigned *vr, size_t n, const char **v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3GetString", n); }
EXPORT int fmi3SetString(void *c, const unsigned *vr, size_t n, const char *const *v, size_t nv) { (void)vr; (void)v; (void)nv; return no_vr(c, "fmi3SetString", n); }
EXPORT int fmi3GetFMUState(void *c, void **st) { (void)st; return unsupported(c, "fmi3GetFMUState"); }
EXPORT int fmi3SetFMUState(void *c, void *st) { (void)st; return unsupported(c, "fmi3SetFMUState"); }
EXPORT int fmi3FreeFMUState(void *c, void **st) { (void)st; return unsupported(c, "fmi3FreeFMUState"); }
EXPORT int fmi3SerializedFMUStateSize(void *c, void *st, size_t *n) { (void)st; (void)n; return unsupported(c, "fmi3SerializedFMUStateSize"); }
EXPORT int fmi3SerializeFMUState(void *c, void *st, unsigned char *b, size_t n) { (void)st; (void)b; (void)n; return unsupported(c, "fmi3SerializeFMUState"); }
EXPORT int fmi3DeserializeFMUState(void *c, const unsigned char *b, size_t n, void **st) { (void)st; (void)b; (void)n; return unsupported(c, "fmi3DeserializeFMUState"); }
EXPORT int fmi3UpdateDiscreteStates(void *c, unsigned char *needs, unsigned char *terminate, unsigned char *nominals, unsigned char *values, unsigned char *defined, double *next) {
    EventOut out;
    int status = update(c, &out);
    *needs = out.needs_update;
    *terminate = out.terminate;
    *nominals = 0;
    *values = out.values_changed;
    *defined = out.next_defined;
    *next = out.next_time;
    return status;
}
EXPORT int fmi3EnterContinuousTimeMode(void *c) { return enter_mode(c, "fmi3EnterContinuousTimeMode", 1 << EVENT, CONT); }
EXPORT int fmi3CompletedIntegratorStep(void *c, unsigned char noSetPrior, unsigned char *enter, unsigned char *terminate) {
    (void)noSetPrior;
    int e = 0, t = 0, status = completed(c, &e, &t);
    *enter = e;
    *terminate = t;
    return status;
}
EXPORT int fmi3SetTime(void *c, double t) { return set_time(c, t); }
EXPORT int fmi3SetContinuousStates(void *c, const double *x, size_t n) { return set_states(c, x, n); }
EXPORT int fmi3GetContinuousStateDerivatives(void *c, double *dx, size_t n) { return get_derivatives(c, dx, n); }
EXPORT int fmi3GetEventIndicators(void *c, double *z, size_t n) { return get_indicators(c, z, n); }
EXPORT int fmi3GetContinuousStates(void *c, double *x, size_t n) { return get_states(c, x, n); }
EXPORT int fmi3GetNominalsOfContinuousStates(void *c, double *x, size_t n) { return get_nominals(c, x, n); }
EXPORT int fmi3GetNumberOfEventIndicators(void *c, size_t *n) { (void)c; *n = MODEL_NZ; return OK; }
EXPORT int fmi3GetNumberOfContinuousStates(void *c, size_t *n) { (void)c; *n = MODEL_NX; return OK; }

/* The FMI 3.0 functions of the other interfaces and of the types these models do not have:
 * an FMI 3.0 binary exports all 75, and these refuse every call. The instance is their first
 * argument (x86-64 and AArch64 callers pass the rest in registers the stub never reads). */
#define REFUSED3(f) EXPORT int f(void *c) { return unsupported(c, #f); }
REFUSED3(fmi3GetFloat32)
REFUSED3(fmi3GetInt8)
REFUSED3(fmi3GetUInt8)
REFUSED3(fmi3GetInt16)
REFUSED3(fmi3GetUInt16)
REFUSED3(fmi3GetUInt32)
REFUSED3(fmi3GetInt64)
REFUSED3(fmi3GetUInt64)
REFUSED3(fmi3GetBinary)
REFUSED3(fmi3GetClock)
REFUSED3(fmi3SetFloat32)
REFUSED3(fmi3SetInt8)
REFUSED3(fmi3SetUInt8)
REFUSED3(fmi3SetInt16)
REFUSED3(fmi3SetUInt16)
REFUSED3(fmi3SetUInt32)
REFUSED3(fmi3SetInt64)
REFUSED3(fmi3SetUInt64)
REFUSED3(fmi3SetBinary)
REFUSED3(fmi3SetClock)
REFUSED3(fmi3GetNumberOfVariableDependencies)
REFUSED3(fmi3GetVariableDependencies)
REFUSED3(fmi3GetDirectionalDerivative)
REFUSED3(fmi3GetAdjointDerivative)
REFUSED3(fmi3GetIntervalDecimal)
REFUSED3(fmi3GetIntervalFraction)
REFUSED3(fmi3GetShiftDecimal)
REFUSED3(fmi3GetShiftFraction)
REFUSED3(fmi3SetIntervalDecimal)
REFUSED3(fmi3SetIntervalFraction)
REFUSED3(fmi3SetShiftDecimal)
REFUSED3(fmi3SetShiftFraction)
REFUSED3(fmi3EvaluateDiscreteStates)
REFUSED3(fmi3ActivateModelPartition)
EXPORT void *fmi3InstantiateScheduledExecution(void) { return NULL; }
#ifndef OMIT_CS3
REFUSED3(fmi3EnterStepMode)
REFUSED3(fmi3GetOutputDerivatives)
REFUSED3(fmi3DoStep)
EXPORT void *fmi3InstantiateCoSimulation(void) { return NULL; }
#endif
