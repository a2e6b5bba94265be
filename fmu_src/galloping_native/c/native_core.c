/*
 * native_core.c - the one FMI core of the project's native FMUs (FMI 2.0 and FMI 3.0
 * co-simulation).
 *
 * Written once for every native FMU and both versions of the standard, in the spirit of
 * the Modelica Reference-FMUs: this file and native_state.c (the FMU state and its
 * serialisation; native_core.h: what they share) hold the FMI side (instances, call order,
 * values by value reference, parameter checks against the generated variable table,
 * logging, statuses); a model file per FMU (native_model.h) holds the model; a front end
 * per version (fmi2_functions.c, fmi3_functions.c) only translates the entry points.
 * Compiled with the FMU's generated model_table.h.
 *
 * Statuses (the standard's intent; the pythonfmu FMU cannot return fmi2Error), with the
 * FMI 2.0 names (FMI 3.0: the same with fmi3):
 *   - a parameter out of its range, at ExitInitializationMode: Error, the message names
 *     the variable, its value and the allowed range; Reset starts over;
 *   - a step the model refuses (an input out of its range, a diverging state, too many
 *     sub-steps): Discard with the reason; the state stays at the last good
 *     communication point, fmi2Terminated reads true and fmi2LastSuccessfulTime is that
 *     point (FMI 3.0: fmi3DoStep's terminateSimulation and lastSuccessfulTime); a later
 *     step, SetFMUstate or Reset may go on from it;
 *   - a call the standard does not allow here (wrong order, a step that does not start
 *     at the current time or is not > 0, setting an output or a parameter after
 *     initialisation, an unknown value reference, a foreign or damaged FMU state):
 *     Error with the reason, nothing changed;
 *   - a String variable other than its table start (a native model reads no text, e.g.
 *     no file path): SetString returns Error with the table's reason.
 * Messages of status warning, discard and error always go to the importer's logger;
 * debug messages only when logging is on.
 *
 * FMI 3.0 adds value references after the table's: the independent variable (VR_TIME,
 * get only) and the arrays (NATIVE_ARRAYS: e.g. the line's q_v[N], whose elements are the
 * scalar variables q_v1 .. q_vN).
 */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "native_core.h"

/* the step rules and messages of galloping_fmi.contract (generated: the step size, the
 * step-start tolerance, MAX_STEP_SIZE) */
#include "fmi_contract.h"

const char *PHASE_NAME[] = {"instantiated", "initialization mode", "stepping",
                            "terminated", "error"};

/* -- messages ---------------------------------------------------------------------- */
void log_message(const Instance *inst, CoreStatus status, const char *category,
                 const char *format, ...) {
    char text[NATIVE_MESSAGE_SIZE + 256];
    va_list args;
    if (inst == NULL || inst->emit == NULL) return;
    if (status == CORE_OK && !inst->logging_on) return;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    inst->emit(inst, status, category, text);
}

CoreStatus fail(const Instance *inst, const char *function, const char *format, ...) {
    char text[NATIVE_MESSAGE_SIZE];
    va_list args;
    va_start(args, format);
    vsnprintf(text, sizeof text, format, args);
    va_end(args);
    log_message(inst, CORE_ERROR, "logStatusError", "%s: %s", function, text);
    return CORE_ERROR;
}

void native_format_double(char *buffer, size_t size, double v) {
    char digits[40];
    int precision, exponent;
    if (isnan(v)) { snprintf(buffer, size, "nan"); return; }
    if (isinf(v)) { snprintf(buffer, size, v > 0 ? "inf" : "-inf"); return; }
    /* the fewest significant digits that read back as v, then Python's layout: fixed
     * notation for 1e-4 <= |v| < 1e16 (with ".0" when whole), else d.ddde+XX */
    for (precision = 1; precision <= 17; precision++) {
        snprintf(digits, sizeof digits, "%.*e", precision - 1, v);
        if (strtod(digits, NULL) == v) break;
    }
    exponent = atoi(strchr(digits, 'e') + 1);
    if (exponent < -4 || exponent >= 16) {
        snprintf(buffer, size, "%s", digits);
        return;
    }
    snprintf(buffer, size, "%.*f", precision - 1 - exponent > 0 ? precision - 1 - exponent : 0, v);
    if (strchr(buffer, '.') == NULL && strlen(buffer) + 2 < size) strcat(buffer, ".0");
}

