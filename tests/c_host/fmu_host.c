/*
 * fmu_host.c - a small FMI 2.0 co-simulation importer written in plain C.
 *
 * It checks what a C/C++ master sees of the project's pythonfmu FMUs (no Python host
 * around them): loading, several instances of several FMUs in one process, inputs,
 * outputs, FMU state (get/set, serialize/deserialize) and a clean exit (return code 0).
 *
 * Usage (the form the tests use):
 *
 *   fmu_host [options] --fmu DIR [--set NAME=V[,V2..]]... [--get NAME[,NAME..]]... [--fmu DIR ...]
 *
 *   DIR            an unzipped FMU; modelIdentifier, guid and value references are read
 *                  from DIR/modelDescription.xml (a plain text scan, enough for pythonfmu's XML)
 *   --set N=V      set the Real N (name or value reference) to V on every instance after
 *                  fmi2SetupExperiment, before fmi2EnterInitializationMode (as fmpy does
 *                  with start values); N=V1,V2 gives instance 1 V1 and instance 2 V2
 *   --get N,M      Reals printed at the end (and compared in the state check)
 *   --steps N      communication steps (default 40), all instances in lockstep;
 *                  step k goes from t = k*h to (k+1)*h
 *   --step H       communication step size [s] (default 0.05)
 *   --instances K  instances of each FMU (default 2, at most 8)
 *   --state-at K   after K steps: fmi2GetFMUstate, fmi2SerializeFMUstate and
 *                  fmi2DeSerializeFMUstate, run --rerun steps ahead, fmi2SetFMUstate and
 *                  run them again, then from the deserialized state again: every --get
 *                  value after every step must be bit-identical (default N/2; -1: no check)
 *   --rerun R      steps of the state check (default min(10, N - K))
 *   --log          loggingOn = fmi2True (the FMU's messages go to stderr)
 *   --lazy         dlopen with RTLD_LAZY (as the Reference FMUs' fmusim) instead of RTLD_NOW
 *
 * Output (stdout): for every FMU and instance "<modelIdentifier>_<i>.<name> = <%.17g>"
 * per --get value after the last step, and one line per state check, e.g.
 * "GallopingLine_1: fmi2SetFMUstate: 10 steps x 3 values re-run bit-identical".
 *
 * Legacy form (one instance, no state check, used by tests/exit_helpers.py):
 *
 *   fmu_host <unzipped FMU dir> <modelIdentifier> <guid> <n_steps> <step_size> [value_reference]
 *
 * prints "value_reference_<vr> = <%.17g>" (default vr 0).
 *
 * Return codes: 0 success; 1 bad arguments or model description; 2 an fmi2 call
 * returned something other than fmi2OK/fmi2Warning (or fmi2Instantiate returned NULL);
 * 3 a library that cannot be loaded or lacks a function; 4 a state check found a
 * difference. The host frees every state and instance, terminates, dlcloses each
 * library and returns normally on every path after loading.
 *
 * The FMI 2.0 types below are written from the FMI 2.0 standard (the few needed here);
 * no header is copied. What does not depend on the FMI version (the shared options, the
 * scan of modelDescription.xml, loading, the lockstep schedule, comparing and printing
 * values) is in host_common.c, shared with the FMI 3.0 host fmu3_host.c.
 * Build: gcc -std=c99 -O1 -o fmu_host fmu_host.c host_common.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host_common.h"

/* ---- FMI 2.0 types (FMI 2.0 standard, section 2.1) ------------------------------- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef char fmi2Byte;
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
typedef fmi2Status (*fmi2SetRealTYPE)(fmi2Component, const fmi2ValueReference[], size_t,
                                      const fmi2Real[]);
typedef void (*fmi2FreeInstanceTYPE)(fmi2Component);
typedef fmi2Status (*fmi2GetFMUstateTYPE)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*fmi2SetFMUstateTYPE)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*fmi2FreeFMUstateTYPE)(fmi2Component, fmi2FMUstate *);
typedef fmi2Status (*fmi2SerializedFMUstateSizeTYPE)(fmi2Component, fmi2FMUstate, size_t *);
typedef fmi2Status (*fmi2SerializeFMUstateTYPE)(fmi2Component, fmi2FMUstate, fmi2Byte[], size_t);
typedef fmi2Status (*fmi2DeSerializeFMUstateTYPE)(fmi2Component, const fmi2Byte[], size_t,
                                                  fmi2FMUstate *);

/* ---- host data ------------------------------------------------------------------------ */

