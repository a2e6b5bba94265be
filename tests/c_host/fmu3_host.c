/*
 * fmu3_host.c - a small FMI 3.0 co-simulation importer written in plain C (the FMI 3.0
 * twin of fmu_host.c).
 *
 * It checks what a C/C++ master sees of the project's FMI 3.0 FMUs (the native line,
 * tower and wind of `python build_fmu.py --fmi3`) with no Python anywhere: loading,
 * several instances of several FMUs in one process, parameters and inputs, scalar and
 * array outputs, fmi3DoStep's output flags, FMU state (get/set, serialize/deserialize)
 * and a clean exit (return code 0).
 *
 * Usage:
 *
 *   fmu3_host [options] --fmu DIR [--set NAME=V[,V2..]]... [--get NAME[,NAME..]]...
 *             [--get-array NAME]... [--fmu DIR ...]
 *
 *   DIR            an unzipped FMI 3.0 FMU; modelIdentifier, instantiationToken and value
 *                  references are read from DIR/modelDescription.xml (a plain text scan of
 *                  start tags and their attributes, enough for the project's generated XML);
 *                  the binary is DIR/binaries/x86_64-linux/<modelIdentifier>.so
 *   --set N=V      set the Float64 scalar N to V on every instance after
 *                  fmi3InstantiateCoSimulation, before fmi3EnterInitializationMode (as
 *                  fmpy does with start values); N=V1,V2 gives instance 1 V1 and instance 2 V2
 *   --get N,M      Float64 scalars printed at the end (and compared in the state check)
 *   --get-array N  a Float64 array (e.g. the line's q_v): every element, nValues from its
 *                  <Dimension start="..."/> (printed and compared like --get)
 *   --steps N      communication steps (default 40), all instances in lockstep;
 *                  step k goes from t = k*h to t + h
 *   --step H       communication step size [s] (default 0.05)
 *   --instances K  instances of each FMU (default 2, at most 8)
 *   --state-at K   after K steps: fmi3GetFMUState, fmi3SerializedFMUStateSize,
 *                  fmi3SerializeFMUState and fmi3DeserializeFMUState, run --rerun steps
 *                  ahead, fmi3SetFMUState and run them again, then from the deserialized
 *                  state again: every --get/--get-array value after every step must be
 *                  bit-identical (default N/2; -1: no check)
 *   --rerun R      steps of the state check (default min(10, N - K))
 *   --log          loggingOn = true (the FMU's messages go to stderr)
 *   --lazy         dlopen with RTLD_LAZY instead of RTLD_NOW
 *
 * Every fmi3DoStep must return terminateSimulation = false, earlyReturn = false and
 * lastSuccessfulTime == t + h (bit for bit); anything else is reported (return code 2).
 *
 * Output (stdout): "time = <%.17g>", then for every FMU and instance
 * "<modelIdentifier>_<i>.<name> = <%.17g>" per --get value and
 * "<modelIdentifier>_<i>.<name>[<j>] = <%.17g>" (j = 1 .. nValues) per --get-array element
 * after the last step, and one line per state check, e.g.
 * "GallopingLineNative_1: fmi3SetFMUState: 10 steps x 5 values re-run bit-identical".
 * Messages of the FMU (stderr): "[<instance>] <status> <category>: <message>".
 *
 * Return codes: 0 success; 1 bad arguments or model description; 2 an fmi3 call returned
 * something worse than fmi3Warning (or fmi3InstantiateCoSimulation returned NULL, or
 * fmi3DoStep's flags were not those of a completed step); 3 a library that cannot be
 * loaded, lacks a function or is not FMI 3.0; 4 a state check found a difference. The
 * host frees every state and instance, terminates, dlcloses each library and returns
 * normally on every path after loading.
 *
 * The FMI 3.0 types below are written from the FMI 3.0 standard (the few needed here:
 * chapter 2, common concepts, and chapter 4, co-simulation); no header is copied.
 * Build: gcc -std=c99 -O1 -o fmu3_host fmu3_host.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- FMI 3.0 types (FMI 3.0 standard, chapters 2 and 4) ------------------------------ */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef double fmi3Float64;
typedef bool fmi3Boolean;
typedef uint8_t fmi3Byte;
typedef const char *fmi3String;

typedef enum { fmi3OK = 0, fmi3Warning = 1, fmi3Discard = 2, fmi3Error = 3, fmi3Fatal = 4 } fmi3Status;

typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean, fmi3Boolean *,
                                               fmi3Float64 *);

typedef const char *(*fmi3GetVersionTYPE)(void);
typedef fmi3Instance (*fmi3InstantiateCoSimulationTYPE)(fmi3String, fmi3String, fmi3String, fmi3Boolean,
                                                        fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                                        const fmi3ValueReference[], size_t,
                                                        fmi3InstanceEnvironment, fmi3LogMessageCallback,
                                                        fmi3IntermediateUpdateCallback);
