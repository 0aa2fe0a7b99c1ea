/* drillsim status adapter: the binary of each drillsim FMU on Linux, in front of pythonfmu's.
 *
 * Why: pythonfmu 0.7 returns fmi2Fatal for every Python exception and fmi2Discard for a failed doStep, and it
 * forwards log messages to the host only while debug logging is on.  FMI 2.0 keeps fmi2Fatal for "the model
 * computations of all instances are corrupted"; an invalid parameter or a NaN input is an fmi2Error of one
 * instance, and its message must reach the host whether or not debug logging is on.
 *
 * What: this library is binaries/linux64/<modelIdentifier>.so.  At the first fmi2Instantiate it loads
 * pythonfmu's library from beside itself (<modelIdentifier>_pythonfmu.so) and forwards every FMI call to it
 * unchanged, with these exceptions:
 *   1. a call during which the slave logged with category "logStatusError" returns fmi2Error.  That log line is
 *      how drillsim's slaves fail a call (naming the variable, the rule and the value): they do not raise,
 *      because pythonfmu 0.7's path for a Python exception corrupts the host's heap after a few calls.  Should
 *      a slave raise after logging its error, pythonfmu's generic "Fatal py exception encountered" line is
 *      dropped and the call still returns fmi2Error;
 *   2. pythonfmu always gets debug logging on; this adapter filters instead: messages of status fmi2Warning or
 *      worse always reach the host, the others only while the host has debug logging on (and, when it named
 *      categories in fmi2SetDebugLogging, only those categories);
 *   3. a '%' in a message is doubled before it reaches the host, which may treat the message as a format;
 *   4. fmi2Instantiate first checks that pythonfmu's library, resources/slavemodule.txt and the slave script it
 *      names exist (pythonfmu 0.7 crashes the host without them) and returns NULL with a message naming the
 *      missing file; a slave that fails to load (a syntax error, an exception at import) is an fmi2Error of
 *      this instantiation, not fmi2Fatal, and ends with a line naming the script;
 *   5. fmi2SetRealInputDerivatives, which pythonfmu 0.7 does not support, is answered here when the FMU ships
 *      resources/drillsim_input_derivatives.txt (written by build.py; one line per Real input: its value
 *      reference, the value reference of its derivative slot, the local der_<input>, or -1 for none, and its
 *      name): each order-1 derivative is forwarded as fmi2SetReal on the input's slot, all in one call. An order
 *      other than 1, an input without a slot or a value reference that is no Real input fails the whole call
 *      (fmi2Error, nothing set) with a message naming it. A host's own fmi2SetReal on a slot is refused (the
 *      slots are locals: only this call sets them). Without that file the call goes to pythonfmu, which
 *      refuses it.
 * The adapter's own messages and every forwarded message of status fmi2Error or worse go to stderr when the
 * host gives no logger.
 * Every other status, value and state passes through untouched.  pythonfmu's library is never unloaded
 * (pythonfmu 0.7 cannot be unloaded and loaded again in one process safely): this library pins itself and
 * the one it loads.  At exit, pythonfmu 0.7 releases its shared interpreter state twice (a static destructor,
 * then its library destructor on the destroyed object), which corrupts the heap ("corrupted double-linked
 * list"); an exit handler of ours, which runs before that static destructor, releases it once through
 * pythonfmu's own finalizePythonInterpreter, and both later releases find nothing left to release.
 */
#include <ctype.h>
#include <dlfcn.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

/* The FMI 2.0 co-simulation functions pythonfmu exports, in the order of the standard. */
#define DRILLSIM_FORWARDED(X) \
    X(fmi2SetDebugLogging) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) \
    X(fmi2SetReal) X(fmi2SetInteger) X(fmi2SetBoolean) X(fmi2SetString) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) \
    X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) \
    X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