typedef struct {
    fmi2ValueReference vr;
    char *name;                   /* as given or read from the XML (owned) */
    double values[MAX_INSTANCES]; /* --set only: one per instance */
    int n_values;
} Var;

typedef struct {
    char *dir;         /* absolute path (owned) */
    char *xml;         /* modelDescription.xml (owned, NULL in the legacy form) */
    char *id, *guid;   /* owned */
    char *so_path, *uri;
    void *lib;
    Var sets[MAX_VARS], gets[MAX_VARS];
    int n_sets, n_gets;
    fmi2Component c[MAX_INSTANCES];
    char *names[MAX_INSTANCES];
    int initialized[MAX_INSTANCES];
    int broken[MAX_INSTANCES];    /* an fmi2 call returned fmi2Error or fmi2Fatal */

    fmi2InstantiateTYPE instantiate;
    fmi2SetupExperimentTYPE setup_experiment;
    fmi2ComponentOnlyTYPE enter_init, exit_init, terminate;
    fmi2DoStepTYPE do_step;
    fmi2GetRealTYPE get_real;
    fmi2SetRealTYPE set_real;
    fmi2FreeInstanceTYPE free_instance;
    fmi2GetFMUstateTYPE get_state;
    fmi2SetFMUstateTYPE set_state;
    fmi2FreeFMUstateTYPE free_state;
    fmi2SerializedFMUstateSizeTYPE serialized_size;
    fmi2SerializeFMUstateTYPE serialize;
    fmi2DeSerializeFMUstateTYPE deserialize;
} Fmu;

typedef struct {
    Fmu fmus[MAX_FMUS];
    int n_fmus;
    HostSettings opt; /* --steps, --step, --instances, --state-at, --rerun, --log, --lazy */
    int legacy;
} Run;

/* ---- FMI 2.0 status and logging ------------------------------------------------------- */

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

static int *broken_flag; /* the current instance's Fmu.broken entry, set by check() */

/* OK and Warning go on; anything else is reported. Returns 1 on failure. */
static int check(const char *instance, const char *call, fmi2Status s)
{
    if (s == fmi2OK || s == fmi2Warning) return 0;
    fprintf(stderr, "fmu_host: %s: %s returned %s (%d)\n", instance, call, status_name(s), (int)s);
    if (s >= fmi2Error && s != fmi2Pending && broken_flag != NULL) *broken_flag = 1;
    return 1;
}

/* "file://" followed by the absolute path; spaces become %20 (the only escape that
 * pythonfmu 0.7.0 decodes). */
