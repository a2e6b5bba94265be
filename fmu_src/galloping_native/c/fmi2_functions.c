/*
 * fmi2_functions.c - the FMI 2.0 co-simulation entry points of the native FMUs: a front
 * end over the one FMI core (native_core.h), which holds every rule, check and message.
 * Here only what is FMI 2.0's own: its signatures and types, fmi2SetupExperiment, the
 * GUID check, fmi2GetStatus and friends, and the logger's variadic form.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "native_core.h"

#define FMI2 "fmi2"

/* the message goes as an argument: a '%' in it is not a format */
static void emit(const Instance *inst, CoreStatus status, const char *category,
                 const char *message) {
    fmi2CallbackLogger logger = (fmi2CallbackLogger)inst->logger;
    if (logger) logger((fmi2ComponentEnvironment)inst->environment, inst->name,
                       (fmi2Status)status, category, "%s", message);
}

#define S(expression) ((fmi2Status)(expression))
#define INST(c) ((Instance *)(c))

/* -- inquire, instantiate, free --------------------------------------------------------- */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    INST(c)->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    void *env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    if (fmuType != fmi2CoSimulation) {
        if (logger) logger(env, name, fmi2Error, "logStatusError",
                           "fmi2Instantiate: %s supports co-simulation only", NATIVE_MODEL_IDENTIFIER);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, NATIVE_GUID) != 0) {
        if (logger) logger(env, name, fmi2Error, "logStatusError",
                           "fmi2Instantiate: GUID %s is not this FMU's (%s): another FMU's "
                           "modelDescription.xml?", fmuGUID ? fmuGUID : "(null)", NATIVE_GUID);
        return NULL;
    }
    return core_instantiate(name, 2, emit, (void *)logger, env, loggingOn, "fmi2Instantiate");
}

void fmi2FreeInstance(fmi2Component c) { core_free(INST(c)); }

/* -- initialisation, termination --------------------------------------------------------- */
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(INST(c), "fmi2SetupExperiment", 1u << PHASE_INSTANTIATED)) return fmi2Error;
    return S(core_setup_experiment(INST(c), "fmi2SetupExperiment", startTime, stopTimeDefined,
                                   stopTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return S(core_enter_initialization(INST(c), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return S(core_exit_initialization(INST(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c) { return S(core_terminate(INST(c), "fmi2Terminate")); }

fmi2Status fmi2Reset(fmi2Component c) { return S(core_reset(INST(c), "fmi2Reset")); }

/* -- values ------------------------------------------------------------------------------ */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return S(core_get_doubles(INST(c), "fmi2GetReal", CORE_FLOAT64, vr, nvr, value, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return S(core_set_doubles(INST(c), "fmi2SetReal", CORE_FLOAT64, vr, nvr, value, nvr));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    return S(core_get_int32s(INST(c), "fmi2GetInteger", vr, nvr, value, nvr));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    return S(core_set_int32s(INST(c), "fmi2SetInteger", vr, nvr, value, nvr));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)value;
    return S(core_no_such_kind(INST(c), "fmi2GetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)value;
    return S(core_no_such_kind(INST(c), "fmi2SetBoolean", vr, nvr, "Boolean"));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return S(core_get_strings(INST(c), "fmi2GetString", vr, nvr, value));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return S(core_set_strings(INST(c), "fmi2SetString", vr, nvr, value));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return S(fail(INST(c), "fmi2GetDirectionalDerivative", "not provided by this FMU "
                  "(providesDirectionalDerivative is false)"));
}

/* -- FMU state (native_state.c) ---------------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return S(core_get_state(INST(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    return S(core_set_state(INST(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    return S(core_free_state(INST(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return S(core_serialized_state_size(INST(c), "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte data[], size_t size) {
    return S(core_serialize_state(INST(c), "fmi2SerializeFMUstate", FMUstate,
                                  (unsigned char *)data, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    return S(core_deserialize_state(INST(c), "fmi2DeSerializeFMUstate",
                                    (const unsigned char *)serializedState, size, FMUstate));
}

/* -- co-simulation ----------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return S(fail(INST(c), "fmi2SetRealInputDerivatives", "not supported "
                  "(canInterpolateInputs is false): inputs are held over each step"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return S(fail(INST(c), "fmi2GetRealOutputDerivatives", "not supported "
                  "(maxOutputDerivativeOrder is 0)"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)noSetFMUStatePriorToCurrentPoint;
    return S(core_do_step(INST(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return S(fail(INST(c), "fmi2CancelStep", "fmi2DoStep is synchronous: nothing to cancel"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    Instance *inst = INST(c);
    if (!allowed(inst, "fmi2GetStatus", AFTER_INSTANTIATE)) return fmi2Error;
    if (s != fmi2DoStepStatus || value == NULL)
        return S(fail(inst, "fmi2GetStatus", "status kind %d: only fmi2DoStepStatus is a fmi2Status", (int)s));
    *value = inst->terminated ? fmi2Discard : fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = INST(c);
    if (!allowed(inst, "fmi2GetRealStatus", AFTER_INSTANTIATE)) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL)
        return S(fail(inst, "fmi2GetRealStatus", "status kind %d: only fmi2LastSuccessfulTime is a Real", (int)s));
    *value = inst->last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)value;
    return S(fail(INST(c), "fmi2GetIntegerStatus", "status kind %d: no Integer status", (int)s));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    Instance *inst = INST(c);
    if (!allowed(inst, "fmi2GetBooleanStatus", AFTER_INSTANTIATE)) return fmi2Error;
    if (s != fmi2Terminated || value == NULL)
        return S(fail(inst, "fmi2GetBooleanStatus", "status kind %d: only fmi2Terminated is a Boolean", (int)s));
    *value = inst->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)value;
    return S(fail(INST(c), "fmi2GetStringStatus", "status kind %d: no String status (steps are synchronous)", (int)s));
}
