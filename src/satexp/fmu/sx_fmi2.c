/*
 * sx_fmi2.c -- FMI 2.0 co-simulation wrapper of the satexp C core.
 *
 * Ch. 5 of the dissertation wraps the compensator as a Simulink S-function
 * (mdlInitializeSizes, mdlOutputs, mdlDerivatives, Table 5.1).  This is the
 * same block as an FMI 2.0 co-simulation slave, on the public API of
 * satexp.h only:
 *
 *   fmi2ExitInitializationMode  = mdlInitializeSizes/Conditions: parameter
 *                                 domains, sx_params_check, sx_sim_init,
 *                                 sx_sim_reset(W0, WF0);
 *   fmi2GetReal (outputs)       = mdlOutputs: sx_sim_output (held, idempotent);
 *   fmi2DoStep(t, h)            = h/dt times mdlDerivatives: sx_sim_advance;
 *                                 the communication step is a whole multiple of dt.
 *
 * Closed loop: the case's reference table is inside; the outputs are every
 * signal of the case, sample k at t = k dt, as `satexp run` stores them.
 * Controller: the inputs are the measured plant state and the reference row;
 * the outputs are computed from the inputs set at the current communication
 * point (sx_sim_set_plant_state, then sx_sim_output): direct feed-through,
 * as mdlOutputs.
 *
 * Every message goes through the FMI logger; nothing is printed.  Memory
 * comes from the importer's allocateMemory, in fmi2Instantiate and
 * fmi2GetFMUstate only; fmi2DoStep allocates nothing.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "satexp.h"
#include "sx_fmu_model.h"

typedef enum sxf_phase {
    SXF_INSTANTIATED = 0,
    SXF_INIT = 1,
    SXF_STEP = 2,
    SXF_TERMINATED = 3,
    SXF_ERROR = 4
} sxf_phase;

/* Everything of one instance but the callbacks and the buffers: what an FMU state copies. */
typedef struct sxf_core {
    sxf_phase phase;
    sx_params p;           /* parameters as set (applied at fmi2ExitInitializationMode) */
    sx_sim sim;            /* points into the instance's work buffer */
    int ready;             /* sim initialised from p */
    int held;              /* the sample of step k is computed */
    int dirty;             /* controller: inputs set since it was computed */
    long k;                /* sample index, t = k dt */
    sx_sample out;
    double xin[SX_MAX_X];  /* controller inputs */
    double refin[3 * SX_MAX_J];
} sxf_core;

typedef struct sxf_inst {
    const sxm_model *m;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
    int work_len;
    double *work;
    sxf_core c;
} sxf_inst;

typedef struct sxf_state { /* an FMU state of one instance */
    const sxf_inst *owner;
    sxf_core c;
    double *work;
} sxf_state;

