/* A minimal FMI 2.0 co-simulation FMU in plain C (not pythonfmu), for testing that the master runs any FMU.
 *   x' = k u,  y = x   (exact over a step with u held);  parameter k [1/s], input u, output y.
 * Value references: 0 = u (input), 1 = y (output), 2 = k (parameter).
 * Built by tests/test_any_fmu.py with the FMI 2.0 headers that FMPy ships (fmpy/c-code). */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct { double u, x, k, t; const fmi2CallbackFunctions *cb; char name[64]; } Inst;

const char* fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char* fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) { return fmi2OK; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Inst *s;
    if (type != fmi2CoSimulation) return NULL;
    s = (Inst *)calloc(1, sizeof(Inst));
    if (!s) return NULL;
    s->k = 1.0;
    s->cb = cb;
    strncpy(s->name, name ? name : "", sizeof(s->name) - 1);
    return s;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0, fmi2Boolean stopDef,
                               fmi2Real t1) { ((Inst *)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *s = (Inst *)c;
    if (!(s->k == s->k)) {
        if (s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, s->name, fmi2Error, "logStatusError",
                                                  "k must be a number");
        return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { Inst *s = (Inst *)c; s->x = 0; s->u = 0; return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = s->u; else if (vr[i] == 1) v[i] = s->x; else if (vr[i] == 2) v[i] = s->k;
        else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Inst *s = (Inst *)c; size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) s->u = v[i]; else if (vr[i] == 2) s->k = v[i]; else return fmi2Error;
    }
    return fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior) {
    Inst *s = (Inst *)c;
    if (!(s->u == s->u)) {
        if (s->cb && s->cb->logger) s->cb->logger(s->cb->componentEnvironment, s->name, fmi2Error, "logStatusError",
                                                  "input u is not a number");
        return fmi2Error;
    }
    s->x += s->k * s->u * h;
    s->t = t + h;
    return fmi2OK;
}

/* the rest of the API: not supported, reported honestly */
#define NOTSUP return fmi2Error
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { NOTSUP; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { NOTSUP; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { NOTSUP; }
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { NOTSUP; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { NOTSUP; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { NOTSUP; }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate st) { NOTSUP; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate st, size_t *n) { NOTSUP; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate st, fmi2Byte b[], size_t n) { NOTSUP; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *st) { NOTSUP; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real d[]) { NOTSUP; }
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                       const fmi2Real v[]) { NOTSUP; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer o[],
                                        fmi2Real v[]) { NOTSUP; }
fmi2Status fmi2CancelStep(fmi2Component c) { NOTSUP; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { NOTSUP; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { NOTSUP; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { NOTSUP; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { NOTSUP; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { NOTSUP; }