int allowed(const Instance *inst, const char *function, unsigned mask) {
    if (inst == NULL) return 0;
    if (mask & (1u << inst->phase)) return 1;
    fail(inst, function, "not allowed in the state '%s'", PHASE_NAME[inst->phase]);
    return 0;
}

/* -- parameters -------------------------------------------------------------------- */
static void set_defaults(Instance *inst) {
    size_t i;
    for (i = 0; i < N_VARIABLES; i++) {
        inst->values[i] = NATIVE_VARIABLES[i].start;
        inst->was_set[i] = 0;
    }
}

/* the table's range of one parameter; 0 when the value is in it, else the message */
static int check_range(const NativeVariable *v, double value, char *error) {
    char shown[64];
    int bad = !isfinite(value);
    if (!bad && v->integer && value != floor(value)) bad = 1;
    if (!bad && v->has_min && (v->exclusive_min ? value <= v->min : value < v->min)) bad = 1;
    if (!bad && v->has_max && value > v->max) bad = 1;
    if (!bad) return 0;
    if (v->kind == NV_INTEGER) snprintf(shown, sizeof shown, "%.0f", value);
    else native_format_double(shown, sizeof shown, value);
    snprintf(error, NATIVE_MESSAGE_SIZE, "%s = %s: %s (%s)", v->name, shown,
             !isfinite(value) ? "must be finite" : v->rule, v->meaning);
    return 1;
}

/* a new model from the current values: 0 on success, else the message is logged */
static int build_model(Instance *inst, const char *function) {
    char error[NATIVE_MESSAGE_SIZE] = "", warning[NATIVE_MESSAGE_SIZE] = "";
    NativeModel *model;
    size_t i;
    for (i = 0; i < N_VARIABLES; i++) {
        const NativeVariable *v = &NATIVE_VARIABLES[i];
        if (v->causality == NV_PARAMETER && v->has_range && check_range(v, inst->values[i], error)) {
            fail(inst, function, "%s", error);
            return 1;
        }
    }
    model = native_model_create(inst->values, inst->was_set, error, warning);
    if (warning[0]) log_message(inst, CORE_WARNING, "logStatusWarning", "%s", warning);
    if (model == NULL) {
        fail(inst, function, "%s", error);
        return 1;
    }
    if (inst->model) native_model_free(inst->model);
    inst->model = model;
    native_model_update_outputs(model, inst->values, inst->time);
    inst->outputs_stale = 0;
    inst->params_changed = 0;
    return 0;
}

/* -- life cycle ---------------------------------------------------------------------- */
Instance *core_instantiate(const char *name, int fmi_version, CoreEmit emit, void *logger,
                           void *environment, int logging_on, const char *function) {
    Instance *inst = (Instance *)calloc(1, sizeof(Instance));
    if (name == NULL) name = "";
    if (inst == NULL) return NULL;
    inst->name = (char *)malloc(strlen(name) + 1);
    if (inst->name == NULL) { free(inst); return NULL; }
    strcpy(inst->name, name);
    inst->fmi_version = fmi_version;
    inst->api = fmi_version == 3 ? "fmi3" : "fmi2";
    inst->emit = emit;
    inst->logger = logger;
    inst->environment = environment;
    inst->logging_on = logging_on ? 1 : 0;
    set_defaults(inst);
    inst->phase = PHASE_INSTANTIATED;
    /* the default model now: outputs are defined before initialisation */
    if (build_model(inst, function)) {
        free(inst->name);
        free(inst);
        return NULL;
    }
    return inst;
}

void core_free(Instance *inst) {
    if (inst == NULL) return;
    if (inst->model) native_model_free(inst->model);
    free(inst->name);
    free(inst);
}

CoreStatus core_setup_experiment(Instance *inst, const char *function, double start_time,
                                 int stop_time_defined, double stop_time) {
    if (!isfinite(start_time))
        return fail(inst, function, "startTime = %g: must be finite", start_time);
    if (stop_time_defined && !(stop_time >= start_time))
        return fail(inst, function, "stopTime = %g: must be >= startTime = %g", stop_time,
                    start_time);
    inst->time = start_time;
    inst->last_successful_time = start_time;
    inst->outputs_stale = 1;   /* outputs that read the time follow it */
    return CORE_OK;
}

CoreStatus core_enter_initialization(Instance *inst, const char *function) {
    if (!allowed(inst, function, 1u << PHASE_INSTANTIATED)) return CORE_ERROR;
    inst->phase = PHASE_INITIALIZATION;
    return CORE_OK;
}