static struct {
    void *lib;
#define DRILLSIM_SLOT(name) name##TYPE *name;
    DRILLSIM_FORWARDED(DRILLSIM_SLOT)
#undef DRILLSIM_SLOT
} inner;

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;  /* what the host gave us */
    fmi2CallbackFunctions own;   /* what pythonfmu gets (it keeps the pointer for the instance's life) */
    int debug;                   /* host has debug logging on */
    size_t n_categories;         /* host's category filter (0: all) */
    char **categories;
    int flagged;                 /* the slave logged a logStatusError during the current call */
    int instantiating;           /* inside pythonfmu's fmi2Instantiate: its fmi2Fatal is this instance's error */
    char *name;                  /* the instance name (for the adapter's own messages) */
    size_t n_der;                /* Real inputs listed in drillsim_input_derivatives.txt (0: none, or no file) */
    fmi2ValueReference *der_in;  /* each input's value reference, */
    long *der_slot;              /* its derivative slot's (-1: none) */
    char **der_name;             /* and its name */
} Adapter;

static const char *FATAL_PY = "Fatal py exception encountered";

typedef void finalize_fn(void);
static finalize_fn *inner_finalize;              /* pythonfmu's finalizePythonInterpreter */
static void release_python_state(void) {
    if (inner_finalize) inner_finalize();
}

/* Load pythonfmu's library from beside this one; NULL on success, else why not (static buffer). Called once
 * (pthread_once: hosts such as libcosim instantiate from several threads). */
static const char *load_inner(void) {
    static char why[8192];            /* room for the path (< 4096) and the loader's message */
    Dl_info info;
    char path[4096];
    const char *slash, *dot;
    size_t stem;
    if (!dladdr((void *)&fmi2Instantiate, &info) || !info.dli_fname) return "drillsim adapter: dladdr failed";
    slash = strrchr(info.dli_fname, '/');
    dot = strrchr(info.dli_fname, '.');
    stem = (dot && (!slash || dot > slash)) ? (size_t)(dot - info.dli_fname) : strlen(info.dli_fname);
    if (stem + 32 > sizeof path) return "drillsim adapter: library path too long";
    memcpy(path, info.dli_fname, stem);
    strcpy(path + stem, "_pythonfmu.so");
    if (access(path, F_OK) != 0) {
        snprintf(why, sizeof why, "drillsim adapter: pythonfmu's library %s is missing (the FMU is incomplete: "
                 "its binaries/linux64 folder must hold it beside %s)", path, info.dli_fname);
        return why;
    }
    inner.lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!inner.lib) {
        const char *err = dlerror();
        int no_python = err && strstr(err, "undefined symbol: _Py") != NULL;
        snprintf(why, sizeof why, "drillsim adapter: cannot load pythonfmu's library %s: %s%s", path,
                 err ? err : "unknown error",
                 no_python ? " (libpython is not loaded in this process: a C/C++ host needs LD_PRELOAD=<libpython>"
                             " and PYTHONHOME/PYTHONPATH of a Python with numpy and scipy; `drillsim host-env` "
                             "prints them)" : "");
        return why;
    }