static void sxf_log(const sxf_inst *f, fmi2Status st, const char *cat, const char *fmt, ...)
{
    char buf[1024], esc[2048];
    size_t i, j = 0;
    va_list ap;
    if (!f || !f->cb.logger) return;
    if (st == fmi2OK && !f->logging) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* the message is a format string to the importer: '%' doubled, no arguments,
     * so an importer that prints it as it is shows the same text */
    for (i = 0; buf[i] && j + 2 < sizeof esc; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = '\0';
    f->cb.logger(f->cb.componentEnvironment, f->name, st, cat, esc);
}

#define SXF_ERR(f, ...) (sxf_log((f), fmi2Error, "logStatusError", __VA_ARGS__), fmi2Error)

static int sxf_vr_ok(const sxf_inst *f, fmi2ValueReference vr) { return vr < (fmi2ValueReference)f->m->nvars; }

/* ------------------------------------------------------ parameter domains */
static int sxf_in_domain(const sxm_var *v, double x)
{
    if (!isfinite(x)) return 0;
    if (v->lo == -HUGE_VAL) return 1;
    return v->lo_open ? x > v->lo : x >= v->lo;
}

/* Refuse out-of-domain parameters with their names: first each parameter's
 * own domain (the one satexp's spec check has), then sx_params_check, and
 * where the core refuses, each changed parameter alone on the build-time
 * values, so the message names the culprit. */
static fmi2Status sxf_check_params(sxf_inst *f, const char *fn)
{
    const sxm_model *m = f->m;
    int i, st, bad = 0;
    char names[480];
    size_t used = 0;
    names[0] = '\0';
    for (i = 0; i < m->nvars; i++) {
        const sxm_var *v = &m->vars[i];
        double x;
        if (v->kind != SXM_PARAM) continue;
        x = *m->param(&f->c.p, v->index);
        if (!sxf_in_domain(v, x)) {
            if (v->lo == -HUGE_VAL)
                sxf_log(f, fmi2Error, "logStatusError", "%s: parameter %s = %.17g refused: it must be finite",
                        fn, v->name, x);
            else
                sxf_log(f, fmi2Error, "logStatusError", "%s: parameter %s = %.17g refused: it must be %s %.17g",
                        fn, v->name, x, v->lo_open ? ">" : ">=", v->lo);
            bad = 1;
        }
    }
    if (bad) return fmi2Error;
    st = sx_params_check(&f->c.p);
    if (st == SX_OK) return fmi2OK;
    for (i = 0; i < m->nvars; i++) {
        const sxm_var *v = &m->vars[i];
        sx_params one = *m->params;
        double x;
        if (v->kind != SXM_PARAM) continue;
        x = *m->param(&f->c.p, v->index);
        if (x == *m->param(&one, v->index)) continue;
        *m->param(&one, v->index) = x;
        if (sx_params_check(&one) != SX_OK && used + strlen(v->name) + 32 < sizeof names)
            used += (size_t)snprintf(names + used, sizeof names - used, "%s%s = %.17g", used ? ", " : "", v->name, x);
    }
    return SXF_ERR(f, "%s: parameter%s refused by the core (sx_params_check: %s, sx_status %d): %s", fn,
                   used && strchr(names, ',') ? "s" : "", sx_strerror(st), st,
                   used ? names : "the combination of the values set");
}

static fmi2Status sxf_setup(sxf_inst *f, const char *fn)
{
    const sxm_model *m = f->m;
    sx_sizes z;
    int st;
    if (sxf_check_params(f, fn) != fmi2OK) return fmi2Error;
    if ((st = sx_sim_sizes(&f->c.p, &z)) != SX_OK) return SXF_ERR(f, "%s: sx_sim_sizes: %s", fn, sx_strerror(st));
    if (z.work_len > f->work_len) return SXF_ERR(f, "%s: the work buffer does not fit these sizes", fn);
    st = sx_sim_init(&f->c.sim, &f->c.p, f->work, f->work_len, m->V, m->v0, m->VF, m->vF0);
    if (st == SX_OK) st = sx_sim_reset(&f->c.sim, m->W0, z.nfast ? m->WF0 : NULL);
    if (st != SX_OK) return SXF_ERR(f, "%s: sx_sim_init: %s", fn, sx_strerror(st));
    f->c.ready = 1;
    f->c.held = 0;
    f->c.dirty = 1;
    f->c.k = 0;
    return fmi2OK;
}

/* The sample of step k: mdlOutputs, computed once per step (and again for
 * the controller when its inputs were set). */
static fmi2Status sxf_sample(sxf_inst *f, const char *fn)
{
    const sxm_model *m = f->m;
    sxf_core *c = &f->c;
    const double *ref;
    int st;
    if (!c->ready && sxf_setup(f, fn) != fmi2OK) return fmi2Error;
    if (c->held && !(m->part == SXM_CONTROLLER && c->dirty)) return fmi2OK;
    if (m->part == SXM_CONTROLLER) {
        if ((st = sx_sim_set_plant_state(&c->sim, c->xin)) != SX_OK)
            return SXF_ERR(f, "%s: sx_sim_set_plant_state: %s", fn, sx_strerror(st));
        ref = c->refin;
    } else {
        if (c->k >= m->nrows)
            return SXF_ERR(f, "%s: t = %.17g is past the reference table of the case (%ld samples, t_final = %.17g)",
                           fn, (double)c->k * c->p.dt, m->nrows, (double)(m->nrows - 1) * c->p.dt);
        ref = m->ref + (size_t)c->k * (size_t)c->sim.z.nref;
    }
    st = sx_sim_output(&c->sim, ref, &c->out);
    c->held = 1;
    c->dirty = 0;
    if (st != SX_OK) {
        c->phase = SXF_ERROR;
        return SXF_ERR(f, "%s: t = %.17g: sx_sim_output: %s", fn, (double)c->k * c->p.dt, sx_strerror(st));
    }
    return fmi2OK;
}

/* Back to the state after fmi2Instantiate: the build-time parameters, the
 * inputs at their start values (x0, the first reference row). */
static void sxf_defaults(sxf_inst *f)
{
    const sxm_model *m = f->m;
    int i;
    memset(&f->c, 0, sizeof f->c);
    f->c.phase = SXF_INSTANTIATED;
    f->c.p = *m->params;
    for (i = 0; i < m->nvars; i++) {
        const sxm_var *v = &m->vars[i];
        if (v->kind == SXM_IN_X) f->c.xin[v->index] = v->start;
        if (v->kind == SXM_IN_REF) f->c.refin[v->index] = v->start;
    }
}

/* -------------------------------------------------------------- common */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    sxf_inst *f = (sxf_inst *)comp;
    (void)nCategories;
    (void)categories;
    if (!f) return fmi2Error;
    f->logging = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    const sxm_model *m = &sxm_the_model;
    sxf_inst tmp, *f;
    sx_sizes z;
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    memset(&tmp, 0, sizeof tmp);
    tmp.m = m;
    tmp.cb = *functions;
    snprintf(tmp.name, sizeof tmp.name, "%s", instanceName ? instanceName : "satexp");
    if (fmuType != fmi2CoSimulation) {
        sxf_log(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: this FMU supports co-simulation only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, m->guid) != 0) {
        sxf_log(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: GUID %s does not match this FMU's %s",
                fmuGUID ? fmuGUID : "(null)", m->guid);
        return NULL;
    }
    if (sx_sim_sizes(m->params, &z) != SX_OK) {
        sxf_log(&tmp, fmi2Error, "logStatusError", "fmi2Instantiate: the built-in parameters are not valid");
        return NULL;
    }
    f = (sxf_inst *)functions->allocateMemory(1, sizeof *f);
    if (!f) return NULL;
    *f = tmp;
    f->logging = loggingOn ? 1 : 0;
    f->work_len = z.work_len;
    f->work = (double *)functions->allocateMemory((size_t)z.work_len, sizeof(double));
    if (!f->work) {
        sxf_log(f, fmi2Error, "logStatusError", "fmi2Instantiate: out of memory");
        functions->freeMemory(f);
        return NULL;
    }
    sxf_defaults(f);
    sxf_log(f, fmi2OK, "logEvents", "fmi2Instantiate: %s, %d variables, work %d doubles",
            m->part == SXM_CLOSED_LOOP ? "closed loop" : "controller", m->nvars, z.work_len);
    return f;
}