CoreStatus core_exit_initialization(Instance *inst, const char *function) {
    if (!allowed(inst, function, 1u << PHASE_INITIALIZATION)) return CORE_ERROR;
    if (build_model(inst, function)) {
        inst->phase = PHASE_ERROR;
        return CORE_ERROR;
    }
    inst->phase = PHASE_STEPPING;
    inst->terminated = 0;
    return CORE_OK;
}

CoreStatus core_terminate(Instance *inst, const char *function) {
    if (!allowed(inst, function, (1u << PHASE_STEPPING) | (1u << PHASE_ERROR))) return CORE_ERROR;
    inst->phase = PHASE_TERMINATED;
    return CORE_OK;
}

CoreStatus core_reset(Instance *inst, const char *function) {
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    set_defaults(inst);
    inst->time = inst->last_successful_time = 0.0;
    inst->terminated = 0;
    inst->phase = PHASE_INSTANTIATED;
    return build_model(inst, function) ? CORE_ERROR : CORE_OK;
}

/* -- values ------------------------------------------------------------------------- */
static const char *kind_name(const Instance *inst, NativeKind kind) {
    static const char *fmi2[] = {"a Real", "an Integer", "a String"};
    static const char *fmi3[] = {"a Float64", "an Int32", "a String"};
    return (inst->fmi_version == 3 ? fmi3 : fmi2)[kind];
}

/* the number of value references this version of the FMU has */
static unsigned n_value_references(const Instance *inst) {
    return inst->fmi_version == 3 ? (unsigned)(N_VARIABLES + 1 + N_ARRAYS) : (unsigned)N_VARIABLES;
}

/* the array of an FMI 3.0 value reference, NULL for a scalar */
static const NativeArray *array_of(const Instance *inst, unsigned vr) {
    if (inst->fmi_version != 3 || vr <= VR_TIME || vr >= VR_TIME + 1 + N_ARRAYS) return NULL;
    return &NATIVE_ARRAYS[vr - VR_TIME - 1];
}

/* the name of any value reference of this version (checked to exist) */
static const char *vr_name(const Instance *inst, unsigned vr) {
    const NativeArray *a = array_of(inst, vr);
    if (a) return a->name;
    if (vr == VR_TIME) return "time";
    return NATIVE_VARIABLES[vr].name;
}

/* 1 when vr exists in this version and holds values of kind; its number of values */
static int lookup(const Instance *inst, const char *function, unsigned vr, NativeKind kind,
                  size_t *count) {
    const NativeArray *a;
    unsigned n = n_value_references(inst);
    if (vr >= n)
        return fail(inst, function, "value reference %u: this FMU has %u (0 .. %u)", vr, n, n - 1), 0;
    a = array_of(inst, vr);
    if (vr == VR_TIME || a) {   /* FMI 3.0: the independent variable and the arrays */
        if (kind != NV_REAL)
            return fail(inst, function, "value reference %u (%s) is %s", vr, vr_name(inst, vr),
                        kind_name(inst, NV_REAL)), 0;
        *count = a ? a->n : 1;
        return 1;
    }
    if (NATIVE_VARIABLES[vr].kind != kind)
        return fail(inst, function, "value reference %u (%s) is %s", vr, NATIVE_VARIABLES[vr].name,
                    kind_name(inst, NATIVE_VARIABLES[vr].kind)), 0;
    *count = 1;
    return 1;
}

/* the values of value references vr[0..nvr) in order, checked against nvalues */
static int count_values(const Instance *inst, const char *function, NativeKind kind,
                        const unsigned *vr, size_t nvr, size_t nvalues) {
    size_t i, count, total = 0;
    for (i = 0; i < nvr; i++) {
        if (!lookup(inst, function, vr[i], kind, &count)) return 0;
        total += count;
    }
    if (total != nvalues)
        return fail(inst, function, "nValues = %lu: the %lu value references hold %lu values",
                    (unsigned long)nvalues, (unsigned long)nvr, (unsigned long)total), 0;
    return 1;
}

CoreStatus core_get_doubles(Instance *inst, const char *function, CoreKind kind,
                            const unsigned *vr, size_t nvr, double *value, size_t nvalues) {
    size_t i, j, k = 0;
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(inst, function, "NULL array");
    if (!count_values(inst, function, (NativeKind)kind, vr, nvr, nvalues)) return CORE_ERROR;
    refresh_outputs(inst);
    for (i = 0; i < nvr; i++) {
        const NativeArray *a = array_of(inst, vr[i]);
        if (a)
            for (j = 0; j < a->n; j++) value[k++] = inst->values[a->elements[j]];
        else
            value[k++] = vr[i] == VR_TIME ? inst->time : inst->values[vr[i]];
    }
    return CORE_OK;
}

