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
 * modelDescription.xml), fmu3_host.h (what they share: the FMI 3.0 types, written from
 * the FMI 3.0 standard, the few needed here from chapter 2, common concepts, and chapter 4,
 * co-simulation; no header is copied; and the host's data) and host_common.c /
 * host_common.h (what does not depend on the FMI version, shared with the FMI 2.0 host
 * fmu_host.c: the shared options, the tag scan, loading, the lockstep schedule, comparing
 * and printing values).
 * Build: gcc -std=c99 -O1 -o fmu3_host fmu3_host.c fmu3_model_description.c host_common.c -ldl
 */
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

/* One --get scalar (a host_for_each_item callback; ctx: the Fmu). */
static int add_scalar_get(void *ctx, const char *token) { return add_get(ctx, token, 0); }

static int add_set(Fmu *fmu, const char *assignment)
{
    const char *values;
    char *token;
    Var *v;
    if (host_split_assignment(assignment, &token, &values)) return 1;
    if (fmu->n_sets == MAX_VARS) { fprintf(stderr, "fmu3_host: too many --set values\n"); free(token); return 1; }
    v = &fmu->sets[fmu->n_sets];
    if (lookup_variable(fmu, token, 0, v)) { free(token); return 1; }
    free(token);
    if (host_parse_set_values(values, v->values, &v->n_values)) { free(v->name); return 1; }
    fmu->n_sets++;
    return 0;
}

/* --fmu, --set, --get and --get-array (a HostOption; host: the Run). */
static int fmu_option(void *host, const char *a, const char *value)
{
    Run *run = host;
    Fmu *fmu = run->n_fmus ? &run->fmus[run->n_fmus - 1] : NULL;
    if (strcmp(a, "--fmu") == 0) {
        if (run->n_fmus == MAX_FMUS) { fprintf(stderr, "fmu3_host: too many FMUs\n"); return 1; }
        return open_fmu_dir(&run->fmus[run->n_fmus++], value);
    }
    if (strcmp(a, "--set") != 0 && strcmp(a, "--get") != 0 && strcmp(a, "--get-array") != 0) return -1;
    if (fmu == NULL) { fprintf(stderr, "fmu3_host: %s before any --fmu\n", a); return 1; }
    return strcmp(a, "--set") == 0 ? add_set(fmu, value)
           : strcmp(a, "--get") == 0 ? host_for_each_item(value, add_scalar_get, fmu) : add_get(fmu, value, 1);
}

static int parse(Run *run, int argc, char **argv)
{
    int i, s;
    host_default_settings(&run->opt);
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
    const char *version;
    int rc = host_open_library(fmu->dir, "x86_64-linux", fmu->id, run->opt.lazy, &fmu->so_path, &fmu->lib);
    if (rc) return rc;
    fmu->resource_path = malloc(strlen(fmu->dir) + sizeof("/resources/"));
    if (fmu->resource_path == NULL) { fprintf(stderr, "fmu3_host: out of memory\n"); return 1; }
    sprintf(fmu->resource_path, "%s/resources/", fmu->dir); /* FMI 3.0: a path with a trailing separator */
    fmu->get_version = (fmi3GetVersionTYPE)host_resolve(fmu->lib, "fmi3GetVersion", 1);
    fmu->instantiate = (fmi3InstantiateCoSimulationTYPE)host_resolve(fmu->lib, "fmi3InstantiateCoSimulation", 1);
    fmu->enter_init = (fmi3EnterInitializationModeTYPE)host_resolve(fmu->lib, "fmi3EnterInitializationMode", 1);
    fmu->exit_init = (fmi3InstanceOnlyTYPE)host_resolve(fmu->lib, "fmi3ExitInitializationMode", 1);
    fmu->do_step = (fmi3DoStepTYPE)host_resolve(fmu->lib, "fmi3DoStep", 1);
    fmu->get_float64 = (fmi3GetFloat64TYPE)host_resolve(fmu->lib, "fmi3GetFloat64", 1);
    fmu->set_float64 = (fmi3SetFloat64TYPE)host_resolve(fmu->lib, "fmi3SetFloat64", 1);
    fmu->terminate = (fmi3InstanceOnlyTYPE)host_resolve(fmu->lib, "fmi3Terminate", 1);
    fmu->free_instance = (fmi3FreeInstanceTYPE)host_resolve(fmu->lib, "fmi3FreeInstance", 1);
    fmu->get_state = (fmi3GetFMUStateTYPE)host_resolve(fmu->lib, "fmi3GetFMUState", states);
    fmu->set_state = (fmi3SetFMUStateTYPE)host_resolve(fmu->lib, "fmi3SetFMUState", states);
    fmu->free_state = (fmi3FreeFMUStateTYPE)host_resolve(fmu->lib, "fmi3FreeFMUState", states);
    fmu->serialized_size = (fmi3SerializedFMUStateSizeTYPE)host_resolve(fmu->lib, "fmi3SerializedFMUStateSize", states);
    fmu->serialize = (fmi3SerializeFMUStateTYPE)host_resolve(fmu->lib, "fmi3SerializeFMUState", states);
    fmu->deserialize = (fmi3DeserializeFMUStateTYPE)host_resolve(fmu->lib, "fmi3DeserializeFMUState", states);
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
    for (i = 0; i < run->opt.instances; i++) {
        char *name = host_instance_name(fmu->id, i);
        if (name == NULL) return 1;
        fmu->names[i] = name;
        /* visible false, no event mode, no early return, no intermediate update; the
         * instance environment is the name (for the logger) */
        fmu->c[i] = fmu->instantiate(name, fmu->token, fmu->resource_path, false, run->opt.logging_on ? true : false,
                                     false, false, NULL, 0, name, logger, NULL);
        if (fmu->c[i] == NULL) {
            fprintf(stderr, "fmu3_host: %s: fmi3InstantiateCoSimulation returned NULL\n", name);
            return 2;
        }
    }
    for (i = 0; i < run->opt.instances; i++) {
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
    const double h = run->opt.h, t = (double)k * h;
    /* no fmi3SetFMUState back to an earlier point once the state check is over */
    const fmi3Boolean no_set_prior = !(run->opt.state_at >= 0 && k < run->opt.state_at + run->opt.rerun);
    fmi3Boolean event = false, terminate = false, early = false;
    fmi3Float64 last = NAN;
    broken_flag = &fmu->broken[i];
    if (check(fmu->names[i], "fmi3DoStep", fmu->do_step(fmu->c[i], t, h, no_set_prior, &event, &terminate, &early, &last)))
        return 2;
    if (terminate || early || !(last == t + h)) {
        fprintf(stderr, "fmu3_host: %s: fmi3DoStep(t = %.17g s, h = %.17g s) returned terminateSimulation = %s, "
                "earlyReturn = %s, lastSuccessfulTime = %.17g s (a completed step: false, false, %.17g s)\n",
                fmu->names[i], t, h, terminate ? "true" : "false", early ? "true" : "false", last, t + h);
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

/* The name of value number j of a record: a scalar's name, or an array's name and
 * element (a HostValueName; ctx: the Fmu). */
static const char *value_name(const void *ctx, size_t j, size_t *element)
{
    const Fmu *fmu = ctx;
    int g;
    *element = 0;
    for (g = 0; g < fmu->n_gets; g++) {
        const Var *v = &fmu->gets[g];
        if (j < v->n) {
            if (v->array) *element = j + 1;
            return v->name;
        }
        j -= v->n;
    }
    return "?";
}

/* At step state_at: save (and serialize, deserialize), run ahead, restore, re-run,
 * the same from the deserialized state; the instance ends at state_at + rerun. */
static int state_check(const Run *run, Fmu *fmu, int i)
{
    const long first = run->opt.state_at, last = run->opt.state_at + run->opt.rerun, steps = run->opt.rerun;
    const size_t n = (size_t)steps * (fmu->n_get_values ? fmu->n_get_values : 1);
    const char *name = fmu->names[i];
    fmi3FMUState saved = NULL, restored = NULL;
    fmi3Byte *bytes = NULL;
    size_t size = 0;
    double *a = calloc(n, sizeof(double)), *b = calloc(n, sizeof(double)), *c = calloc(n, sizeof(double));
    int rc = 0, rerun;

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
    rc = host_compare_rerun(name, "fmi3SetFMUState", -1, a, b, steps, first, fmu->n_get_values, value_name, fmu);
    broken_flag = &fmu->broken[i];
    if (check(name, "fmi3SetFMUState (deserialized)", fmu->set_state(fmu->c[i], restored))) { rc = 2; goto done; }
    if ((rerun = advance(run, fmu, i, first, last, c)) != 0) { rc = rerun; goto done; }
    if (host_compare_rerun(name, "fmi3DeserializeFMUState", (long)size, a, c, steps, first, fmu->n_get_values,
                           value_name, fmu))
        rc = 4;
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

/* The --get values of every instance after the last step (a HostReport; host: the Run). */
static int report(void *host, int f)
{
    Run *run = host;
    Fmu *fmu = &run->fmus[f];
    double values[MAX_VALUES];
    int i, rc;
    for (i = 0; i < run->opt.instances; i++) {
        if ((rc = get_values(fmu, i, values)) != 0) return rc;
        host_print_values(fmu->names[i], values, fmu->n_get_values, value_name, fmu);
    }
    fflush(stdout);
    return 0;
}

/* A HostStep and a HostStateCheck (host: the Run). */
static int step_instance(void *host, int f, int i, long k)
{
    Run *run = host;
    return do_step(run, &run->fmus[f], i, k);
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
                /* no fmi3Terminate after fmi3Error/fmi3Fatal; freeing is still done */
                if (fmu->initialized[i] && !fmu->broken[i] &&
                    check(fmu->names[i], "fmi3Terminate", fmu->terminate(fmu->c[i])))
                    rc = 2;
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

    host_name = "fmu3_host";
    if (argc < 2) {
        fprintf(stderr, "usage: %s [options] --fmu DIR [--set NAME=V[,V2]] [--get NAME[,NAME]] [--get-array NAME]"
                        " [--fmu DIR ...]\n(options: see the comment at the top of fmu3_host.c)\n", argv[0]);
        return 1;
    }
    if (parse(&run, argc, argv)) { release(&run); return 1; }
    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = load(&run, &run.fmus[f]);
    for (f = 0; f < run.n_fmus && rc == 0; f++) rc = instantiate_all(&run, &run.fmus[f]);
    if (rc == 0) rc = host_simulate(&run.opt, run.n_fmus, step_instance, check_instance, report, 1, &run);
    rc_release = release(&run);
    return rc ? rc : rc_release;
}
