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

#define MAX_INSTANCES 8
#define MAX_FMUS 16
#define MAX_VARS 64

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
    long n_steps, state_at, rerun;
    double h;
    int instances, logging_on, lazy, legacy;
} Run;

/* ---- small helpers -------------------------------------------------------------------- */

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

static char *dup_string(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d == NULL) { fprintf(stderr, "fmu_host: out of memory\n"); exit(1); }
    memcpy(d, s, n);
    d[n] = '\0';
    return d;
}

/* Resolve one fmi2 function; report a missing one when required. */
static void *resolve(void *lib, const char *name, int required)
{
    void *f;
    dlerror();
    f = dlsym(lib, name);
    if (f == NULL && required)
        fprintf(stderr, "fmu_host: the FMU binary lacks %s: %s\n", name, dlerror());
    return f;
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

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    long n;
    char *text;
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) != 0 || (n = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    text = malloc((size_t)n + 1);
    if (text == NULL || fread(text, 1, (size_t)n, f) != (size_t)n) {
        free(text);
        fclose(f);
        return NULL;
    }
    text[n] = '\0';
    fclose(f);
    return text;
}

/* ---- modelDescription.xml: a plain scan of start tags and their attributes ----------- */

/* The value of attribute `attr` of the start tag at `tag` (which begins with '<'), or NULL. */
static char *tag_attribute(const char *tag, const char *attr)
{
    const char *end = strchr(tag, '>'), *p = tag;
    size_t n = strlen(attr);
    if (end == NULL) return NULL;
    while ((p = strstr(p, attr)) != NULL && p < end) {
        const char *q = p + n;
        if ((p[-1] == ' ' || p[-1] == '\t' || p[-1] == '\n' || p[-1] == '\r')) {
            while (*q == ' ') q++;
            if (*q == '=') {
                char quote;
                q++;
                while (*q == ' ') q++;
                quote = *q;
                if (quote == '"' || quote == '\'') {
                    const char *close = strchr(q + 1, quote);
                    if (close != NULL && close < end) return dup_string(q + 1, (size_t)(close - q - 1));
                }
            }
        }
        p += n;
    }
    return NULL;
}

