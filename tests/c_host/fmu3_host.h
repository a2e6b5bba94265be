/*
 * fmu3_host.h - what the two files of the FMI 3.0 C host share (fmu3_host.c: the command
 * line and the run; fmu3_model_description.c: the scan of modelDescription.xml): the few
 * FMI 3.0 types the host needs and its data. What does not depend on the FMI version is
 * in host_common.h / host_common.c, shared with the FMI 2.0 host fmu_host.c.
 */
#ifndef FMU3_HOST_H
#define FMU3_HOST_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "host_common.h"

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
    HostSettings opt; /* --steps, --step, --instances, --state-at, --rerun, --log, --lazy */
} Run;

/* ---- fmu3_model_description.c ------------------------------------------------------- */

/* Read DIR/modelDescription.xml into fmu: dir, xml, modelIdentifier, instantiationToken
 * (fmiVersion must be 3.x). Returns 0 on success, else 1 with the reason on stderr. */
int open_fmu_dir(Fmu *fmu, const char *dir_arg);

/* Look a Float64 up by name in <ModelVariables>: a scalar (want_array 0) or an array
 * (want_array 1), filling v->vr, v->name (owned), v->n and v->array. Returns 0 on
 * success, else 1 with the reason on stderr. */
int lookup_variable(const Fmu *fmu, const char *token, int want_array, Var *v);

#endif
