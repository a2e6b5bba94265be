/*
 * fmu_host.c - a minimal FMI 2.0 co-simulation importer written in plain C.
 *
 * It exists to check that a process which loaded a pythonfmu FMU from C (no Python
 * host around it) runs the FMU and then exits cleanly (return code 0).
 *
 * Usage:
 *   fmu_host <unzipped FMU dir> <modelIdentifier> <guid> <n_steps> <step_size> [value_reference]
 *
 * It dlopens <dir>/binaries/linux64/<modelIdentifier>.so, instantiates one
 * co-simulation slave with resourceLocation file://<dir>/resources, runs n_steps
 * doStep calls of step_size from t = 0, reads the Real with the given value reference
 * (default 0), prints "value_reference_<vr> = <value>", then terminates, frees,
 * dlcloses and returns 0.
 * Any fmi2 status other than fmi2OK or fmi2Warning prints a message and returns 2;
 * bad arguments return 1, a library that cannot be loaded or lacks a function returns 3.
 *
 * The FMI 2.0 types below are written from the FMI 2.0 standard (the few needed here);
 * no header is copied. Build: gcc -std=c99 -O1 -o fmu_host fmu_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 2.0 types (FMI 2.0 standard, section 2.1) ------------------------------- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char *fmi2String;

#define fmi2True 1
#define fmi2False 0

typedef enum {
    fmi2OK = 0,
    fmi2Warning = 1,
    fmi2Discard = 2,
    fmi2Error = 3,
    fmi2Fatal = 4,
    fmi2Pending = 5
} fmi2Status;

typedef enum { fmi2ModelExchange = 0, fmi2CoSimulation = 1 } fmi2Type;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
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

typedef fmi2Component (*fmi2InstantiateTYPE)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                             const fmi2CallbackFunctions *, fmi2Boolean,
                                             fmi2Boolean);
typedef fmi2Status (*fmi2SetupExperimentTYPE)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                              fmi2Boolean, fmi2Real);
typedef fmi2Status (*fmi2ComponentOnlyTYPE)(fmi2Component);
typedef fmi2Status (*fmi2DoStepTYPE)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*fmi2GetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                      fmi2Real[]);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);

/* ---- host --------------------------------------------------------------------------- */

static const char *status_name(fmi2Status s)
{
    switch (s) {
    case fmi2OK: return "fmi2OK";
    case fmi2Warning: return "fmi2Warning";
    case fmi2Discard: return "fmi2Discard";
    case fmi2Error: return "fmi2Error";
    case fmi2Fatal: return "fmi2Fatal";
    case fmi2Pending: return "fmi2Pending";
    default: return "unknown fmi2Status";
    }
}

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    fprintf(stderr, "[%s] %s %s: ", instance ? instance : "?", status_name(status),
            category ? category : "");
    va_start(args, message);
    if (message) vfprintf(stderr, message, args);
    va_end(args);
    fputc('\n', stderr);
}

/* Resolve one fmi2 function or report it; returns NULL when missing. */
static void *resolve(void *lib, const char *name)
{
    void *f;
    dlerror();
    f = dlsym(lib, name);
    if (f == NULL) fprintf(stderr, "fmu_host: the FMU binary lacks %s: %s\n", name, dlerror());
    return f;
}

/* OK and Warning go on; anything else is reported and ends the run. */
static int check(const char *call, fmi2Status s)
{
    if (s == fmi2OK || s == fmi2Warning) return 0;
    fprintf(stderr, "fmu_host: %s returned %s (%d)\n", call, status_name(s), (int)s);
    return 1;
}

/* "file://" followed by the absolute path; spaces become %20 (the only escape that
 * pythonfmu 0.7.0 decodes). */
static char *file_uri(const char *dir)
{
    size_t n = strlen(dir), i, j = 0;
    char *uri = malloc(7 + 3 * n + sizeof("/resources"));
    if (uri == NULL) return NULL;
    memcpy(uri, "file://", 7);
    j = 7;
    for (i = 0; i < n; i++) {
        if (dir[i] == ' ') { memcpy(uri + j, "%20", 3); j += 3; }
        else uri[j++] = dir[i];
    }
    strcpy(uri + j, "/resources");
    return uri;
}