/* Int32 (FMI 2.0 Integer) values: held as doubles like every value, converted here once
 * through a scratch buffer of nvalues doubles (NULL: logged) */
static double *int32_scratch(const Instance *inst, const char *function, const void *value,
                             size_t nvalues) {
    double *buffer;
    if (nvalues > 0 && value == NULL) return fail(inst, function, "NULL array"), NULL;
    buffer = (double *)calloc(nvalues ? nvalues : 1, sizeof(double));
    if (buffer == NULL) fail(inst, function, "out of memory");
    return buffer;
}

CoreStatus core_get_int32s(Instance *inst, const char *function, const unsigned *vr, size_t nvr,
                           int32_t *value, size_t nvalues) {
    double *buffer = int32_scratch(inst, function, value, nvalues);
    CoreStatus status;
    size_t i;
    if (buffer == NULL) return CORE_ERROR;
    status = core_get_doubles(inst, function, CORE_INT32, vr, nvr, buffer, nvalues);
    if (status == CORE_OK)
        for (i = 0; i < nvalues; i++) value[i] = (int32_t)buffer[i];
    free(buffer);
    return status;
}

CoreStatus core_set_int32s(Instance *inst, const char *function, const unsigned *vr, size_t nvr,
                           const int32_t *value, size_t nvalues) {
    double *buffer = int32_scratch(inst, function, value, nvalues);
    CoreStatus status;
    size_t i;
    if (buffer == NULL) return CORE_ERROR;
    for (i = 0; i < nvalues; i++) buffer[i] = (double)value[i];
    status = core_set_doubles(inst, function, CORE_INT32, vr, nvr, buffer, nvalues);
    free(buffer);
    return status;
}

/* 1 when a kind has a variable in the table */
static int has_kind(NativeKind kind) {
    size_t i;
    for (i = 0; i < N_VARIABLES; i++)
        if (NATIVE_VARIABLES[i].kind == kind) return 1;
    return 0;
}

CoreStatus core_no_such_kind(Instance *inst, const char *function, const unsigned *vr,
                             size_t nvr, const char *kind) {
    if (nvr == 0) return CORE_OK;
    return fail(inst, function, "value reference %u: this FMU has no %s variable",
                vr ? vr[0] : 0u, kind);
}

/* Before initialisation ends, outputs read after a parameter was set are those of a
 * model of the current values (libcosim propagates connected values during
 * initialisation), as the pythonfmu core's preview: built quietly; values not valid yet
 * keep the model and the outputs as they were (ExitInitializationMode reports them). */
static void preview_model(Instance *inst) {
    char error[NATIVE_MESSAGE_SIZE] = "", warning[NATIVE_MESSAGE_SIZE] = "";
    NativeModel *model;
    size_t i;
    inst->params_changed = 0;
    for (i = 0; i < N_VARIABLES; i++) {
        const NativeVariable *v = &NATIVE_VARIABLES[i];
        if (v->causality == NV_PARAMETER && v->has_range && check_range(v, inst->values[i], error))
            return;
    }
    model = native_model_create(inst->values, inst->was_set, error, warning);
    if (model == NULL) return;
    if (inst->model) native_model_free(inst->model);
    inst->model = model;
    inst->outputs_stale = 1;
}

void refresh_outputs(Instance *inst) {
    if (inst->params_changed && inst->phase <= PHASE_INITIALIZATION) preview_model(inst);
    if (inst->outputs_stale && inst->model) {
        native_model_update_outputs(inst->model, inst->values, inst->time);
        inst->outputs_stale = 0;
    }
}

/* whether a value may be set now: inputs always, parameters before the end of
 * initialisation, outputs and the independent variable never */
static int settable(const Instance *inst, const char *function, unsigned vr) {
    const NativeVariable *v;
    if (vr == VR_TIME)
        return fail(inst, function, "time is the independent variable: it cannot be set"), 0;
    if (array_of(inst, vr))
        return fail(inst, function, "%s is an output: it cannot be set", vr_name(inst, vr)), 0;
    v = &NATIVE_VARIABLES[vr];
    if (v->causality == NV_OUTPUT)
        return fail(inst, function, "%s is an output: it cannot be set", v->name), 0;
    if (v->causality == NV_PARAMETER && inst->phase != PHASE_INSTANTIATED &&
        inst->phase != PHASE_INITIALIZATION)
        return fail(inst, function, "%s is a fixed parameter: it can be set only before "
                    "%sExitInitializationMode (now: %s)", v->name, inst->api,
                    PHASE_NAME[inst->phase]), 0;
    return 1;
}