typedef fmi3Status (*fmi3EnterInitializationModeTYPE)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64,
                                                      fmi3Boolean, fmi3Float64);
typedef fmi3Status (*fmi3InstanceOnlyTYPE)(fmi3Instance);
typedef fmi3Status (*fmi3DoStepTYPE)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *,
                                     fmi3Boolean *, fmi3Boolean *, fmi3Float64 *);
typedef fmi3Status (*fmi3GetFloat64TYPE)(fmi3Instance, const fmi3ValueReference[], size_t, fmi3Float64[],
                                         size_t);
typedef fmi3Status (*fmi3SetFloat64TYPE)(fmi3Instance, const fmi3ValueReference[], size_t,
                                         const fmi3Float64[], size_t);
typedef void (*fmi3FreeInstanceTYPE)(fmi3Instance);
typedef fmi3Status (*fmi3GetFMUStateTYPE)(fmi3Instance, fmi3FMUState *);
typedef fmi3Status (*fmi3SetFMUStateTYPE)(fmi3Instance, fmi3FMUState);
typedef fmi3Status (*fmi3FreeFMUStateTYPE)(fmi3Instance, fmi3FMUState *);
typedef fmi3Status (*fmi3SerializedFMUStateSizeTYPE)(fmi3Instance, fmi3FMUState, size_t *);
typedef fmi3Status (*fmi3SerializeFMUStateTYPE)(fmi3Instance, fmi3FMUState, fmi3Byte[], size_t);
typedef fmi3Status (*fmi3DeserializeFMUStateTYPE)(fmi3Instance, const fmi3Byte[], size_t, fmi3FMUState *);

/* ---- host data ------------------------------------------------------------------------ */

#define MAX_INSTANCES 8
#define MAX_FMUS 16
#define MAX_VARS 64
#define MAX_VALUES 1024 /* --get and --get-array values of one FMU together */

typedef struct {
    fmi3ValueReference vr;
    char *name;                   /* as read from the XML (owned) */
    size_t n;                     /* values: 1 for a scalar, the array's size */
    int array;                    /* --get-array */
    double values[MAX_INSTANCES]; /* --set only: one per instance */
    int n_values;
} Var;

typedef struct {
    char *dir;             /* absolute path (owned) */
    char *xml;             /* modelDescription.xml (owned) */
    char *id, *token;      /* modelIdentifier, instantiationToken (owned) */
    char *so_path, *resource_path;
    void *lib;
    Var sets[MAX_VARS], gets[MAX_VARS];
    int n_sets, n_gets;
    size_t n_get_values;   /* sum of gets[].n */
    fmi3Instance c[MAX_INSTANCES];
    char *names[MAX_INSTANCES];
    int initialized[MAX_INSTANCES];
    int broken[MAX_INSTANCES]; /* an fmi3 call returned fmi3Error or fmi3Fatal */

    fmi3GetVersionTYPE get_version;
    fmi3InstantiateCoSimulationTYPE instantiate;
    fmi3EnterInitializationModeTYPE enter_init;
    fmi3InstanceOnlyTYPE exit_init, terminate;
    fmi3DoStepTYPE do_step;
    fmi3GetFloat64TYPE get_float64;
    fmi3SetFloat64TYPE set_float64;
    fmi3FreeInstanceTYPE free_instance;
    fmi3GetFMUStateTYPE get_state;
    fmi3SetFMUStateTYPE set_state;
    fmi3FreeFMUStateTYPE free_state;
    fmi3SerializedFMUStateSizeTYPE serialized_size;
    fmi3SerializeFMUStateTYPE serialize;
    fmi3DeserializeFMUStateTYPE deserialize;
} Fmu;

typedef struct {
    Fmu fmus[MAX_FMUS];
    int n_fmus;
    long n_steps, state_at, rerun;
    double h;
    int instances, logging_on, lazy;
} Run;

/* ---- small helpers -------------------------------------------------------------------- */

static const char *status_name(fmi3Status s)
{
    switch (s) {
    case fmi3OK: return "fmi3OK";
    case fmi3Warning: return "fmi3Warning";
    case fmi3Discard: return "fmi3Discard";
    case fmi3Error: return "fmi3Error";
    case fmi3Fatal: return "fmi3Fatal";
    default: return "unknown fmi3Status";
    }
}

/* The instance environment is the instance's name (a string owned by the host). */
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message)
{
    fprintf(stderr, "[%s] %s %s: %s\n", env ? (const char *)env : "?", status_name(status),
            category ? category : "", message ? message : "");
}