void fmi2FreeInstance(fmi2Component comp)
{
    sxf_inst *f = (sxf_inst *)comp;
    fmi2CallbackFreeMemory release;
    if (!f) return;
    release = f->cb.freeMemory;
    release(f->work);
    release(f);
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    sxf_inst *f = (sxf_inst *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    if (!f) return fmi2Error;
    if (f->c.phase != SXF_INSTANTIATED) return SXF_ERR(f, "fmi2SetupExperiment: only after fmi2Instantiate");
    if (startTime != 0.0)
        return SXF_ERR(f, "fmi2SetupExperiment: startTime = %.17g, but the case starts at t = 0", startTime);
    if (f->m->part == SXM_CLOSED_LOOP && stopTimeDefined &&
        stopTime > (double)(f->m->nrows - 1) * f->c.p.dt * (1.0 + 1e-12))
        return SXF_ERR(f, "fmi2SetupExperiment: stopTime = %.17g is past the case's horizon t_final = %.17g "
                          "(rebuild with --set t_final=...)", stopTime, (double)(f->m->nrows - 1) * f->c.p.dt);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    sxf_inst *f = (sxf_inst *)comp;
    if (!f) return fmi2Error;
    if (f->c.phase != SXF_INSTANTIATED) return SXF_ERR(f, "fmi2EnterInitializationMode: only after fmi2Instantiate");
    f->c.phase = SXF_INIT;
    f->c.ready = 0;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    sxf_inst *f = (sxf_inst *)comp;
    if (!f) return fmi2Error;
    if (f->c.phase != SXF_INIT)
        return SXF_ERR(f, "fmi2ExitInitializationMode: only in initialization mode");
    if (!f->c.ready && sxf_setup(f, "fmi2ExitInitializationMode") != fmi2OK) {
        f->c.phase = SXF_ERROR;
        return fmi2Error;
    }
    f->c.phase = SXF_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    sxf_inst *f = (sxf_inst *)comp;
    if (!f) return fmi2Error;
    f->c.phase = SXF_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    sxf_inst *f = (sxf_inst *)comp;
    if (!f) return fmi2Error;
    sxf_defaults(f);
    return fmi2OK;
}

/* ------------------------------------------------------------ get / set */
fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    sxf_inst *f = (sxf_inst *)comp;
    size_t i;
    if (!f) return fmi2Error;
    if (nvr && (!vr || !value)) return SXF_ERR(f, "fmi2GetReal: NULL arrays");
    for (i = 0; i < nvr; i++) {
        const sxm_var *v;
        if (!sxf_vr_ok(f, vr[i])) return SXF_ERR(f, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
        v = &f->m->vars[vr[i]];
        switch (v->kind) {
        case SXM_OUTPUT:
            if (f->c.phase == SXF_INSTANTIATED || f->c.phase == SXF_ERROR)
                return SXF_ERR(f, "fmi2GetReal: output %s is not available before initialization or after an error",
                               v->name);
            if (sxf_sample(f, "fmi2GetReal") != fmi2OK) return fmi2Error;
            value[i] = f->m->output(&f->c.out, &f->c.sim, v->index);
            break;
        case SXM_IN_X: value[i] = f->c.xin[v->index]; break;
        case SXM_IN_REF: value[i] = f->c.refin[v->index]; break;
        case SXM_PARAM: value[i] = *f->m->param(&f->c.p, v->index); break;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    sxf_inst *f = (sxf_inst *)comp;
    size_t i;
    if (!f) return fmi2Error;
    if (nvr && (!vr || !value)) return SXF_ERR(f, "fmi2SetReal: NULL arrays");
    for (i = 0; i < nvr; i++) {
        const sxm_var *v;
        if (!sxf_vr_ok(f, vr[i])) return SXF_ERR(f, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
        v = &f->m->vars[vr[i]];
        switch (v->kind) {
        case SXM_OUTPUT: return SXF_ERR(f, "fmi2SetReal: %s is an output", v->name);
        case SXM_IN_X: f->c.xin[v->index] = value[i]; f->c.dirty = 1; break;
        case SXM_IN_REF: f->c.refin[v->index] = value[i]; f->c.dirty = 1; break;
        case SXM_PARAM:
            if (f->c.phase != SXF_INSTANTIATED && f->c.phase != SXF_INIT)
                return SXF_ERR(f, "fmi2SetReal: parameter %s is fixed: set it before fmi2ExitInitializationMode",
                               v->name);
            *f->m->param(&f->c.p, v->index) = value[i];
            f->c.ready = 0;
            break;
        }
    }
    return fmi2OK;
}

static fmi2Status sxf_no_vars(fmi2Component comp, const char *fn, size_t nvr)
{
    sxf_inst *f = (sxf_inst *)comp;
    if (!f) return fmi2Error;
    if (nvr) return SXF_ERR(f, "%s: this FMU has Real variables only", fn);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2GetInteger", nvr); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2GetBoolean", nvr); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2GetString", nvr); }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2SetInteger", nvr); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2SetBoolean", nvr); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{ (void)vr; (void)value; return sxf_no_vars(c, "fmi2SetString", nvr); }

/* ------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    sxf_inst *f = (sxf_inst *)comp;
    sxf_state *s;
    if (!f || !FMUstate) return fmi2Error;
    s = (sxf_state *)*FMUstate;
    if (!s) {
        s = (sxf_state *)f->cb.allocateMemory(1, sizeof *s);
        if (!s) return SXF_ERR(f, "fmi2GetFMUstate: out of memory");
        s->work = (double *)f->cb.allocateMemory((size_t)f->work_len, sizeof(double));
        if (!s->work) {
            f->cb.freeMemory(s);
            return SXF_ERR(f, "fmi2GetFMUstate: out of memory");
        }
    } else if (s->owner != f) {
        return SXF_ERR(f, "fmi2GetFMUstate: that FMU state belongs to another instance");
    }
    s->owner = f;
    s->c = f->c;
    memcpy(s->work, f->work, sizeof(double) * (size_t)f->work_len);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    sxf_inst *f = (sxf_inst *)comp;
    const sxf_state *s = (const sxf_state *)FMUstate;
    if (!f || !s) return fmi2Error;
    if (s->owner != f) return SXF_ERR(f, "fmi2SetFMUstate: that FMU state belongs to another instance");
    f->c = s->c; /* the sim's pointers are into this instance's own work buffer */
    memcpy(f->work, s->work, sizeof(double) * (size_t)f->work_len);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    sxf_inst *f = (sxf_inst *)comp;
    sxf_state *s;
    if (!f || !FMUstate) return fmi2Error;
    s = (sxf_state *)*FMUstate;
    if (s) {
        f->cb.freeMemory(s->work);
        f->cb.freeMemory(s);
    }
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate; (void)size;
    return SXF_ERR((sxf_inst *)c, "fmi2SerializedFMUstateSize: canSerializeFMUstate is false");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate; (void)serializedState; (void)size;
    return SXF_ERR((sxf_inst *)c, "fmi2SerializeFMUstate: canSerializeFMUstate is false");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState; (void)size; (void)FMUstate;
    return SXF_ERR((sxf_inst *)c, "fmi2DeSerializeFMUstate: canSerializeFMUstate is false");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return SXF_ERR((sxf_inst *)c, "fmi2GetDirectionalDerivative: providesDirectionalDerivative is false");
}

/* ------------------------------------------------------- co-simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return SXF_ERR((sxf_inst *)c, "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    return SXF_ERR((sxf_inst *)c, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    sxf_inst *f = (sxf_inst *)comp;
    sxf_core *c;
    double dt, n;
    long m, i;
    int st;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!f) return fmi2Error;
    c = &f->c;
    if (c->phase != SXF_STEP) return SXF_ERR(f, "fmi2DoStep: only after fmi2ExitInitializationMode (and no error)");
    dt = c->p.dt;
    if (fabs(currentCommunicationPoint - (double)c->k * dt) > 1e-6 * dt)
        return SXF_ERR(f, "fmi2DoStep: currentCommunicationPoint = %.17g, but the FMU is at t = %.17g",
                       currentCommunicationPoint, (double)c->k * dt);
    n = communicationStepSize / dt;
    m = (long)llround(n);
    if (!(m >= 1) || fabs(n - (double)m) > 1e-6)
        return SXF_ERR(f, "fmi2DoStep: communicationStepSize = %.17g is not a whole multiple of dt = %.17g",
                       communicationStepSize, dt);
    for (i = 0; i < m; i++) {
        if (sxf_sample(f, "fmi2DoStep") != fmi2OK) return fmi2Error;
        st = sx_sim_advance(&c->sim);
        c->k++;
        c->held = 0;
        c->dirty = 1;
        if (st != SX_OK) {
            c->phase = SXF_ERROR;
            return SXF_ERR(f, "fmi2DoStep: step to t = %.17g: sx_sim_advance: %s", (double)c->k * dt, sx_strerror(st));
        }
        /* closed loop: the next sample's row at once, so that an error shows here */
        if (f->m->part == SXM_CLOSED_LOOP && (i + 1 < m) && sxf_sample(f, "fmi2DoStep") != fmi2OK) return fmi2Error;
    }
    if (f->m->part == SXM_CLOSED_LOOP && sxf_sample(f, "fmi2DoStep") != fmi2OK) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return SXF_ERR((sxf_inst *)c, "fmi2CancelStep: fmi2DoStep is synchronous");
}

static fmi2Status sxf_status(fmi2Component comp, const char *fn)
{
    return SXF_ERR((sxf_inst *)comp, "%s: fmi2DoStep is synchronous, there is no pending status", fn);
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{ (void)s; (void)value; return sxf_status(c, "fmi2GetStatus"); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    sxf_inst *f = (sxf_inst *)c;
    if (f && s == fmi2LastSuccessfulTime && value) {
        *value = (double)f->c.k * f->c.p.dt;
        return fmi2OK;
    }
    return sxf_status(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{ (void)s; (void)value; return sxf_status(c, "fmi2GetIntegerStatus"); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    sxf_inst *f = (sxf_inst *)c;
    if (f && s == fmi2Terminated && value) {
        *value = f->c.phase == SXF_ERROR ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return sxf_status(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{ (void)s; (void)value; return sxf_status(c, "fmi2GetStringStatus"); }
