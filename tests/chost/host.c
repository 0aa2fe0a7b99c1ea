/* A minimal C host for the FMU binaries: load the library, instantiate, initialize and take 10 steps of 1 ms,
 * printing what the logger gets and each status. Exit 0 when every call returned fmi2OK, 1 when instantiation
 * failed, 2 when loading failed, 3 when a later call failed. Usage: host <binary.so> <guid> <resource URI>
 * [nologger] (nologger: the callbacks carry no logger).
 * Built by tests/test_host_cpp.py with the FMI 2.0 headers that FMPy ships (fmpy/c-code). */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String name, fmi2Status s, fmi2String cat, fmi2String msg, ...) {
    va_list ap;
    (void)e;
    va_start(ap, msg);
    printf("LOG %s [%d] %s: ", name ? name : "", (int)s, cat ? cat : "");
    vprintf(msg, ap);
    printf("\n");
    va_end(ap);
}

#define GET(name) name##TYPE *name = (name##TYPE *)dlsym(h, #name)

int main(int argc, char **argv) {
    void *h;
    fmi2Component c;
    fmi2CallbackFunctions cb = {logger, 0, 0, 0, 0};
    int k;
    if (argc != 4 && !(argc == 5 && strcmp(argv[4], "nologger") == 0)) return 4;
    if (argc == 5) cb.logger = NULL;
    h = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!h) {
        printf("dlopen failed: %s\n", dlerror());
        return 2;
    }
    {
        GET(fmi2Instantiate); GET(fmi2SetupExperiment); GET(fmi2EnterInitializationMode);
        GET(fmi2ExitInitializationMode); GET(fmi2DoStep); GET(fmi2FreeInstance);
        c = fmi2Instantiate("chost", fmi2CoSimulation, argv[2], argv[3], &cb, fmi2False, fmi2False);
        printf("instantiate: %s\n", c ? "ok" : "NULL");
        if (!c) return 1;
        if (fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 3;
        if (fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) return 3;
        for (k = 0; k < 10; k++) {
            fmi2Status s = fmi2DoStep(c, k * 1e-3, 1e-3, fmi2True);
            if (s != fmi2OK) {
                printf("doStep %d: status %d\n", k, (int)s);
                return 3;
            }
        }
        printf("10 steps: ok\n");
        fmi2FreeInstance(c);
        printf("doStep on a NULL instance: status %d\n", (int)fmi2DoStep(NULL, 0.0, 1e-3, fmi2True));
    }
    return 0;
}