CoreStatus core_set_doubles(Instance *inst, const char *function, CoreKind kind,
                            const unsigned *vr, size_t nvr, const double *value, size_t nvalues) {
    size_t i;
    if (!allowed(inst, function, ANY_PHASE & ~(1u << PHASE_ERROR))) return CORE_ERROR;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fail(inst, function, "NULL array");
    if (!count_values(inst, function, (NativeKind)kind, vr, nvr, nvalues)) return CORE_ERROR;
    for (i = 0; i < nvr; i++)   /* all or nothing */
        if (!settable(inst, function, vr[i])) return CORE_ERROR;
    for (i = 0; i < nvr; i++) {   /* only scalars are settable: one value each */
        inst->values[vr[i]] = value[i];
        inst->was_set[vr[i]] = 1;
        if (NATIVE_VARIABLES[vr[i]].causality == NV_INPUT) inst->outputs_stale = 1;
        else if (NATIVE_VARIABLES[vr[i]].causality == NV_PARAMETER) inst->params_changed = 1;
    }
    return CORE_OK;
}

/* a String variable holds its table start, its only value (see core_set_strings) */
CoreStatus core_get_strings(Instance *inst, const char *function, const unsigned *vr,
                            size_t nvr, const char **value) {
    size_t i, count;
    if (nvr == 0) return CORE_OK;
    if (!has_kind(NV_STRING)) return core_no_such_kind(inst, function, vr, nvr, "String");
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (vr == NULL || value == NULL) return fail(inst, function, "NULL array");
    for (i = 0; i < nvr; i++) {
        if (!lookup(inst, function, vr[i], NV_STRING, &count)) return CORE_ERROR;
        value[i] = NATIVE_VARIABLES[vr[i]].text;
    }
    return CORE_OK;
}

/* A String variable accepts only its table start (the native model reads no text, e.g. no
 * file path); any other value is refused, nothing set, with the table's reason (rule). */
CoreStatus core_set_strings(Instance *inst, const char *function, const unsigned *vr,
                            size_t nvr, const char *const *value) {
    size_t i, count;
    if (nvr == 0) return CORE_OK;
    if (!has_kind(NV_STRING)) return core_no_such_kind(inst, function, vr, nvr, "String");
    if (!allowed(inst, function, ANY_PHASE & ~(1u << PHASE_ERROR))) return CORE_ERROR;
    if (vr == NULL || value == NULL) return fail(inst, function, "NULL array");
    for (i = 0; i < nvr; i++) {
        const NativeVariable *v;
        if (!lookup(inst, function, vr[i], NV_STRING, &count) || !settable(inst, function, vr[i]))
            return CORE_ERROR;
        v = &NATIVE_VARIABLES[vr[i]];
        if (value[i] == NULL || strcmp(value[i], v->text) != 0)
            return fail(inst, function, "%s = '%s': %s (%s)", v->name,
                        value[i] ? value[i] : "(null)", v->rule, v->meaning);
    }
    return CORE_OK;
}

/* -- stepping ----------------------------------------------------------------------- */
CoreStatus core_do_step(Instance *inst, const char *function, double current_time, double step) {
    char error[NATIVE_MESSAGE_SIZE] = "";
    if (!allowed(inst, function, 1u << PHASE_STEPPING)) return CORE_ERROR;
    if (!contract_step_size_ok(step)) {
        contract_msg_step_size(error, step, MAX_STEP_SIZE);
        return fail(inst, function, "%s", error);
    }
    if (!contract_step_starts_now(current_time, inst->time, step)) {
        contract_msg_step_not_now(error, current_time, inst->time);
        return fail(inst, function, "%s", error);
    }
    if (native_model_step(inst->model, inst->values, current_time, step, error)) {
        log_message(inst, CORE_DISCARD, "logStatusDiscard", "%s at t = %.17g s: %s", function,
                    inst->time, error);
        inst->terminated = 1;
        inst->last_successful_time = inst->time;
        inst->outputs_stale = 1;
        return CORE_DISCARD;
    }
    inst->time = current_time + step;
    inst->last_successful_time = inst->time;
    inst->terminated = 0;
    inst->outputs_stale = 0;
    return CORE_OK;
}