/* The first start tag named `name` ("<name" followed by white space, '>' or '/'). */
static const char *find_tag(const char *xml, const char *name)
{
    size_t n = strlen(name);
    const char *p = xml;
    while ((p = strchr(p, '<')) != NULL) {
        if (strncmp(p + 1, name, n) == 0 && strchr(" \t\r\n/>", p[1 + n]) != NULL) return p;
        p++;
    }
    return NULL;
}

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
    while ((p = find_tag(p, "ScalarVariable")) != NULL) {
        char *vname = tag_attribute(p, "name"), *vref = tag_attribute(p, "valueReference");
        const char *close = strchr(p, '>');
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

/* ---- command line --------------------------------------------------------------------- */

static int parse_long(const char *text, long *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtol(text, &end, 10);
    if (errno || *end || end == text) { fprintf(stderr, "fmu_host: bad %s '%s'\n", what, text); return 1; }
    return 0;
}

static int parse_double(const char *text, double *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtod(text, &end);
    if (errno || *end || end == text) { fprintf(stderr, "fmu_host: bad %s '%s'\n", what, text); return 1; }
    return 0;
}

static int open_fmu_dir(Fmu *fmu, const char *dir_arg)
{
    char *path;
    const char *tag;
    fmu->dir = realpath(dir_arg, NULL);
    if (fmu->dir == NULL) { fprintf(stderr, "fmu_host: no such directory '%s'\n", dir_arg); return 1; }
    path = malloc(strlen(fmu->dir) + sizeof("/modelDescription.xml"));
    if (path == NULL) return 1;
    sprintf(path, "%s/modelDescription.xml", fmu->dir);
    fmu->xml = read_file(path);
    if (fmu->xml == NULL) { fprintf(stderr, "fmu_host: cannot read %s\n", path); free(path); return 1; }
    free(path);
    tag = find_tag(fmu->xml, "fmiModelDescription");
    fmu->guid = tag ? tag_attribute(tag, "guid") : NULL;
    tag = find_tag(fmu->xml, "CoSimulation");
    fmu->id = tag ? tag_attribute(tag, "modelIdentifier") : NULL;
    if (fmu->guid == NULL || fmu->id == NULL) {
        fprintf(stderr, "fmu_host: %s/modelDescription.xml: no guid or no CoSimulation modelIdentifier\n", fmu->dir);
        return 1;
    }
    return 0;
}

static int add_gets(Fmu *fmu, const char *list)
{
    const char *p = list;
    while (*p) {
        const char *comma = strchr(p, ',');
        size_t n = comma ? (size_t)(comma - p) : strlen(p);
        char *token = dup_string(p, n);
        Var *v;
        if (fmu->n_gets == MAX_VARS) { fprintf(stderr, "fmu_host: too many --get values\n"); free(token); return 1; }
        v = &fmu->gets[fmu->n_gets];
        if (lookup_variable(fmu, token, &v->vr, &v->name)) { free(token); return 1; }
        fmu->n_gets++;
        free(token);
        p += n;
        if (*p == ',') p++;
    }
    return 0;
}

static int add_set(Fmu *fmu, const char *assignment)
{
    const char *eq = strchr(assignment, '='), *p;
    char *token;
    Var *v;
    if (eq == NULL) { fprintf(stderr, "fmu_host: --set needs NAME=VALUE, got '%s'\n", assignment); return 1; }
    if (fmu->n_sets == MAX_VARS) { fprintf(stderr, "fmu_host: too many --set values\n"); return 1; }
    v = &fmu->sets[fmu->n_sets];
    token = dup_string(assignment, (size_t)(eq - assignment));
    if (lookup_variable(fmu, token, &v->vr, &v->name)) { free(token); return 1; }
    free(token);
    v->n_values = 0;
    p = eq + 1;
    for (;;) {
        const char *comma = strchr(p, ',');
        size_t n = comma ? (size_t)(comma - p) : strlen(p);
        char *number = dup_string(p, n);
        int bad = v->n_values == MAX_INSTANCES || parse_double(number, &v->values[v->n_values], "--set value");
        free(number);
        if (bad) { free(v->name); return 1; }
        v->n_values++;
        if (comma == NULL) break;
        p = comma + 1;
    }
    fmu->n_sets++;
    return 0;
}

static int parse_legacy(Run *run, int argc, char **argv)
{
    Fmu *fmu = &run->fmus[0];
    long vr = 0;
    run->legacy = 1;
    run->instances = 1;
    run->state_at = -1;
    run->n_fmus = 1;
    if (parse_long(argv[4], &run->n_steps, "n_steps") || parse_double(argv[5], &run->h, "step_size")) return 1;
    if (argc == 7 && (parse_long(argv[6], &vr, "value_reference") || vr < 0)) return 1;
    fmu->dir = realpath(argv[1], NULL);
    if (fmu->dir == NULL) { fprintf(stderr, "fmu_host: no such directory '%s'\n", argv[1]); return 1; }
    fmu->id = dup_string(argv[2], strlen(argv[2]));
    fmu->guid = dup_string(argv[3], strlen(argv[3]));
    fmu->gets[0].vr = (fmi2ValueReference)vr;
    fmu->gets[0].name = NULL;
    fmu->n_gets = 1;
    return 0;
}

static int parse(Run *run, int argc, char **argv)
{
    int i;
    run->n_steps = 40;
    run->h = 0.05;
    run->instances = 2;
    run->state_at = -2; /* default: n_steps / 2 */
    run->rerun = -1;    /* default: min(10, n_steps - state_at) */
    if ((argc == 6 || argc == 7) && argv[1][0] != '-') return parse_legacy(run, argc, argv);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *value = i + 1 < argc ? argv[i + 1] : NULL;
        Fmu *fmu = run->n_fmus ? &run->fmus[run->n_fmus - 1] : NULL;
        long number;
        if (strcmp(a, "--log") == 0) { run->logging_on = 1; continue; }
        if (strcmp(a, "--lazy") == 0) { run->lazy = 1; continue; }
        if (value == NULL) { fprintf(stderr, "fmu_host: %s needs a value (see the usage in fmu_host.c)\n", a); return 1; }
        i++;
        if (strcmp(a, "--fmu") == 0) {
            if (run->n_fmus == MAX_FMUS) { fprintf(stderr, "fmu_host: too many FMUs\n"); return 1; }
            if (open_fmu_dir(&run->fmus[run->n_fmus++], value)) return 1;
        } else if (strcmp(a, "--set") == 0 || strcmp(a, "--get") == 0) {
            if (fmu == NULL) { fprintf(stderr, "fmu_host: %s before any --fmu\n", a); return 1; }
            if (a[2] == 's' ? add_set(fmu, value) : add_gets(fmu, value)) return 1;
        } else if (strcmp(a, "--steps") == 0) {
            if (parse_long(value, &run->n_steps, "--steps") || run->n_steps < 0) return 1;
        } else if (strcmp(a, "--step") == 0) {
            if (parse_double(value, &run->h, "--step") || !(run->h > 0.0)) return 1;
        } else if (strcmp(a, "--instances") == 0) {
            if (parse_long(value, &number, "--instances") || number < 1 || number > MAX_INSTANCES) return 1;
            run->instances = (int)number;
        } else if (strcmp(a, "--state-at") == 0) {
            if (parse_long(value, &run->state_at, "--state-at")) return 1;
        } else if (strcmp(a, "--rerun") == 0) {
            if (parse_long(value, &run->rerun, "--rerun") || run->rerun < 1) return 1;
        } else {
            fprintf(stderr, "fmu_host: unknown option %s (see the usage in fmu_host.c)\n", a);
            return 1;
        }
    }
    if (run->n_fmus == 0) { fprintf(stderr, "fmu_host: no --fmu given\n"); return 1; }
    if (run->state_at == -2) run->state_at = run->n_steps / 2;
    if (run->state_at >= 0) {
        if (run->rerun < 0) run->rerun = run->n_steps - run->state_at < 10 ? run->n_steps - run->state_at : 10;
        if (run->state_at > run->n_steps || run->state_at + run->rerun > run->n_steps || run->rerun < 1) {
            fprintf(stderr, "fmu_host: --state-at %ld --rerun %ld does not fit in %ld steps\n",
                    run->state_at, run->rerun, run->n_steps);
            return 1;
        }
    }
    for (i = 0; i < run->n_fmus; i++) {
        int s;
        for (s = 0; s < run->fmus[i].n_sets; s++) {
            if (run->fmus[i].sets[s].n_values > run->instances) {
                fprintf(stderr, "fmu_host: --set %s has more values than instances\n", run->fmus[i].sets[s].name);
                return 1;
            }
        }
    }
    return 0;
}

