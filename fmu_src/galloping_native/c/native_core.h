/*
 * native_core.h - the one FMI core of the project's native FMUs, for both versions of the
 * standard: what its files share (native_core.c: instances, values, call order, stepping;
 * native_state.c: the FMU state and its serialisation) and what the two front ends call
 * (fmi2_functions.c: the FMI 2.0 entry points; fmi3_functions.c: the FMI 3.0 ones). A
 * front end only translates its version's signatures, types and names; every rule,
 * check and message is here once, so an FMI 2.0 FMU and its FMI 3.0 twin behave alike.
 * Private to the FMU: the binary exports only its version's fmi2* or fmi3* (the build's
 * version script).
 */
#ifndef NATIVE_CORE_H
#define NATIVE_CORE_H

#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "native_model.h"
#include "model_table.h"

/* the statuses: numerically fmi2Status and fmi3Status alike (OK, Warning, Discard, Error,
 * Fatal), so a front end returns them as its own type */
typedef enum { CORE_OK = 0, CORE_WARNING = 1, CORE_DISCARD = 2, CORE_ERROR = 3,
               CORE_FATAL = 4 } CoreStatus;

typedef enum { PHASE_INSTANTIATED, PHASE_INITIALIZATION, PHASE_STEPPING, PHASE_TERMINATED,
               PHASE_ERROR } Phase;

struct Instance;
/* hands one finished message to the importer's logger (the front end's version of it) */
typedef void (*CoreEmit)(const struct Instance *inst, CoreStatus status, const char *category,
                         const char *message);

typedef struct Instance {
    char *name;
    int fmi_version;       /* 2 or 3: which value references exist (FMI 3.0 adds the
                            * independent variable and the arrays) and the messages' names */
    const char *api;       /* "fmi2" or "fmi3": the prefix of function names in messages */
    CoreEmit emit;
    void *logger;          /* the importer's logger and its environment, for emit */
    void *environment;
    int logging_on;
    double values[N_VARIABLES];
    unsigned char was_set[N_VARIABLES];
    NativeModel *model;
    Phase phase;
    double time;
    double last_successful_time;
    int terminated;        /* the last step was discarded (fmi2Terminated; FMI 3.0
                            * terminateSimulation) */
    int outputs_stale;     /* an input changed since the outputs were computed */
    int params_changed;    /* a parameter was set since the model was built (before the
                            * end of initialisation: the outputs preview a new model) */
} Instance;

#define ANY_PHASE 0x1fu
#define AFTER_INSTANTIATE ((1u << PHASE_INITIALIZATION) | (1u << PHASE_STEPPING) | \
                           (1u << PHASE_TERMINATED) | (1u << PHASE_ERROR))

extern const char *PHASE_NAME[];

/* the value kinds a front end asks for (FMI 2.0 Real/Integer/String, FMI 3.0
 * Float64/Int32/String) */
typedef enum { CORE_FLOAT64 = NV_REAL, CORE_INT32 = NV_INTEGER, CORE_STRING = NV_STRING } CoreKind;

/* -- messages ------------------------------------------------------------------------ */
/* log to the importer: status ok only with logging on */
void log_message(const Instance *inst, CoreStatus status, const char *category,
                 const char *format, ...);
/* log "<function>: <text>" at status error, return CORE_ERROR */
CoreStatus fail(const Instance *inst, const char *function, const char *format, ...);
/* 1 when the call is allowed in the instance's phase (mask of 1 << Phase), else logged, 0 */
int allowed(const Instance *inst, const char *function, unsigned mask);
/* the outputs for the inputs set since they were computed */
void refresh_outputs(Instance *inst);

/* -- life cycle (function: the caller's name for messages) ---------------------------- */
/* a new instance with the table's defaults and the default model, NULL (logged) on failure */
Instance *core_instantiate(const char *name, int fmi_version, CoreEmit emit, void *logger,
                           void *environment, int logging_on, const char *function);
void core_free(Instance *inst);
CoreStatus core_setup_experiment(Instance *inst, const char *function, double start_time,
                                 int stop_time_defined, double stop_time);
CoreStatus core_enter_initialization(Instance *inst, const char *function);
CoreStatus core_exit_initialization(Instance *inst, const char *function);
CoreStatus core_terminate(Instance *inst, const char *function);
CoreStatus core_reset(Instance *inst, const char *function);

/* -- values (nvr value references, nvalues values: equal but for FMI 3.0 arrays) ------ */
CoreStatus core_get_doubles(Instance *inst, const char *function, CoreKind kind,
                            const unsigned *vr, size_t nvr, double *value, size_t nvalues);
CoreStatus core_set_doubles(Instance *inst, const char *function, CoreKind kind,
                            const unsigned *vr, size_t nvr, const double *value, size_t nvalues);
CoreStatus core_get_int32s(Instance *inst, const char *function, const unsigned *vr, size_t nvr,
                           int32_t *value, size_t nvalues);
CoreStatus core_set_int32s(Instance *inst, const char *function, const unsigned *vr, size_t nvr,
                           const int32_t *value, size_t nvalues);
CoreStatus core_get_strings(Instance *inst, const char *function, const unsigned *vr,
                            size_t nvr, const char **value);
CoreStatus core_set_strings(Instance *inst, const char *function, const unsigned *vr,
                            size_t nvr, const char *const *value);
/* a call for a kind this FMU has no variable of (nvr 0: OK) */
CoreStatus core_no_such_kind(Instance *inst, const char *function, const unsigned *vr,
                             size_t nvr, const char *kind_name);

/* -- stepping ----------------------------------------------------------------------- */
/* one communication step: CORE_OK, CORE_DISCARD (refused by the model, state kept at the
 * last good point, logged) or CORE_ERROR (a call the standard does not allow, logged) */
CoreStatus core_do_step(Instance *inst, const char *function, double current_time, double step);

/* -- FMU state (native_state.c): opaque pointers of the front end's FMUstate type ----- */
CoreStatus core_get_state(Instance *inst, const char *function, void **state);
CoreStatus core_set_state(Instance *inst, const char *function, void *state);
CoreStatus core_free_state(Instance *inst, const char *function, void **state);
CoreStatus core_serialized_state_size(Instance *inst, const char *function, void *state,
                                      size_t *size);
CoreStatus core_serialize_state(Instance *inst, const char *function, void *state,
                                unsigned char *data, size_t size);
CoreStatus core_deserialize_state(Instance *inst, const char *function,
                                  const unsigned char *data, size_t size, void **state);

#endif