#define DRILLSIM_LOAD(name) \
    inner.name = (name##TYPE *)dlsym(inner.lib, #name); \
    if (!inner.name) { snprintf(why, sizeof why, "drillsim adapter: %s has no %s", path, #name); return why; }
    DRILLSIM_FORWARDED(DRILLSIM_LOAD)
#undef DRILLSIM_LOAD
    /* pin this library: a host's dlclose must not run the exit handler below while pythonfmu stays loaded */
    dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
    inner_finalize = (finalize_fn *)dlsym(inner.lib, "finalizePythonInterpreter");
    if (inner_finalize) atexit(release_python_state);   /* registered after pythonfmu's statics: runs first */
    return NULL;
}

static pthread_once_t load_once = PTHREAD_ONCE_INIT;
static const char *load_error;
static void load_inner_once(void) { load_error = load_inner(); }

static int wanted(const Adapter *a, fmi2Status status, fmi2String category) {
    size_t i;
    if (status >= fmi2Warning && status != fmi2Pending) return 1;
    if (!a->debug) return 0;
    if (a->n_categories == 0) return 1;
    for (i = 0; i < a->n_categories; i++)
        if (category && strcmp(category, a->categories[i]) == 0) return 1;
    return 0;
}

/* Hand a finished message to a host logger, which may treat it as a format: any '%' doubled. */
static void emit(const fmi2CallbackFunctions *cb, fmi2String name, fmi2Status status, fmi2String category,
                 const char *message) {
    const char *p;
    char *escaped, *q;
    size_t n = 0;
    if (!message) message = "";
    if (!cb || !cb->logger) {                     /* no logger: an error must still be seen */
        if (status >= fmi2Error && status != fmi2Pending)
            fprintf(stderr, "[%s] %s: %s\n", status == fmi2Fatal ? "FATAL" : "ERROR", name ? name : "", message);
        return;
    }
    for (p = message; *p; p++) n += (*p == '%');
    if (n == 0) {
        cb->logger(cb->componentEnvironment, name, status, category, message);
        return;
    }
    escaped = (char *)malloc(strlen(message) + n + 1);
    if (!escaped) return;
    for (p = message, q = escaped; *p; p++) {
        *q++ = *p;
        if (*p == '%') *q++ = '%';
    }
    *q = '\0';
    cb->logger(cb->componentEnvironment, name, status, category, escaped);
    free(escaped);
}

/* pythonfmu passes each message as the format with no arguments. */
static void adapter_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                           fmi2String message, ...) {
    Adapter *a = (Adapter *)env;
    if (!a) return;
    if (category && strcmp(category, "logStatusError") == 0) a->flagged = 1;
    if (a->flagged && status == fmi2Fatal && message && strncmp(message, FATAL_PY, strlen(FATAL_PY)) == 0)
        return;                                   /* replaced by the slave's own message and fmi2Error */
    if (!wanted(a, status, category)) return;
    if ((a->flagged || a->instantiating) && status == fmi2Fatal) status = fmi2Error;
    emit(&a->host, name, status, category, message);
}

static fmi2Status finish(Adapter *a, fmi2Status s) {
    if (a->flagged) s = fmi2Error;                  /* also when the slave raised after logging (fmi2Fatal) */
    a->flagged = 0;
    return s;
}

#define A ((Adapter *)c)

/* The local path of a file URI (file:///p, file://localhost/p, file:/p; a plain path as it is), percent-decoded,
 * without a trailing '/'; 0 when it does not fit. */
static int resource_path(const char *uri, char *out, size_t n) {
    const char *p = uri;
    size_t k = 0;
    if (strncmp(uri, "file://localhost/", 17) == 0) p = uri + 16;
    else if (strncmp(uri, "file:///", 8) == 0) p = uri + 7;
    else if (strncmp(uri, "file:/", 6) == 0) p = uri + 5;
    for (; *p && k + 1 < n; p++) {
        if (p[0] == '%' && isxdigit((unsigned char)p[1]) && isxdigit((unsigned char)p[2])) {
            char hex[3] = {p[1], p[2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    if (*p) return 0;
    out[k] = '\0';
    while (k > 1 && out[k - 1] == '/') out[--k] = '\0';
    return 1;
}

/* What pythonfmu 0.7 needs in resources/ and crashes the host without: slavemodule.txt and the slave script it
 * names. NULL when both are there (``script`` then holds the script's path), else why not (in ``why``). */
static const char *check_resources(fmi2String resources, char *script, size_t n, char *why, size_t nwhy) {
    char dir[4096], file[4096 + 32], module[512];
    FILE *f;
    size_t len;
    if (!resources || !*resources) return "drillsim adapter: the host gave no fmuResourceLocation (the slave "
                                          "script is in the FMU's resources folder)";
    if (!resource_path(resources, dir, sizeof dir)) return "drillsim adapter: fmuResourceLocation too long";
    snprintf(file, sizeof file, "%s/slavemodule.txt", dir);
    f = fopen(file, "r");
    if (!f) {
        snprintf(why, nwhy, "drillsim adapter: %s is missing (it names the slave script; the FMU is incomplete)",
                 file);
        return why;
    }
    module[0] = '\0';
    if (!fgets(module, sizeof module, f)) module[0] = '\0';
    fclose(f);
    len = strcspn(module, "\r\n");
    module[len] = '\0';
    if (len == 0) {
        snprintf(why, nwhy, "drillsim adapter: %s names no slave script", file);
        return why;
    }
    snprintf(script, n, "%s/%s.py", dir, module);
    if (access(script, R_OK) != 0) {
        snprintf(why, nwhy, "drillsim adapter: the slave script %s is missing (named in %s; the FMU is "
                 "incomplete)", script, file);
        return why;
    }
    return NULL;
}

/* Read resources/drillsim_input_derivatives.txt into the instance (see the header, 5); a missing file leaves
 * n_der 0. Returns 0 when the file is there but cannot be read whole. */
static int load_derivatives(Adapter *a, fmi2String resources) {
    char dir[4096], file[4096 + 40], line[600], nm[512];
    unsigned long vr;
    long slot;
    size_t cap = 0;
    FILE *f;
    if (!resources || !resource_path(resources, dir, sizeof dir)) return 1;
    snprintf(file, sizeof file, "%s/drillsim_input_derivatives.txt", dir);
    f = fopen(file, "r");
    if (!f) return 1;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        if (sscanf(line, "%lu %ld %511s", &vr, &slot, nm) != 3) { fclose(f); return 0; }
        if (a->n_der == cap) {
            size_t c2 = cap ? 2 * cap : 8;
            fmi2ValueReference *v2 = (fmi2ValueReference *)realloc(a->der_in, c2 * sizeof *v2);
            long *s2;
            char **n2;
            if (!v2) { fclose(f); return 0; }
            a->der_in = v2;
            s2 = (long *)realloc(a->der_slot, c2 * sizeof *s2);
            if (!s2) { fclose(f); return 0; }
            a->der_slot = s2;
            n2 = (char **)realloc(a->der_name, c2 * sizeof *n2);
            if (!n2) { fclose(f); return 0; }
            a->der_name = n2;
            cap = c2;
        }
        a->der_in[a->n_der] = (fmi2ValueReference)vr;
        a->der_slot[a->n_der] = slot;
        a->der_name[a->n_der] = strdup(nm);
        if (!a->der_name[a->n_der]) { fclose(f); return 0; }
        a->n_der++;
    }
    fclose(f);
    return 1;
}

static void free_derivatives(Adapter *a) {
    size_t i;
    for (i = 0; i < a->n_der; i++) free(a->der_name[i]);
    free(a->der_in);
    free(a->der_slot);
    free(a->der_name);
    a->der_in = NULL;
    a->der_slot = NULL;
    a->der_name = NULL;
    a->n_der = 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Adapter *a;
    const char *why;
    char why_buf[8192 + 64];
    char script[4096 + 600];
    pthread_once(&load_once, load_inner_once);
    why = load_error;
    if (!why) why = check_resources(resources, script, sizeof script, why_buf, sizeof why_buf);
    if (why) {
        emit(functions, name, fmi2Error, "logStatusError", why);
        return NULL;
    }
    a = (Adapter *)calloc(1, sizeof *a);
    if (!a) return NULL;
    if (functions) a->host = *functions;
    a->own = a->host;
    a->own.logger = adapter_logger;
    a->own.componentEnvironment = a;
    a->debug = loggingOn == fmi2True;
    a->name = strdup(name ? name : "");
    if (!a->name || !load_derivatives(a, resources)) {
        emit(functions, name, fmi2Error, "logStatusError", "drillsim adapter: cannot read "
             "resources/drillsim_input_derivatives.txt (out of memory, or a line is not '<input vr> <slot vr> "
             "<name>')");
        free_derivatives(a);
        free(a->name);
        free(a);
        return NULL;
    }
    a->instantiating = 1;
    a->inner = inner.fmi2Instantiate(name, type, guid, resources, &a->own, visible, fmi2True);
    a->instantiating = 0;
    if (!a->inner) {
        char msg[sizeof script + 160];
        snprintf(msg, sizeof msg, "drillsim adapter: pythonfmu could not load the slave %s (the message before "
                 "says why)", script);
        emit(functions, name, fmi2Error, "logStatusError", msg);
        free_derivatives(a);
        free(a->name);
        free(a);
        return NULL;
    }
    return a;
}

static void free_categories(Adapter *a) {
    size_t i;
    for (i = 0; i < a->n_categories; i++) free(a->categories[i]);
    free(a->categories);
    a->categories = NULL;
    a->n_categories = 0;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    inner.fmi2FreeInstance(A->inner);
    free_categories(A);
    free_derivatives(A);
    free(A->name);
    free(A);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[]) {
    size_t i;
    if (!c) return fmi2Error;
    free_categories(A);
    A->debug = loggingOn == fmi2True;
    if (A->debug && n > 0 && categories) {
        A->categories = (char **)calloc(n, sizeof(char *));
        if (!A->categories) return fmi2Error;
        for (i = 0; i < n; i++) {
            A->categories[i] = strdup(categories[i] ? categories[i] : "");
            if (!A->categories[i]) return fmi2Error;
            A->n_categories = i + 1;
        }
    }
    return inner.fmi2SetDebugLogging(A->inner, fmi2True, 0, NULL);   /* the adapter filters */
}

/* Forward a call; the status rule of the header applies to every one. A NULL instance is an error, not a
 * crash (there is no instance, hence no logger, to say more). */
#define DRILLSIM_CALL(expr) do { if (!c) return fmi2Error; A->flagged = 0; return finish(A, (expr)); } while (0)

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDefined, fmi2Real t1) {
    DRILLSIM_CALL(inner.fmi2SetupExperiment(A->inner, tolDefined, tol, t0, stopDefined, t1));
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { DRILLSIM_CALL(inner.fmi2EnterInitializationMode(A->inner)); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { DRILLSIM_CALL(inner.fmi2ExitInitializationMode(A->inner)); }
fmi2Status fmi2Terminate(fmi2Component c) { DRILLSIM_CALL(inner.fmi2Terminate(A->inner)); }
fmi2Status fmi2Reset(fmi2Component c) { DRILLSIM_CALL(inner.fmi2Reset(A->inner)); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    DRILLSIM_CALL(inner.fmi2GetReal(A->inner, vr, n, v));
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    DRILLSIM_CALL(inner.fmi2GetInteger(A->inner, vr, n, v));
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    DRILLSIM_CALL(inner.fmi2GetBoolean(A->inner, vr, n, v));
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    DRILLSIM_CALL(inner.fmi2GetString(A->inner, vr, n, v));
}
/* The adapter's own refusal of a call: an fmi2Error with its message, always passed to the host. */
static fmi2Status refuse(Adapter *a, const char *message) {
    emit(&a->host, a->name, fmi2Error, "logStatusError", message);
    return fmi2Error;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    if (c && A->n_der) {                             /* a derivative slot is set by the call below only */
        size_t i, k;
        for (i = 0; i < n; i++)
            for (k = 0; k < A->n_der; k++)
                if (A->der_slot[k] >= 0 && (fmi2ValueReference)A->der_slot[k] == vr[i]) {
                    char msg[700];
                    snprintf(msg, sizeof msg, "fmi2SetReal: value reference %u is der_%s, the local variable "
                             "that holds the derivative of input %s; it is set only by "
                             "fmi2SetRealInputDerivatives", vr[i], A->der_name[k], A->der_name[k]);
                    return refuse(A, msg);
                }
    }
    DRILLSIM_CALL(inner.fmi2SetReal(A->inner, vr, n, v));
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    DRILLSIM_CALL(inner.fmi2SetInteger(A->inner, vr, n, v));
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    DRILLSIM_CALL(inner.fmi2SetBoolean(A->inner, vr, n, v));
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    DRILLSIM_CALL(inner.fmi2SetString(A->inner, vr, n, v));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { DRILLSIM_CALL(inner.fmi2GetFMUstate(A->inner, s)); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { DRILLSIM_CALL(inner.fmi2SetFMUstate(A->inner, s)); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { DRILLSIM_CALL(inner.fmi2FreeFMUstate(A->inner, s)); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    DRILLSIM_CALL(inner.fmi2SerializedFMUstateSize(A->inner, s, size));
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size) {
    DRILLSIM_CALL(inner.fmi2SerializeFMUstate(A->inner, s, bytes, size));
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s) {
    DRILLSIM_CALL(inner.fmi2DeSerializeFMUstate(A->inner, bytes, size, s));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real du[],
                                        fmi2Real dz[]) {
    DRILLSIM_CALL(inner.fmi2GetDirectionalDerivative(A->inner, u, nu, z, nz, du, dz));
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real v[]) {
    fmi2ValueReference small[16], *slots;
    size_t i, k;
    char msg[900];
    fmi2Status st;
    if (!c) return fmi2Error;
    if (!A->n_der) DRILLSIM_CALL(inner.fmi2SetRealInputDerivatives(A->inner, vr, n, order, v));
    if (n == 0) return fmi2OK;
    if (!vr || !order || !v) return refuse(A, "fmi2SetRealInputDerivatives: a NULL array");
    slots = n <= 16 ? small : (fmi2ValueReference *)malloc(n * sizeof *slots);
    if (!slots) return refuse(A, "fmi2SetRealInputDerivatives: out of memory");
    for (i = 0; i < n; i++) {
        for (k = 0; k < A->n_der && A->der_in[k] != vr[i]; k++) {}
        if (k == A->n_der) {
            snprintf(msg, sizeof msg, "fmi2SetRealInputDerivatives: value reference %u is not a Real input of "
                     "this FMU; nothing set", vr[i]);
            break;
        }
        if (A->der_slot[k] < 0) {
            snprintf(msg, sizeof msg, "fmi2SetRealInputDerivatives: input %s (value reference %u) takes no "
                     "derivative (it has no der_%s); nothing set", A->der_name[k], vr[i], A->der_name[k]);
            break;
        }
        if (order[i] != 1) {
            snprintf(msg, sizeof msg, "fmi2SetRealInputDerivatives: order %d for input %s (value reference %u): "
                     "this FMU takes first derivatives only (order 1); nothing set", (int)order[i],
                     A->der_name[k], vr[i]);
            break;
        }
        slots[i] = (fmi2ValueReference)A->der_slot[k];
    }
    if (i < n) {
        if (slots != small) free(slots);
        return refuse(A, msg);
    }
    A->flagged = 0;
    st = finish(A, inner.fmi2SetReal(A->inner, slots, n, v));
    if (slots != small) free(slots);
    return st;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real v[]) {
    DRILLSIM_CALL(inner.fmi2GetRealOutputDerivatives(A->inner, vr, n, order, v));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    DRILLSIM_CALL(inner.fmi2DoStep(A->inner, t, h, noSetPrior));
}
fmi2Status fmi2CancelStep(fmi2Component c) { DRILLSIM_CALL(inner.fmi2CancelStep(A->inner)); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    DRILLSIM_CALL(inner.fmi2GetStatus(A->inner, k, v));
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    DRILLSIM_CALL(inner.fmi2GetRealStatus(A->inner, k, v));
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    DRILLSIM_CALL(inner.fmi2GetIntegerStatus(A->inner, k, v));
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    DRILLSIM_CALL(inner.fmi2GetBooleanStatus(A->inner, k, v));
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    DRILLSIM_CALL(inner.fmi2GetStringStatus(A->inner, k, v));
}