/* ---- running ------------------------------------------------------------------------- */

static int load(Run *run, Fmu *fmu)
{
    fmu->so_path = malloc(strlen(fmu->dir) + strlen(fmu->id) + sizeof("/binaries/linux64/.so"));
    fmu->uri = file_uri(fmu->dir);
    if (fmu->so_path == NULL || fmu->uri == NULL) { fprintf(stderr, "fmu_host: out of memory\n"); return 1; }
    sprintf(fmu->so_path, "%s/binaries/linux64/%s.so", fmu->dir, fmu->id);
    fmu->lib = dlopen(fmu->so_path, (run->lazy ? RTLD_LAZY : RTLD_NOW) | RTLD_LOCAL);
    if (fmu->lib == NULL) {
        fprintf(stderr, "fmu_host: cannot load %s: %s\n", fmu->so_path, dlerror());
        return 3;
    }
    fmu->instantiate = (fmi2InstantiateTYPE)resolve(fmu->lib, "fmi2Instantiate", 1);
    fmu->setup_experiment = (fmi2SetupExperimentTYPE)resolve(fmu->lib, "fmi2SetupExperiment", 1);
    fmu->enter_init = (fmi2ComponentOnlyTYPE)resolve(fmu->lib, "fmi2EnterInitializationMode", 1);
    fmu->exit_init = (fmi2ComponentOnlyTYPE)resolve(fmu->lib, "fmi2ExitInitializationMode", 1);
    fmu->do_step = (fmi2DoStepTYPE)resolve(fmu->lib, "fmi2DoStep", 1);
    fmu->get_real = (fmi2GetRealTYPE)resolve(fmu->lib, "fmi2GetReal", 1);
    fmu->set_real = (fmi2SetRealTYPE)resolve(fmu->lib, "fmi2SetReal", 1);
    fmu->terminate = (fmi2ComponentOnlyTYPE)resolve(fmu->lib, "fmi2Terminate", 1);
    fmu->free_instance = (fmi2FreeInstanceTYPE)resolve(fmu->lib, "fmi2FreeInstance", 1);
    fmu->get_state = (fmi2GetFMUstateTYPE)resolve(fmu->lib, "fmi2GetFMUstate", run->state_at >= 0);
    fmu->set_state = (fmi2SetFMUstateTYPE)resolve(fmu->lib, "fmi2SetFMUstate", run->state_at >= 0);
    fmu->free_state = (fmi2FreeFMUstateTYPE)resolve(fmu->lib, "fmi2FreeFMUstate", run->state_at >= 0);
    fmu->serialized_size = (fmi2SerializedFMUstateSizeTYPE)resolve(fmu->lib, "fmi2SerializedFMUstateSize", 0);
    fmu->serialize = (fmi2SerializeFMUstateTYPE)resolve(fmu->lib, "fmi2SerializeFMUstate", 0);
    fmu->deserialize = (fmi2DeSerializeFMUstateTYPE)resolve(fmu->lib, "fmi2DeSerializeFMUstate", 0);
    if (!fmu->instantiate || !fmu->setup_experiment || !fmu->enter_init || !fmu->exit_init || !fmu->do_step ||
        !fmu->get_real || !fmu->set_real || !fmu->terminate || !fmu->free_instance ||
        (run->state_at >= 0 && (!fmu->get_state || !fmu->set_state || !fmu->free_state)))
        return 3;
    return 0;
}