static char *file_uri(const char *dir)
{
    size_t n = strlen(dir), i, j;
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

/* ---- modelDescription.xml (FMI 2.0: <ScalarVariable> with a <Real> child) -------------- */

/* Look a variable up by name or value reference; only Reals. Returns 0 on success. */
static int lookup_variable(const Fmu *fmu, const char *token, fmi2ValueReference *vr, char **name)
{
    const char *p;
    char *end;
    int by_number;
    unsigned long number;
    errno = 0;
    number = strtoul(token, &end, 10);
    by_number = (*token != '\0' && *end == '\0' && errno == 0);
    p = fmu->xml;
    while ((p = host_find_tag(p, "ScalarVariable")) != NULL) {
        char *vname = host_tag_attribute(p, "name"), *vref = host_tag_attribute(p, "valueReference");
        const char *close = host_tag_end(p, NULL);
        int match = 0;
        if (vname != NULL && vref != NULL)
            match = by_number ? strtoul(vref, NULL, 10) == number : strcmp(vname, token) == 0;
        if (match) {
            const char *child = close ? strchr(close, '<') : NULL;
            if (child == NULL || strncmp(child, "<Real", 5) != 0 || (child[5] != ' ' && child[5] != '/' && child[5] != '>')) {
                fprintf(stderr, "fmu_host: %s: variable '%s' is not a Real (only Reals are supported)\n", fmu->id, vname);
                free(vname);
                free(vref);
                return 1;
            }
            *vr = (fmi2ValueReference)strtoul(vref, NULL, 10);
            *name = vname;
            free(vref);
            return 0;
        }
        free(vname);
        free(vref);
        p++;
    }
    fprintf(stderr, "fmu_host: %s: no variable '%s' in modelDescription.xml\n", fmu->id, token);
    return 1;
}

/* modelIdentifier and guid from DIR/modelDescription.xml. */
static int open_fmu_dir(Fmu *fmu, const char *dir_arg)
{
    const char *tag;
    if (host_read_model_description(dir_arg, &fmu->dir, &fmu->xml)) return 1;
    tag = host_find_tag(fmu->xml, "fmiModelDescription");
    fmu->guid = tag ? host_tag_attribute(tag, "guid") : NULL;
    tag = host_find_tag(fmu->xml, "CoSimulation");
    fmu->id = tag ? host_tag_attribute(tag, "modelIdentifier") : NULL;
    if (fmu->guid == NULL || fmu->id == NULL) {
        fprintf(stderr, "fmu_host: %s/modelDescription.xml: no guid or no CoSimulation modelIdentifier\n", fmu->dir);
        return 1;
    }
    return 0;
}

/* ---- command line --------------------------------------------------------------------- */

/* One --get name or value reference (a host_for_each_item callback; ctx: the Fmu). */
static int add_get(void *ctx, const char *token)
{
    Fmu *fmu = ctx;
    Var *v;
    if (fmu->n_gets == MAX_VARS) { fprintf(stderr, "fmu_host: too many --get values\n"); return 1; }
    v = &fmu->gets[fmu->n_gets];
    if (lookup_variable(fmu, token, &v->vr, &v->name)) return 1;
    fmu->n_gets++;
    return 0;
}

static int add_set(Fmu *fmu, const char *assignment)
{
    const char *values;
    char *token;
    Var *v;
    if (host_split_assignment(assignment, &token, &values)) return 1;
    if (fmu->n_sets == MAX_VARS) { fprintf(stderr, "fmu_host: too many --set values\n"); free(token); return 1; }
    v = &fmu->sets[fmu->n_sets];
    if (lookup_variable(fmu, token, &v->vr, &v->name)) { free(token); return 1; }
    free(token);
    if (host_parse_set_values(values, v->values, &v->n_values)) { free(v->name); return 1; }
    fmu->n_sets++;
    return 0;
}

static int parse_legacy(Run *run, int argc, char **argv)
{
    Fmu *fmu = &run->fmus[0];
    long vr = 0;
    run->legacy = 1;
    run->opt.instances = 1;
    run->opt.state_at = -1;
    run->n_fmus = 1;
    if (host_parse_long(argv[4], &run->opt.n_steps, "n_steps") || host_parse_double(argv[5], &run->opt.h, "step_size"))
        return 1;
    if (argc == 7 && (host_parse_long(argv[6], &vr, "value_reference") || vr < 0)) return 1;
    fmu->dir = host_real_dir(argv[1]);
    if (fmu->dir == NULL) return 1;
    fmu->id = host_dup_string(argv[2], strlen(argv[2]));
    fmu->guid = host_dup_string(argv[3], strlen(argv[3]));
    fmu->gets[0].vr = (fmi2ValueReference)vr;
    fmu->gets[0].name = NULL;
    fmu->n_gets = 1;
    return 0;
}

/* --fmu, --set and --get (a HostOption; host: the Run). */
static int fmu_option(void *host, const char *a, const char *value)
{
    Run *run = host;
    Fmu *fmu = run->n_fmus ? &run->fmus[run->n_fmus - 1] : NULL;
    if (strcmp(a, "--fmu") == 0) {
        if (run->n_fmus == MAX_FMUS) { fprintf(stderr, "fmu_host: too many FMUs\n"); return 1; }
        return open_fmu_dir(&run->fmus[run->n_fmus++], value);
    }
    if (strcmp(a, "--set") != 0 && strcmp(a, "--get") != 0) return -1;
    if (fmu == NULL) { fprintf(stderr, "fmu_host: %s before any --fmu\n", a); return 1; }
    return a[2] == 's' ? add_set(fmu, value) : host_for_each_item(value, add_get, fmu);
}

static int parse(Run *run, int argc, char **argv)
{
    int i, s;
    host_default_settings(&run->opt);
    if ((argc == 6 || argc == 7) && argv[1][0] != '-') return parse_legacy(run, argc, argv);
    if (host_parse_options(&run->opt, argc, argv, fmu_option, run) || host_finish_settings(&run->opt, run->n_fmus))
        return 1;
    for (i = 0; i < run->n_fmus; i++)
        for (s = 0; s < run->fmus[i].n_sets; s++)
            if (host_check_set_values(run->fmus[i].sets[s].name, run->fmus[i].sets[s].n_values, run->opt.instances))
                return 1;
    return 0;
}

/* ---- running ------------------------------------------------------------------------- */

static int load(Run *run, Fmu *fmu)
{
    const int states = run->opt.state_at >= 0;
    int rc = host_open_library(fmu->dir, "linux64", fmu->id, run->opt.lazy, &fmu->so_path, &fmu->lib);
    if (rc) return rc;
    fmu->uri = file_uri(fmu->dir);
    if (fmu->uri == NULL) { fprintf(stderr, "fmu_host: out of memory\n"); return 1; }
    fmu->instantiate = (fmi2InstantiateTYPE)host_resolve(fmu->lib, "fmi2Instantiate", 1);
    fmu->setup_experiment = (fmi2SetupExperimentTYPE)host_resolve(fmu->lib, "fmi2SetupExperiment", 1);
    fmu->enter_init = (fmi2ComponentOnlyTYPE)host_resolve(fmu->lib, "fmi2EnterInitializationMode", 1);
    fmu->exit_init = (fmi2ComponentOnlyTYPE)host_resolve(fmu->lib, "fmi2ExitInitializationMode", 1);
    fmu->do_step = (fmi2DoStepTYPE)host_resolve(fmu->lib, "fmi2DoStep", 1);
    fmu->get_real = (fmi2GetRealTYPE)host_resolve(fmu->lib, "fmi2GetReal", 1);
    fmu->set_real = (fmi2SetRealTYPE)host_resolve(fmu->lib, "fmi2SetReal", 1);
    fmu->terminate = (fmi2ComponentOnlyTYPE)host_resolve(fmu->lib, "fmi2Terminate", 1);
    fmu->free_instance = (fmi2FreeInstanceTYPE)host_resolve(fmu->lib, "fmi2FreeInstance", 1);
    fmu->get_state = (fmi2GetFMUstateTYPE)host_resolve(fmu->lib, "fmi2GetFMUstate", states);
    fmu->set_state = (fmi2SetFMUstateTYPE)host_resolve(fmu->lib, "fmi2SetFMUstate", states);
    fmu->free_state = (fmi2FreeFMUstateTYPE)host_resolve(fmu->lib, "fmi2FreeFMUstate", states);
    fmu->serialized_size = (fmi2SerializedFMUstateSizeTYPE)host_resolve(fmu->lib, "fmi2SerializedFMUstateSize", 0);
    fmu->serialize = (fmi2SerializeFMUstateTYPE)host_resolve(fmu->lib, "fmi2SerializeFMUstate", 0);
    fmu->deserialize = (fmi2DeSerializeFMUstateTYPE)host_resolve(fmu->lib, "fmi2DeSerializeFMUstate", 0);
    if (!fmu->instantiate || !fmu->setup_experiment || !fmu->enter_init || !fmu->exit_init || !fmu->do_step ||
        !fmu->get_real || !fmu->set_real || !fmu->terminate || !fmu->free_instance ||
        (states && (!fmu->get_state || !fmu->set_state || !fmu->free_state)))
        return 3;
    return 0;
}

static int instantiate_all(Run *run, Fmu *fmu, const fmi2CallbackFunctions *callbacks)
{
    int i, s;
    for (i = 0; i < run->opt.instances; i++) {
        char *name = run->legacy ? host_dup_string("fmu_host", 8) : host_instance_name(fmu->id, i);
        if (name == NULL) return 1;
        fmu->names[i] = name;
        fmu->c[i] = fmu->instantiate(name, fmi2CoSimulation, fmu->guid, fmu->uri, callbacks, fmi2False,
                                     run->opt.logging_on ? fmi2True : fmi2False);
        if (fmu->c[i] == NULL) { fprintf(stderr, "fmu_host: %s: fmi2Instantiate returned NULL\n", name); return 2; }
    }
    for (i = 0; i < run->opt.instances; i++) {
        const char *name = fmu->names[i];
        broken_flag = &fmu->broken[i];
        if (check(name, "fmi2SetupExperiment", fmu->setup_experiment(fmu->c[i], fmi2False, 0.0, 0.0, fmi2False, 0.0)))
            return 2;
        for (s = 0; s < fmu->n_sets; s++) {
            const Var *v = &fmu->sets[s];
            double value = v->values[i < v->n_values ? i : v->n_values - 1];
            if (check(name, "fmi2SetReal", fmu->set_real(fmu->c[i], &v->vr, 1, &value))) return 2;
        }
        if (check(name, "fmi2EnterInitializationMode", fmu->enter_init(fmu->c[i])) ||
            check(name, "fmi2ExitInitializationMode", fmu->exit_init(fmu->c[i])))
            return 2;
        fmu->initialized[i] = 1;
    }
    return 0;
}

/* Steps first..last-1 of one instance; the --get values after each step into record
 * (n_gets per step) when record is not NULL. */
static int advance(const Run *run, Fmu *fmu, int i, long first, long last, double *record)
{
    fmi2ValueReference vrs[MAX_VARS];
    long k;
    int g;
    const double h = run->opt.h;
    broken_flag = &fmu->broken[i];
    for (g = 0; g < fmu->n_gets; g++) vrs[g] = fmu->gets[g].vr;
    for (k = first; k < last; k++) {
        if (check(fmu->names[i], "fmi2DoStep", fmu->do_step(fmu->c[i], (double)k * h, h, fmi2True))) return 2;
        if (record != NULL && fmu->n_gets > 0 &&
            check(fmu->names[i], "fmi2GetReal", fmu->get_real(fmu->c[i], vrs, (size_t)fmu->n_gets,
                                                              record + (k - first) * fmu->n_gets)))
            return 2;
    }
    return 0;
}

/* The name of --get value j (a HostValueName; ctx: the Fmu). */
static const char *value_name(const void *ctx, size_t j, size_t *element)
{
    const Fmu *fmu = ctx;
    *element = 0;
    return fmu->gets[j].name ? fmu->gets[j].name : "?";
}

/* At step state_at: save, run ahead, restore, re-run (and the same from the
 * deserialized state); the instance ends at state_at + rerun. */
static int state_check(const Run *run, Fmu *fmu, int i)
{
    const long first = run->opt.state_at, last = run->opt.state_at + run->opt.rerun, steps = run->opt.rerun;
    const size_t n = (size_t)steps * (size_t)(fmu->n_gets ? fmu->n_gets : 1), n_gets = (size_t)fmu->n_gets;
    const char *name = fmu->names[i];
    fmi2FMUstate saved = NULL, restored = NULL;
    fmi2Byte *bytes = NULL;
    size_t size = 0;
    double *a = calloc(n, sizeof(double)), *b = calloc(n, sizeof(double)), *c = calloc(n, sizeof(double));
    int rc = 0, rerun, serializable = fmu->serialized_size && fmu->serialize && fmu->deserialize;

    broken_flag = &fmu->broken[i];
    if (a == NULL || b == NULL || c == NULL) { rc = 1; goto done; }
    if (check(name, "fmi2GetFMUstate", fmu->get_state(fmu->c[i], &saved))) { rc = 2; goto done; }
    if (serializable) {
        if (check(name, "fmi2SerializedFMUstateSize", fmu->serialized_size(fmu->c[i], saved, &size))) { rc = 2; goto done; }
        bytes = malloc(size ? size : 1);
        if (bytes == NULL) { rc = 1; goto done; }
        if (check(name, "fmi2SerializeFMUstate", fmu->serialize(fmu->c[i], saved, bytes, size)) ||
            check(name, "fmi2DeSerializeFMUstate", fmu->deserialize(fmu->c[i], bytes, size, &restored))) {
            rc = 2;
            goto done;
        }
    }
    if ((rc = advance(run, fmu, i, first, last, a)) != 0) goto done;
    if (check(name, "fmi2SetFMUstate", fmu->set_state(fmu->c[i], saved))) { rc = 2; goto done; }
    if ((rc = advance(run, fmu, i, first, last, b)) != 0) goto done;
    rc = host_compare_rerun(name, "fmi2SetFMUstate", -1, a, b, steps, first, n_gets, value_name, fmu);
    if (serializable) {
        if (check(name, "fmi2SetFMUstate (deserialized)", fmu->set_state(fmu->c[i], restored))) { rc = 2; goto done; }
        if ((rerun = advance(run, fmu, i, first, last, c)) != 0) { rc = rerun; goto done; }
        if (host_compare_rerun(name, "fmi2DeSerializeFMUstate", (long)size, a, c, steps, first, n_gets, value_name, fmu))
            rc = 4;
    } else {
        printf("%s: fmi2SerializeFMUstate not exported: serialization not checked\n", name);
    }
done:
    if (saved != NULL && check(name, "fmi2FreeFMUstate", fmu->free_state(fmu->c[i], &saved)) && rc == 0) rc = 2;
    if (restored != NULL && check(name, "fmi2FreeFMUstate", fmu->free_state(fmu->c[i], &restored)) && rc == 0) rc = 2;
    free(bytes);
    free(a);
    free(b);
    free(c);
    return rc;
}

/* The --get values of every instance after the last step (a HostReport; host: the Run). */
static int report(void *host, int f)
{
    Run *run = host;
    Fmu *fmu = &run->fmus[f];
    fmi2ValueReference vrs[MAX_VARS];
    double values[MAX_VARS];
    int i, g;
    for (g = 0; g < fmu->n_gets; g++) vrs[g] = fmu->gets[g].vr;
    for (i = 0; i < run->opt.instances; i++) {
        if (fmu->n_gets == 0) continue;
        broken_flag = &fmu->broken[i];
        if (check(fmu->names[i], "fmi2GetReal", fmu->get_real(fmu->c[i], vrs, (size_t)fmu->n_gets, values))) return 2;
        if (!run->legacy) { host_print_values(fmu->names[i], values, (size_t)fmu->n_gets, value_name, fmu); continue; }
        for (g = 0; g < fmu->n_gets; g++) printf("value_reference_%u = %.17g\n", (unsigned)vrs[g], values[g]);
    }
    fflush(stdout);
    return 0;
}

/* A HostStep and a HostStateCheck (host: the Run). */
static int step_instance(void *host, int f, int i, long k)
{
    Run *run = host;
    return advance(run, &run->fmus[f], i, k, k + 1, NULL);
}

static int check_instance(void *host, int f, int i)
{
    Run *run = host;
    return state_check(run, &run->fmus[f], i);
}

/* Terminate what was initialized, free every instance, dlclose every library. */
static int release(Run *run)
{
    int f, i, g, rc = 0;
    for (f = run->n_fmus - 1; f >= 0; f--) {
        Fmu *fmu = &run->fmus[f];
        for (i = 0; i < MAX_INSTANCES; i++) {
            if (fmu->c[i] != NULL) {
                broken_flag = &fmu->broken[i];
                /* no fmi2Terminate after fmi2Error/fmi2Fatal; freeing is still done */
                if (fmu->initialized[i] && !fmu->broken[i] && check(fmu->names[i], "fmi2Terminate", fmu->terminate(fmu->c[i]))) rc = 2;
                fmu->free_instance(fmu->c[i]);
                fmu->c[i] = NULL;
            }
            free(fmu->names[i]);
        }
        host_close_library(fmu->lib);
        for (g = 0; g < fmu->n_gets; g++) free(fmu->gets[g].name);
        for (g = 0; g < fmu->n_sets; g++) free(fmu->sets[g].name);
        free(fmu->dir);
        free(fmu->xml);
        free(fmu->id);
        free(fmu->guid);
        free(fmu->so_path);
        free(fmu->uri);
    }
    return rc;
}

int main(int argc, char **argv)
{
    static Run run; /* zero-initialised */
    fmi2CallbackFunctions callbacks;
    int f, rc = 0, rc_release;

    host_name = "fmu_host";
    if (argc < 2) {
        fprintf(stderr, "usage: %s [options] --fmu DIR [--set NAME=V[,V2]] [--get NAME[,NAME]] [--fmu DIR ...]\n"
                        "   or: %s <unzipped FMU dir> <modelIdentifier> <guid> <n_steps> <step_size> [value_reference]\n"
                        "(options: see the comment at the top of fmu_host.c)\n", argv[0], argv[0]);
        return 1;
    }
    if (parse(&run, argc, argv)) { release(&run); return 1; }

    callbacks.logger = logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = NULL;

    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = load(&run, &run.fmus[f]);
    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = instantiate_all(&run, &run.fmus[f], &callbacks);
    if (rc == 0)
        rc = host_simulate(&run.opt, run.n_fmus, step_instance, check_instance, report, !run.legacy, &run);
    rc_release = release(&run);
    return rc ? rc : rc_release;
}