static char *dup_string(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d == NULL) { fprintf(stderr, "fmu3_host: out of memory\n"); exit(1); }
    memcpy(d, s, n);
    d[n] = '\0';
    return d;
}

/* Resolve one fmi3 function; report a missing one when required. */
static void *resolve(void *lib, const char *name, int required)
{
    void *f;
    dlerror();
    f = dlsym(lib, name);
    if (f == NULL && required)
        fprintf(stderr, "fmu3_host: the FMU binary lacks %s: %s\n", name, dlerror());
    return f;
}

static int *broken_flag; /* the current instance's Fmu.broken entry, set by check() */

/* OK and Warning go on; anything else is reported. Returns 1 on failure. */
static int check(const char *instance, const char *call, fmi3Status s)
{
    if (s == fmi3OK || s == fmi3Warning) return 0;
    fprintf(stderr, "fmu3_host: %s: %s returned %s (%d)\n", instance, call, status_name(s), (int)s);
    if (s >= fmi3Error && broken_flag != NULL) *broken_flag = 1;
    return 1;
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

static int is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

/* The '>' that ends the start tag at `tag` (quotes respected), or NULL; *empty: "/>". */
static const char *tag_end(const char *tag, int *empty)
{
    const char *p = tag + 1;
    while (*p && *p != '>') {
        if (*p == '"' || *p == '\'') {
            p = strchr(p + 1, *p);
            if (p == NULL) return NULL;
        }
        p++;
    }
    if (*p != '>') return NULL;
    if (empty) *empty = p[-1] == '/';
    return p;
}

/* The value of attribute `attr` of the start tag at `tag` (which begins with '<'), read
 * attribute by attribute (so that text inside another attribute's value cannot match);
 * NULL when absent. No entities are decoded (names and tokens here have none). */
static char *tag_attribute(const char *tag, const char *attr)
{
    const char *p = tag + 1;
    size_t n = strlen(attr);
    while (*p && !is_space(*p) && *p != '>' && *p != '/') p++; /* the element's name */
    for (;;) {
        const char *name, *close;
        size_t len;
        char quote;
        while (is_space(*p)) p++;
        if (*p == '\0' || *p == '>' || *p == '/') return NULL;
        name = p;
        while (*p && !is_space(*p) && *p != '=' && *p != '>' && *p != '/') p++;
        len = (size_t)(p - name);
        while (is_space(*p)) p++;
        if (*p != '=') return NULL;
        p++;
        while (is_space(*p)) p++;
        quote = *p;
        if (quote != '"' && quote != '\'') return NULL;
        close = strchr(p + 1, quote);
        if (close == NULL) return NULL;
        if (len == n && strncmp(name, attr, n) == 0) return dup_string(p + 1, (size_t)(close - p - 1));
        p = close + 1;
    }
}

/* The first start tag named `name` ("<name" followed by white space, '>' or '/') from xml. */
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

/* The size of the array variable whose start tag ends at `end` (unless empty, "/>"):
 * the product of its <Dimension start="N"/> children; 0 for a scalar, (size_t)-1 when a
 * dimension has no fixed start (a structural parameter: not supported here). */
static size_t array_size(const char *end, int empty)
{
    const char *close, *p = end;
    size_t size = 1;
    int dims = 0;
    if (empty) return 0;
    close = strstr(end, "</");
    while ((p = find_tag(p, "Dimension")) != NULL && close != NULL && p < close) {
        char *start = tag_attribute(p, "start");
        unsigned long n;
        char *rest;
        if (start == NULL) return (size_t)-1;
        errno = 0;
        n = strtoul(start, &rest, 10);
        if (errno || *rest || rest == start) { free(start); return (size_t)-1; }
        free(start);
        size *= (size_t)n;
        dims++;
        p++;
    }
    return dims ? size : 0;
}

/* Look a Float64 up by name in <ModelVariables>: a scalar (want_array 0) or an array
 * (want_array 1), filling v->vr, v->name and v->n. Returns 0 on success. */
static int lookup_variable(const Fmu *fmu, const char *token, int want_array, Var *v)
{
    const char *p = find_tag(fmu->xml, "ModelVariables");
    const char *stop = p ? strstr(p, "</ModelVariables>") : NULL;
    if (p == NULL || stop == NULL) {
        fprintf(stderr, "fmu3_host: %s: modelDescription.xml has no <ModelVariables>\n", fmu->id);
        return 1;
    }
    for (p++; (p = strchr(p, '<')) != NULL && p < stop; p++) {
        char *vname, *vref;
        const char *end;
        int empty = 0;
        size_t kind_len, size;
        if (p[1] == '/' || p[1] == '!' || p[1] == '?') continue;
        vname = tag_attribute(p, "name");
        if (vname == NULL || strcmp(vname, token) != 0) { free(vname); continue; }
        vref = tag_attribute(p, "valueReference");
        end = tag_end(p, &empty);
        kind_len = strcspn(p + 1, " \t\r\n/>");
        if (vref == NULL || end == NULL) {
            fprintf(stderr, "fmu3_host: %s: variable '%s': no valueReference\n", fmu->id, vname);
            free(vname); free(vref);
            return 1;
        }
        if (kind_len != 7 || strncmp(p + 1, "Float64", 7) != 0) {
            fprintf(stderr, "fmu3_host: %s: variable '%s' is a <%.*s>, not a <Float64> (only Float64 is "
                    "supported)\n", fmu->id, vname, (int)kind_len, p + 1);
            free(vname); free(vref);
            return 1;
        }
        size = array_size(end, empty);
        if (size == (size_t)-1 || (want_array && size == 0) || (!want_array && size != 0)) {
            fprintf(stderr, "fmu3_host: %s: variable '%s' %s\n", fmu->id, vname,
                    size == (size_t)-1 ? "has a dimension without a fixed start (not supported)"
                    : want_array ? "is a scalar: use --get" : "is an array: use --get-array");
            free(vname); free(vref);
            return 1;
        }
        v->vr = (fmi3ValueReference)strtoul(vref, NULL, 10);
        v->name = vname;
        v->n = want_array ? size : 1;
        v->array = want_array;
        free(vref);
        return 0;
    }
    fprintf(stderr, "fmu3_host: %s: no variable '%s' in modelDescription.xml\n", fmu->id, token);
    return 1;
}

/* ---- command line --------------------------------------------------------------------- */

static int parse_long(const char *text, long *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtol(text, &end, 10);
    if (errno || *end || end == text) { fprintf(stderr, "fmu3_host: bad %s '%s'\n", what, text); return 1; }
    return 0;
}

static int parse_double(const char *text, double *value, const char *what)
{
    char *end;
    errno = 0;
    *value = strtod(text, &end);
    if (errno || *end || end == text) { fprintf(stderr, "fmu3_host: bad %s '%s'\n", what, text); return 1; }
    return 0;
}

static int open_fmu_dir(Fmu *fmu, const char *dir_arg)
{
    char *path, *version;
    const char *tag;
    fmu->dir = realpath(dir_arg, NULL);
    if (fmu->dir == NULL) { fprintf(stderr, "fmu3_host: no such directory '%s'\n", dir_arg); return 1; }
    path = malloc(strlen(fmu->dir) + sizeof("/modelDescription.xml"));
    if (path == NULL) return 1;
    sprintf(path, "%s/modelDescription.xml", fmu->dir);
    fmu->xml = read_file(path);
    if (fmu->xml == NULL) { fprintf(stderr, "fmu3_host: cannot read %s\n", path); free(path); return 1; }
    free(path);
    tag = find_tag(fmu->xml, "fmiModelDescription");
    version = tag ? tag_attribute(tag, "fmiVersion") : NULL;
    if (version == NULL || strncmp(version, "3.", 2) != 0) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: fmiVersion '%s' is not 3.x\n", fmu->dir,
                version ? version : "(none)");
        free(version);
        return 1;
    }
    free(version);
    fmu->token = tag_attribute(tag, "instantiationToken");
    tag = find_tag(fmu->xml, "CoSimulation");
    fmu->id = tag ? tag_attribute(tag, "modelIdentifier") : NULL;
    if (fmu->token == NULL || fmu->id == NULL) {
        fprintf(stderr, "fmu3_host: %s/modelDescription.xml: no instantiationToken or no CoSimulation "
                "modelIdentifier\n", fmu->dir);
        return 1;
    }
    return 0;
}