static int instantiate_all(Run *run, Fmu *fmu, const fmi2CallbackFunctions *callbacks)
{
    int i, s;
    for (i = 0; i < run->instances; i++) {
        char *name = malloc(strlen(fmu->id) + 16);
        if (name == NULL) return 1;
        if (run->legacy) strcpy(name, "fmu_host");
        else sprintf(name, "%s_%d", fmu->id, i + 1);
        fmu->names[i] = name;
        fmu->c[i] = fmu->instantiate(name, fmi2CoSimulation, fmu->guid, fmu->uri, callbacks, fmi2False,
                                     run->logging_on ? fmi2True : fmi2False);
        if (fmu->c[i] == NULL) { fprintf(stderr, "fmu_host: %s: fmi2Instantiate returned NULL\n", name); return 2; }
    }
    for (i = 0; i < run->instances; i++) {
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
    broken_flag = &fmu->broken[i];
    for (g = 0; g < fmu->n_gets; g++) vrs[g] = fmu->gets[g].vr;
    for (k = first; k < last; k++) {
        if (check(fmu->names[i], "fmi2DoStep", fmu->do_step(fmu->c[i], (double)k * run->h, run->h, fmi2True))) return 2;
        if (record != NULL && fmu->n_gets > 0 &&
            check(fmu->names[i], "fmi2GetReal", fmu->get_real(fmu->c[i], vrs, (size_t)fmu->n_gets,
                                                              record + (k - first) * fmu->n_gets)))
            return 2;
    }
    return 0;
}

/* Compare two records bit by bit; print the first difference. */
static int same_record(const Fmu *fmu, const char *instance, const char *what, const double *a, const double *b,
                       long steps, long first)
{
    long k;
    int g;
    for (k = 0; k < steps; k++) {
        for (g = 0; g < fmu->n_gets; g++) {
            const double x = a[k * fmu->n_gets + g], y = b[k * fmu->n_gets + g];
            if (memcmp(&x, &y, sizeof x) != 0) {
                printf("%s: %s: DIFFERENT after step %ld: %s = %.17g, first run %.17g\n", instance, what,
                       first + k + 1, fmu->gets[g].name ? fmu->gets[g].name : "?", y, x);
                return 0;
            }
        }
    }
    return 1;
}

/* At step run->state_at: save, run ahead, restore, re-run (and the same from the
 * deserialized state); the instance ends at state_at + rerun. */
static int state_check(const Run *run, Fmu *fmu, int i)
{
    const long first = run->state_at, last = run->state_at + run->rerun;
    const size_t n = (size_t)run->rerun * (size_t)(fmu->n_gets ? fmu->n_gets : 1);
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
    if (!same_record(fmu, name, "fmi2SetFMUstate", a, b, run->rerun, first)) rc = 4;
    else printf("%s: fmi2SetFMUstate: %ld steps x %d values re-run bit-identical\n", name, run->rerun, fmu->n_gets);
    if (serializable) {
        if (check(name, "fmi2SetFMUstate (deserialized)", fmu->set_state(fmu->c[i], restored))) { rc = 2; goto done; }
        if ((rerun = advance(run, fmu, i, first, last, c)) != 0) { rc = rerun; goto done; }
        if (!same_record(fmu, name, "fmi2DeSerializeFMUstate", a, c, run->rerun, first)) rc = 4;
        else printf("%s: fmi2DeSerializeFMUstate (%zu bytes): %ld steps x %d values re-run bit-identical\n", name,
                    size, run->rerun, fmu->n_gets);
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

static int report(const Run *run, Fmu *fmu)
{
    fmi2ValueReference vrs[MAX_VARS];
    double values[MAX_VARS];
    int i, g;
    for (g = 0; g < fmu->n_gets; g++) vrs[g] = fmu->gets[g].vr;
    for (i = 0; i < run->instances; i++) {
        if (fmu->n_gets == 0) continue;
        broken_flag = &fmu->broken[i];
        if (check(fmu->names[i], "fmi2GetReal", fmu->get_real(fmu->c[i], vrs, (size_t)fmu->n_gets, values))) return 2;
        for (g = 0; g < fmu->n_gets; g++) {
            if (run->legacy) printf("value_reference_%u = %.17g\n", (unsigned)vrs[g], values[g]);
            else printf("%s.%s = %.17g\n", fmu->names[i], fmu->gets[g].name, values[g]);
        }
    }
    fflush(stdout);
    return 0;
}

static int simulate(Run *run)
{
    long k = 0;
    int f, i, rc;
    while (k < run->n_steps) {
        long next = k + 1;
        if (k == run->state_at) {
            for (f = 0; f < run->n_fmus; f++)
                for (i = 0; i < run->instances; i++)
                    if ((rc = state_check(run, &run->fmus[f], i)) != 0) return rc;
            k = run->state_at + run->rerun;
            continue;
        }
        for (f = 0; f < run->n_fmus; f++)
            for (i = 0; i < run->instances; i++)
                if ((rc = advance(run, &run->fmus[f], i, k, next, NULL)) != 0) return rc;
        k = next;
    }
    if (!run->legacy) printf("time = %.17g\n", (double)run->n_steps * run->h);
    for (f = 0; f < run->n_fmus; f++)
        if ((rc = report(run, &run->fmus[f])) != 0) return rc;
    return 0;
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
        if (fmu->lib != NULL && dlclose(fmu->lib) != 0) fprintf(stderr, "fmu_host: dlclose: %s\n", dlerror());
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
    if (rc == 0) rc = simulate(&run);
    rc_release = release(&run);
    return rc ? rc : rc_release;
}