int main(int argc, char **argv)
{
    const char *dir, *id, *guid;
    char *end, *so_path, *uri, *abs_dir;
    long n_steps, k;
    double h, t = 0.0, value = 0.0;
    void *lib;
    fmi2Component c;
    fmi2ValueReference vr0 = 0;
    fmi2CallbackFunctions callbacks;
    int rc = 0;

    fmi2InstantiateTYPE instantiate;
    fmi2SetupExperimentTYPE setup_experiment;
    fmi2ComponentOnlyTYPE enter_init, exit_init, terminate;
    fmi2DoStepTYPE do_step;
    fmi2GetRealTYPE get_real;
    fmi2FreeInstanceTYPE free_instance;

    if (argc != 6 && argc != 7) {
        fprintf(stderr, "usage: %s <unzipped FMU dir> <modelIdentifier> <guid> <n_steps> <step_size> [value_reference]\n",
                argv[0]);
        return 1;
    }
    id = argv[2];
    guid = argv[3];
    errno = 0;
    n_steps = strtol(argv[4], &end, 10);
    if (errno || *end || n_steps < 0) { fprintf(stderr, "fmu_host: bad n_steps '%s'\n", argv[4]); return 1; }
    h = strtod(argv[5], &end);
    if (*end || !(h > 0.0)) { fprintf(stderr, "fmu_host: bad step_size '%s'\n", argv[5]); return 1; }
    if (argc == 7) {
        long vr = strtol(argv[6], &end, 10);
        if (errno || *end || vr < 0) { fprintf(stderr, "fmu_host: bad value_reference '%s'\n", argv[6]); return 1; }
        vr0 = (fmi2ValueReference)vr;
    }

    abs_dir = realpath(argv[1], NULL);
    if (abs_dir == NULL) { fprintf(stderr, "fmu_host: no such directory '%s'\n", argv[1]); return 1; }
    dir = abs_dir;

    so_path = malloc(strlen(dir) + strlen(id) + sizeof("/binaries/linux64/.so"));
    uri = file_uri(dir);
    if (so_path == NULL || uri == NULL) { fprintf(stderr, "fmu_host: out of memory\n"); return 1; }
    sprintf(so_path, "%s/binaries/linux64/%s.so", dir, id);

    lib = dlopen(so_path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) { fprintf(stderr, "fmu_host: cannot load %s: %s\n", so_path, dlerror()); return 3; }

    instantiate = (fmi2InstantiateTYPE)resolve(lib, "fmi2Instantiate");
    setup_experiment = (fmi2SetupExperimentTYPE)resolve(lib, "fmi2SetupExperiment");
    enter_init = (fmi2ComponentOnlyTYPE)resolve(lib, "fmi2EnterInitializationMode");
    exit_init = (fmi2ComponentOnlyTYPE)resolve(lib, "fmi2ExitInitializationMode");
    do_step = (fmi2DoStepTYPE)resolve(lib, "fmi2DoStep");
    get_real = (fmi2GetRealTYPE)resolve(lib, "fmi2GetReal");
    terminate = (fmi2ComponentOnlyTYPE)resolve(lib, "fmi2Terminate");
    free_instance = (fmi2FreeInstanceTYPE)resolve(lib, "fmi2FreeInstance");
    if (!instantiate || !setup_experiment || !enter_init || !exit_init || !do_step || !get_real ||
        !terminate || !free_instance) {
        return 3;
    }

    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;

    c = instantiate("fmu_host", fmi2CoSimulation, guid, uri, &callbacks, fmi2False, fmi2False);
    if (c == NULL) { fprintf(stderr, "fmu_host: fmi2Instantiate returned NULL\n"); return 2; }

    if (check("fmi2SetupExperiment", setup_experiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0)) ||
        check("fmi2EnterInitializationMode", enter_init(c)) ||
        check("fmi2ExitInitializationMode", exit_init(c))) {
        return 2;
    }
    for (k = 0; k < n_steps; k++) {
        if (check("fmi2DoStep", do_step(c, t, h, fmi2True))) return 2;
        t = (double)(k + 1) * h;
    }
    if (check("fmi2GetReal", get_real(c, &vr0, 1, &value))) return 2;
    printf("value_reference_%u = %.17g\n", (unsigned)vr0, value);
    fflush(stdout);

    if (check("fmi2Terminate", terminate(c))) rc = 2;
    free_instance(c);
    if (dlclose(lib) != 0) fprintf(stderr, "fmu_host: dlclose: %s\n", dlerror());
    free(so_path);
    free(uri);
    free(abs_dir);
    return rc;
}
