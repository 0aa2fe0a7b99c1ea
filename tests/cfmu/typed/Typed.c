/* A plain C FMI 2.0 co-simulation FMU with inputs and outputs of all five types, for the master's tests
 * (tests/test_any_fmu_types.py builds it several times with -DMODEL_IDENTIFIER=<name>, one model description
 * each: all dependencies declared, none declared, instantiable once per process).
 *
 * Real:    r_in (vr 0, input)  r_out = gain r_in + bias (vr 1, feedthrough)  gain (2) bias (3)
 *          r_state (vr 4, output, x' = r_in: exact over a step for the input's ramp from fmi2SetRealInputDerivatives)
 *          x0 (5, start of r_state)  stop_at (6, > 0: the FMU ends the run there: fmi2Discard + terminated)
 *          fail_at (7, > 0: fmi2Discard without terminated there)
 * Integer: i_in (0, input)  i_out = i_in + steps done (1)  e_in (3, Enumeration input)  e_out = e_in (4)
 * Boolean: b_in (0, input)  b_out = not b_in (1)
 * String:  s_in (0, input)  s_out = s_in "/" i_in (1) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    double r[8], du, t;
    int i[5], b[2], steps, terminated;
    double last_ok;
    char s_in[128], s_out[160], name[64];
    const fmi2CallbackFunctions *cb;
} Inst;

static void say(Inst *s, fmi2Status st, const char *msg) {
    if (s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, s->name, st, "log", msg);
}
static void outputs(Inst *s) {
    s->r[1] = s->r[2] * s->r[0] + s->r[3];
    s->i[1] = s->i[0] + s->steps;
    s->i[4] = s->i[3];
    s->b[1] = !s->b[0];
    snprintf(s->s_out, sizeof s->s_out, "%s/%d", s->s_in, s->i[0]);
}

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Inst *s;
    if (type != fmi2CoSimulation) return NULL;
    s = (Inst *)calloc(1, sizeof(Inst));
    if (!s) return NULL;
    s->r[2] = 1.0;
    s->i[3] = s->i[4] = 1;
    s->cb = cb;
    strncpy(s->name, name ? name : "", sizeof(s->name) - 1);
    outputs(s);
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real t1) { ((Inst *)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *s = (Inst *)c;
    s->r[4] = s->r[5];
    outputs(s);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] > 7) return fmi2Error; v[k] = s->r[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] > 7 || vr[k] == 1 || vr[k] == 4) return fmi2Error;
        s->r[vr[k]] = v[k];
        if (vr[k] == 5) s->r[4] = v[k];
    }
    outputs(s);
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] > 4 || vr[k] == 2) return fmi2Error; v[k] = s->i[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] != 0 && vr[k] != 3) return fmi2Error;
        if (vr[k] == 3 && (v[k] < 1 || v[k] > 3)) { say(s, fmi2Error, "e_in must be 1, 2 or 3"); return fmi2Error; }
        s->i[vr[k]] = v[k];
    }
    outputs(s);
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] > 1) return fmi2Error; v[k] = s->b[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] != 0) return fmi2Error; s->b[0] = v[k] ? 1 : 0; }
    outputs(s);
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] > 1) return fmi2Error; v[k] = vr[k] ? s->s_out : s->s_in; }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) {
        if (vr[k] != 0) return fmi2Error;
        strncpy(s->s_in, v[k] ? v[k] : "", sizeof s->s_in - 1);
    }
    outputs(s);
    return fmi2OK;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                       const fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t k;
    for (k = 0; k < n; k++) { if (vr[k] != 0 || o[k] != 1) return fmi2Error; s->du = v[k]; }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Inst *s = (Inst *)c;
    double stop = s->r[6], fail = s->r[7], dt = h;
    if (s->terminated) return fmi2Error;
    if (fail > 0 && t + h > fail + 1e-12) { say(s, fmi2Warning, "cannot step past fail_at"); return fmi2Discard; }
    if (stop > 0 && t + h > stop + 1e-12) dt = stop - t;
    s->r[4] += s->r[0] * dt + 0.5 * s->du * dt * dt;
    s->t = t + dt;
    s->last_ok = s->t;
    s->steps++;
    outputs(s);
    if (dt < h) { s->terminated = 1; say(s, fmi2OK, "reached stop_at: the FMU ends the run"); return fmi2Discard; }
    return fmi2OK;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Error;
    *v = ((Inst *)c)->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Error;
    *v = ((Inst *)c)->last_ok;
    return fmi2OK;
}

#define NOTSUP return fmi2Error
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { NOTSUP; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) { NOTSUP; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) { NOTSUP; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real d[]) { NOTSUP; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                        fmi2Real v[]) { NOTSUP; }
fmi2Status fmi2CancelStep(fmi2Component c) { NOTSUP; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { NOTSUP; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { NOTSUP; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { NOTSUP; }