static int add_get(Fmu *fmu, const char *token, int array)
{
    Var *v;
    if (fmu->n_gets == MAX_VARS) { fprintf(stderr, "fmu3_host: too many --get values\n"); return 1; }
    v = &fmu->gets[fmu->n_gets];
    if (lookup_variable(fmu, token, array, v)) return 1;
    if (fmu->n_get_values + v->n > MAX_VALUES) {
        fprintf(stderr, "fmu3_host: more than %d --get values\n", MAX_VALUES);
        free(v->name);
        return 1;
    }
    fmu->n_get_values += v->n;
    fmu->n_gets++;
    return 0;
}

static int add_gets(Fmu *fmu, const char *list)
{
    const char *p = list;
    while (*p) {
        const char *comma = strchr(p, ',');
        size_t n = comma ? (size_t)(comma - p) : strlen(p);
        char *token = dup_string(p, n);
        int bad = add_get(fmu, token, 0);
        free(token);
        if (bad) return 1;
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
    if (eq == NULL) { fprintf(stderr, "fmu3_host: --set needs NAME=VALUE, got '%s'\n", assignment); return 1; }
    if (fmu->n_sets == MAX_VARS) { fprintf(stderr, "fmu3_host: too many --set values\n"); return 1; }
    v = &fmu->sets[fmu->n_sets];
    token = dup_string(assignment, (size_t)(eq - assignment));
    if (lookup_variable(fmu, token, 0, v)) { free(token); return 1; }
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

static int parse(Run *run, int argc, char **argv)
{
    int i;
    run->n_steps = 40;
    run->h = 0.05;
    run->instances = 2;
    run->state_at = -2; /* default: n_steps / 2 */
    run->rerun = -1;    /* default: min(10, n_steps - state_at) */
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *value = i + 1 < argc ? argv[i + 1] : NULL;
        Fmu *fmu = run->n_fmus ? &run->fmus[run->n_fmus - 1] : NULL;
        long number;
        if (strcmp(a, "--log") == 0) { run->logging_on = 1; continue; }
        if (strcmp(a, "--lazy") == 0) { run->lazy = 1; continue; }
        if (value == NULL) { fprintf(stderr, "fmu3_host: %s needs a value (see the usage in fmu3_host.c)\n", a); return 1; }
        i++;
        if (strcmp(a, "--fmu") == 0) {
            if (run->n_fmus == MAX_FMUS) { fprintf(stderr, "fmu3_host: too many FMUs\n"); return 1; }
            if (open_fmu_dir(&run->fmus[run->n_fmus++], value)) return 1;
        } else if (strcmp(a, "--set") == 0 || strcmp(a, "--get") == 0 || strcmp(a, "--get-array") == 0) {
            if (fmu == NULL) { fprintf(stderr, "fmu3_host: %s before any --fmu\n", a); return 1; }
            if (strcmp(a, "--set") == 0 ? add_set(fmu, value)
                : strcmp(a, "--get") == 0 ? add_gets(fmu, value) : add_get(fmu, value, 1))
                return 1;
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
            fprintf(stderr, "fmu3_host: unknown option %s (see the usage in fmu3_host.c)\n", a);
            return 1;
        }
    }
    if (run->n_fmus == 0) { fprintf(stderr, "fmu3_host: no --fmu given\n"); return 1; }
    if (run->state_at == -2) run->state_at = run->n_steps / 2;
    if (run->state_at >= 0) {
        if (run->rerun < 0) run->rerun = run->n_steps - run->state_at < 10 ? run->n_steps - run->state_at : 10;
        if (run->state_at > run->n_steps || run->state_at + run->rerun > run->n_steps || run->rerun < 1) {
            fprintf(stderr, "fmu3_host: --state-at %ld --rerun %ld does not fit in %ld steps\n",
                    run->state_at, run->rerun, run->n_steps);
            return 1;
        }
    }
    for (i = 0; i < run->n_fmus; i++) {
        int s;
        for (s = 0; s < run->fmus[i].n_sets; s++) {
            if (run->fmus[i].sets[s].n_values > run->instances) {
                fprintf(stderr, "fmu3_host: --set %s has more values than instances\n", run->fmus[i].sets[s].name);
                return 1;
            }
        }
    }
    return 0;
}

/* ---- running ------------------------------------------------------------------------- */

static int load(Run *run, Fmu *fmu)
{
    const int states = run->state_at >= 0;
    const char *version;
    fmu->so_path = malloc(strlen(fmu->dir) + strlen(fmu->id) + sizeof("/binaries/x86_64-linux/.so"));
    fmu->resource_path = malloc(strlen(fmu->dir) + sizeof("/resources/"));
    if (fmu->so_path == NULL || fmu->resource_path == NULL) { fprintf(stderr, "fmu3_host: out of memory\n"); return 1; }
    sprintf(fmu->so_path, "%s/binaries/x86_64-linux/%s.so", fmu->dir, fmu->id);
    sprintf(fmu->resource_path, "%s/resources/", fmu->dir); /* FMI 3.0: a path with a trailing separator */
    fmu->lib = dlopen(fmu->so_path, (run->lazy ? RTLD_LAZY : RTLD_NOW) | RTLD_LOCAL);
    if (fmu->lib == NULL) {
        fprintf(stderr, "fmu3_host: cannot load %s: %s\n", fmu->so_path, dlerror());
        return 3;
    }
    fmu->get_version = (fmi3GetVersionTYPE)resolve(fmu->lib, "fmi3GetVersion", 1);
    fmu->instantiate = (fmi3InstantiateCoSimulationTYPE)resolve(fmu->lib, "fmi3InstantiateCoSimulation", 1);
    fmu->enter_init = (fmi3EnterInitializationModeTYPE)resolve(fmu->lib, "fmi3EnterInitializationMode", 1);
    fmu->exit_init = (fmi3InstanceOnlyTYPE)resolve(fmu->lib, "fmi3ExitInitializationMode", 1);
    fmu->do_step = (fmi3DoStepTYPE)resolve(fmu->lib, "fmi3DoStep", 1);
    fmu->get_float64 = (fmi3GetFloat64TYPE)resolve(fmu->lib, "fmi3GetFloat64", 1);
    fmu->set_float64 = (fmi3SetFloat64TYPE)resolve(fmu->lib, "fmi3SetFloat64", 1);
    fmu->terminate = (fmi3InstanceOnlyTYPE)resolve(fmu->lib, "fmi3Terminate", 1);
    fmu->free_instance = (fmi3FreeInstanceTYPE)resolve(fmu->lib, "fmi3FreeInstance", 1);
    fmu->get_state = (fmi3GetFMUStateTYPE)resolve(fmu->lib, "fmi3GetFMUState", states);
    fmu->set_state = (fmi3SetFMUStateTYPE)resolve(fmu->lib, "fmi3SetFMUState", states);
    fmu->free_state = (fmi3FreeFMUStateTYPE)resolve(fmu->lib, "fmi3FreeFMUState", states);
    fmu->serialized_size = (fmi3SerializedFMUStateSizeTYPE)resolve(fmu->lib, "fmi3SerializedFMUStateSize", states);
    fmu->serialize = (fmi3SerializeFMUStateTYPE)resolve(fmu->lib, "fmi3SerializeFMUState", states);
    fmu->deserialize = (fmi3DeserializeFMUStateTYPE)resolve(fmu->lib, "fmi3DeserializeFMUState", states);
    if (!fmu->get_version || !fmu->instantiate || !fmu->enter_init || !fmu->exit_init || !fmu->do_step ||
        !fmu->get_float64 || !fmu->set_float64 || !fmu->terminate || !fmu->free_instance ||
        (states && (!fmu->get_state || !fmu->set_state || !fmu->free_state || !fmu->serialized_size ||
                    !fmu->serialize || !fmu->deserialize)))
        return 3;
    version = fmu->get_version();
    if (version == NULL || strncmp(version, "3.", 2) != 0) {
        fprintf(stderr, "fmu3_host: %s: fmi3GetVersion returned '%s', not 3.x\n", fmu->so_path,
                version ? version : "(null)");
        return 3;
    }
    return 0;
}

static int instantiate_all(Run *run, Fmu *fmu)
{
    int i, s;
    for (i = 0; i < run->instances; i++) {
        char *name = malloc(strlen(fmu->id) + 16);
        if (name == NULL) return 1;
        sprintf(name, "%s_%d", fmu->id, i + 1);
        fmu->names[i] = name;
        /* visible false, no event mode, no early return, no intermediate update; the
         * instance environment is the name (for the logger) */
        fmu->c[i] = fmu->instantiate(name, fmu->token, fmu->resource_path, false, run->logging_on ? true : false,
                                     false, false, NULL, 0, name, logger, NULL);
        if (fmu->c[i] == NULL) {
            fprintf(stderr, "fmu3_host: %s: fmi3InstantiateCoSimulation returned NULL\n", name);
            return 2;
        }
    }
    for (i = 0; i < run->instances; i++) {
        const char *name = fmu->names[i];
        broken_flag = &fmu->broken[i];
        for (s = 0; s < fmu->n_sets; s++) {
            const Var *v = &fmu->sets[s];
            double value = v->values[i < v->n_values ? i : v->n_values - 1];
            if (check(name, "fmi3SetFloat64", fmu->set_float64(fmu->c[i], &v->vr, 1, &value, 1))) return 2;
        }
        if (check(name, "fmi3EnterInitializationMode", fmu->enter_init(fmu->c[i], false, 0.0, 0.0, false, 0.0)) ||
            check(name, "fmi3ExitInitializationMode", fmu->exit_init(fmu->c[i])))
            return 2;
        fmu->initialized[i] = 1;
    }
    return 0;
}

/* Every --get value and --get-array element of instance i into values (n_get_values). */
static int get_values(Fmu *fmu, int i, double *values)
{
    fmi3ValueReference vrs[MAX_VARS];
    int g;
    if (fmu->n_gets == 0) return 0;
    for (g = 0; g < fmu->n_gets; g++) vrs[g] = fmu->gets[g].vr;
    broken_flag = &fmu->broken[i];
    return check(fmu->names[i], "fmi3GetFloat64",
                 fmu->get_float64(fmu->c[i], vrs, (size_t)fmu->n_gets, values, fmu->n_get_values)) ? 2 : 0;
}

/* One fmi3DoStep from t = k h; its flags must be those of a completed step. */
static int do_step(const Run *run, Fmu *fmu, int i, long k)
{
    const double t = (double)k * run->h;
    /* no fmi3SetFMUState back to an earlier point once the state check is over */
    const fmi3Boolean no_set_prior = !(run->state_at >= 0 && k < run->state_at + run->rerun);
    fmi3Boolean event = false, terminate = false, early = false;
    fmi3Float64 last = NAN;
    broken_flag = &fmu->broken[i];
    if (check(fmu->names[i], "fmi3DoStep",
              fmu->do_step(fmu->c[i], t, run->h, no_set_prior, &event, &terminate, &early, &last)))
        return 2;
    if (terminate || early || !(last == t + run->h)) {
        fprintf(stderr, "fmu3_host: %s: fmi3DoStep(t = %.17g s, h = %.17g s) returned terminateSimulation = %s, "
                "earlyReturn = %s, lastSuccessfulTime = %.17g s (a completed step: false, false, %.17g s)\n",
                fmu->names[i], t, run->h, terminate ? "true" : "false", early ? "true" : "false", last,
                t + run->h);
        return 2;
    }
    return 0;
}

/* Steps first..last-1 of one instance; the --get values after each step into record
 * (n_get_values per step) when record is not NULL. */
static int advance(const Run *run, Fmu *fmu, int i, long first, long last, double *record)
{
    long k;
    int rc;
    for (k = first; k < last; k++) {
        if ((rc = do_step(run, fmu, i, k)) != 0) return rc;
        if (record != NULL && (rc = get_values(fmu, i, record + (size_t)(k - first) * fmu->n_get_values)) != 0)
            return rc;
    }
    return 0;
}

/* The name of value number j of a record (a scalar's name, or an array's name[element]). */
static void value_name(const Fmu *fmu, size_t j, char *text, size_t size)
{
    int g;
    for (g = 0; g < fmu->n_gets; g++) {
        const Var *v = &fmu->gets[g];
        if (j < v->n) {
            if (v->array) snprintf(text, size, "%s[%lu]", v->name, (unsigned long)j + 1);
            else snprintf(text, size, "%s", v->name);
            return;
        }
        j -= v->n;
    }
    snprintf(text, size, "?");
}

/* Compare two records bit by bit; print the first difference. */
static int same_record(const Fmu *fmu, const char *instance, const char *what, const double *a, const double *b,
                       long steps, long first)
{
    const size_t n = fmu->n_get_values;
    long k;
    size_t j;
    for (k = 0; k < steps; k++) {
        for (j = 0; j < n; j++) {
            const double x = a[(size_t)k * n + j], y = b[(size_t)k * n + j];
            if (memcmp(&x, &y, sizeof x) != 0) {
                char name[160];
                value_name(fmu, j, name, sizeof name);
                printf("%s: %s: DIFFERENT after step %ld: %s = %.17g, first run %.17g\n", instance, what,
                       first + k + 1, name, y, x);
                return 0;
            }
        }
    }
    return 1;
}

/* At step run->state_at: save (and serialize, deserialize), run ahead, restore, re-run,
 * the same from the deserialized state; the instance ends at state_at + rerun. */
static int state_check(const Run *run, Fmu *fmu, int i)
{
    const long first = run->state_at, last = run->state_at + run->rerun;
    const size_t n = (size_t)run->rerun * (fmu->n_get_values ? fmu->n_get_values : 1);
    const char *name = fmu->names[i];
    fmi3FMUState saved = NULL, restored = NULL;
    fmi3Byte *bytes = NULL;
    size_t size = 0;
    double *a = calloc(n, sizeof(double)), *b = calloc(n, sizeof(double)), *c = calloc(n, sizeof(double));
    int rc = 0;

    broken_flag = &fmu->broken[i];
    if (a == NULL || b == NULL || c == NULL) { rc = 1; goto done; }
    if (check(name, "fmi3GetFMUState", fmu->get_state(fmu->c[i], &saved)) ||
        check(name, "fmi3SerializedFMUStateSize", fmu->serialized_size(fmu->c[i], saved, &size))) {
        rc = 2;
        goto done;
    }
    bytes = malloc(size ? size : 1);
    if (bytes == NULL) { rc = 1; goto done; }
    if (check(name, "fmi3SerializeFMUState", fmu->serialize(fmu->c[i], saved, bytes, size)) ||
        check(name, "fmi3DeserializeFMUState", fmu->deserialize(fmu->c[i], bytes, size, &restored))) {
        rc = 2;
        goto done;
    }
    if ((rc = advance(run, fmu, i, first, last, a)) != 0) goto done;
    broken_flag = &fmu->broken[i];
    if (check(name, "fmi3SetFMUState", fmu->set_state(fmu->c[i], saved))) { rc = 2; goto done; }
    if ((rc = advance(run, fmu, i, first, last, b)) != 0) goto done;
    if (!same_record(fmu, name, "fmi3SetFMUState", a, b, run->rerun, first)) rc = 4;
    else printf("%s: fmi3SetFMUState: %ld steps x %lu values re-run bit-identical\n", name, run->rerun,
                (unsigned long)fmu->n_get_values);
    broken_flag = &fmu->broken[i];
    if (check(name, "fmi3SetFMUState (deserialized)", fmu->set_state(fmu->c[i], restored))) { rc = 2; goto done; }
    {
        int rerun = advance(run, fmu, i, first, last, c);
        if (rerun != 0) { rc = rerun; goto done; }
    }
    if (!same_record(fmu, name, "fmi3DeserializeFMUState", a, c, run->rerun, first)) rc = 4;
    else
        printf("%s: fmi3DeserializeFMUState (%lu bytes): %ld steps x %lu values re-run bit-identical\n", name,
               (unsigned long)size, run->rerun, (unsigned long)fmu->n_get_values);
done:
    broken_flag = &fmu->broken[i];
    if (saved != NULL && check(name, "fmi3FreeFMUState", fmu->free_state(fmu->c[i], &saved)) && rc == 0) rc = 2;
    if (restored != NULL && check(name, "fmi3FreeFMUState", fmu->free_state(fmu->c[i], &restored)) && rc == 0)
        rc = 2;
    free(bytes);
    free(a);
    free(b);
    free(c);
    return rc;
}

static int report(const Run *run, Fmu *fmu)
{
    double values[MAX_VALUES];
    int i, g, rc;
    for (i = 0; i < run->instances; i++) {
        size_t j = 0, e;
        if ((rc = get_values(fmu, i, values)) != 0) return rc;
        for (g = 0; g < fmu->n_gets; g++) {
            const Var *v = &fmu->gets[g];
            if (!v->array) { printf("%s.%s = %.17g\n", fmu->names[i], v->name, values[j++]); continue; }
            for (e = 0; e < v->n; e++)
                printf("%s.%s[%lu] = %.17g\n", fmu->names[i], v->name, (unsigned long)e + 1, values[j++]);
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
        if (k == run->state_at) {
            for (f = 0; f < run->n_fmus; f++)
                for (i = 0; i < run->instances; i++)
                    if ((rc = state_check(run, &run->fmus[f], i)) != 0) return rc;
            k = run->state_at + run->rerun;
            continue;
        }
        for (f = 0; f < run->n_fmus; f++)
            for (i = 0; i < run->instances; i++)
                if ((rc = do_step(run, &run->fmus[f], i, k)) != 0) return rc;
        k++;
    }
    printf("time = %.17g\n", (double)run->n_steps * run->h);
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
                /* no fmi3Terminate after fmi3Error/fmi3Fatal; freeing is still done */
                if (fmu->initialized[i] && !fmu->broken[i] &&
                    check(fmu->names[i], "fmi3Terminate", fmu->terminate(fmu->c[i])))
                    rc = 2;
                fmu->free_instance(fmu->c[i]);
                fmu->c[i] = NULL;
            }
            free(fmu->names[i]);
        }
        if (fmu->lib != NULL && dlclose(fmu->lib) != 0) fprintf(stderr, "fmu3_host: dlclose: %s\n", dlerror());
        for (g = 0; g < fmu->n_gets; g++) free(fmu->gets[g].name);
        for (g = 0; g < fmu->n_sets; g++) free(fmu->sets[g].name);
        free(fmu->dir);
        free(fmu->xml);
        free(fmu->id);
        free(fmu->token);
        free(fmu->so_path);
        free(fmu->resource_path);
    }
    return rc;
}

int main(int argc, char **argv)
{
    static Run run; /* zero-initialised */
    int f, rc = 0, rc_release;

    if (argc < 2) {
        fprintf(stderr, "usage: %s [options] --fmu DIR [--set NAME=V[,V2]] [--get NAME[,NAME]] [--get-array NAME]"
                        " [--fmu DIR ...]\n(options: see the comment at the top of fmu3_host.c)\n", argv[0]);
        return 1;
    }
    if (parse(&run, argc, argv)) { release(&run); return 1; }
    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = load(&run, &run.fmus[f]);
    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = instantiate_all(&run, &run.fmus[f]);
    if (rc == 0) rc = simulate(&run);
    rc_release = release(&run);
    return rc ? rc : rc_release;
}
