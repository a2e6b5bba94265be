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
 * Files: this one (command line, running), fmu3_model_description.c (the scan of
 * modelDescription.xml) and fmu3_host.h (what they share: the FMI 3.0 types, written from
 * the FMI 3.0 standard, the few needed here from chapter 2, common concepts, and chapter 4,
 * co-simulation; no header is copied; and the host's data).
 * Build: gcc -std=c99 -O1 -o fmu3_host fmu3_host.c fmu3_model_description.c -ldl
 */
#define _XOPEN_SOURCE 700
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmu3_host.h"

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
