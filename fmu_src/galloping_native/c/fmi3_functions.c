/*
 * fmi3_functions.c - the FMI 3.0 co-simulation entry points of the native FMUs: a front
 * end over the one FMI core (native_core.h), which holds every rule, check and message,
 * the same as the FMI 2.0 front end's (fmi2_functions.c). Here only what is FMI 3.0's
 * own: its signatures and types (Float64, Int32, arrays as nValues), the start time given
 * at fmi3EnterInitializationMode, the instantiation-token check, fmi3DoStep's flags
 * (terminateSimulation after a discarded step, lastSuccessfulTime), the logger's form,
 * and the refusals of what these FMUs do not have (Model Exchange, Scheduled Execution,
 * event mode, clocks, configuration mode, derivatives, other types).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "native_core.h"

static void emit(const Instance *inst, CoreStatus status, const char *category,
                 const char *message) {
    fmi3LogMessageCallback logger = (fmi3LogMessageCallback)inst->logger;
    if (logger) logger((fmi3InstanceEnvironment)inst->environment, (fmi3Status)status,
                       category, message);
}

#define S(expression) ((fmi3Status)(expression))
#define INST(c) ((Instance *)(c))

/* a function this FMU does not provide: Error with the reason, nothing changed */
static fmi3Status refuse(fmi3Instance c, const char *function, const char *why) {
    return S(fail(INST(c), function, "%s", why));
}

#define NO_CLOCKS "this FMU has no clocks"
#define CS_ONLY "this FMU is for co-simulation only (fmi3InstantiateCoSimulation)"
#define NO_EVENTS "this FMU has no event mode (hasEventMode is false)"

/* -- inquire, instantiate, free --------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi3Error;
    INST(c)->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static fmi3Instance refuse_instantiate(fmi3String instanceName, fmi3InstanceEnvironment env,
                                       fmi3LogMessageCallback logMessage, const char *function) {
    (void)instanceName;
    if (logMessage) {
        char text[256];
        snprintf(text, sizeof text, "%s: %s supports co-simulation only", function,
                 NATIVE_MODEL_IDENTIFIER);
        logMessage(env, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback logMessage) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    return refuse_instantiate(instanceName, env, logMessage, "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateScheduledExecution(
        fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
        fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
        fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
        fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    return refuse_instantiate(instanceName, env, logMessage, "fmi3InstantiateScheduledExecution");
}

fmi3Instance fmi3InstantiateCoSimulation(
        fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
        fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
        fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
        size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment env,
        fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    const char *name = instanceName ? instanceName : "";
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;   /* no event mode, no early return, no intermediate update */
    if (instantiationToken == NULL || strcmp(instantiationToken, NATIVE_GUID) != 0) {
        if (logMessage) {
            char text[512];
            snprintf(text, sizeof text, "fmi3InstantiateCoSimulation: instantiation token %s is "
                     "not this FMU's (%s): another FMU's modelDescription.xml?",
                     instantiationToken ? instantiationToken : "(null)", NATIVE_GUID);
            logMessage(env, fmi3Error, "logStatusError", text);
        }
        return NULL;
    }
    return core_instantiate(name, 3, emit, (void *)logMessage, env, loggingOn,
                            "fmi3InstantiateCoSimulation");
}

void fmi3FreeInstance(fmi3Instance c) { core_free(INST(c)); }

/* -- initialisation, termination --------------------------------------------------------- */
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    CoreStatus status;
    (void)toleranceDefined;
    (void)tolerance;
    if (!allowed(INST(c), "fmi3EnterInitializationMode", 1u << PHASE_INSTANTIATED)) return fmi3Error;
    status = core_setup_experiment(INST(c), "fmi3EnterInitializationMode", startTime,
                                   stopTimeDefined, stopTime);
    if (status != CORE_OK) return S(status);
    return S(core_enter_initialization(INST(c), "fmi3EnterInitializationMode"));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return S(core_exit_initialization(INST(c), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) { return refuse(c, "fmi3EnterEventMode", NO_EVENTS); }

fmi3Status fmi3Terminate(fmi3Instance c) { return S(core_terminate(INST(c), "fmi3Terminate")); }

fmi3Status fmi3Reset(fmi3Instance c) { return S(core_reset(INST(c), "fmi3Reset")); }

/* -- values: Float64 (arrays included), Int32, String; no variable of the other types ---- */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    return S(core_get_doubles(INST(c), "fmi3GetFloat64", CORE_FLOAT64, vr, nvr, values, nValues));
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    return S(core_set_doubles(INST(c), "fmi3SetFloat64", CORE_FLOAT64, vr, nvr, values, nValues));
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    return S(core_get_int32s(INST(c), "fmi3GetInt32", vr, nvr, values, nValues));
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    return S(core_set_int32s(INST(c), "fmi3SetInt32", vr, nvr, values, nValues));
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    if (nValues != nvr)
        return S(fail(INST(c), "fmi3GetString", "nValues = %lu: the %lu value references hold %lu "
                      "values", (unsigned long)nValues, (unsigned long)nvr, (unsigned long)nvr));
    return S(core_get_strings(INST(c), "fmi3GetString", vr, nvr, values));
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    if (nValues != nvr)
        return S(fail(INST(c), "fmi3SetString", "nValues = %lu: the %lu value references hold %lu "
                      "values", (unsigned long)nValues, (unsigned long)nvr, (unsigned long)nvr));
    return S(core_set_strings(INST(c), "fmi3SetString", vr, nvr, values));
}

/* the types these FMUs have no variable of: OK for an empty list, else Error */
#define NO_SUCH_TYPE(NAME, TYPE)                                                       \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,       \
                             TYPE values[], size_t nValues) {                                 \
        (void)values; (void)nValues;                                                          \
        return S(core_no_such_kind(INST(c), "fmi3Get" #NAME, vr, nvr, #NAME));                \
    }                                                                                         \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,       \
                             const TYPE values[], size_t nValues) {                           \
        (void)values; (void)nValues;                                                          \
        return S(core_no_such_kind(INST(c), "fmi3Set" #NAME, vr, nvr, #NAME));                \
    }
NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(Int64, fmi3Int64)
NO_SUCH_TYPE(UInt64, fmi3UInt64)
NO_SUCH_TYPE(Boolean, fmi3Boolean)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return S(core_no_such_kind(INST(c), "fmi3GetBinary", vr, nvr, "Binary"));
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return S(core_no_such_kind(INST(c), "fmi3SetBinary", vr, nvr, "Binary"));
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)values;
    return S(core_no_such_kind(INST(c), "fmi3GetClock", vr, nvr, "Clock"));
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[]) {
    (void)values;
    return S(core_no_such_kind(INST(c), "fmi3SetClock", vr, nvr, "Clock"));
}

/* -- dependencies and derivatives: in modelDescription.xml only --------------------------- */
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference; (void)nDependencies;
    return refuse(c, "fmi3GetNumberOfVariableDependencies", "not provided by this FMU: the "
                  "dependencies are in modelDescription.xml (ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return refuse(c, "fmi3GetVariableDependencies", "not provided by this FMU: the "
                  "dependencies are in modelDescription.xml (ModelStructure)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetDirectionalDerivative", "not provided by this FMU "
                  "(providesDirectionalDerivatives is false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetAdjointDerivative", "not provided by this FMU "
                  "(providesAdjointDerivatives is false)");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return refuse(c, "fmi3GetOutputDerivatives", "not supported (maxOutputDerivativeOrder is 0)");
}

/* -- FMU state (native_state.c) ---------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return S(core_get_state(INST(c), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    return S(core_set_state(INST(c), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return S(core_free_state(INST(c), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    return S(core_serialized_state_size(INST(c), "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    return S(core_serialize_state(INST(c), "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    return S(core_deserialize_state(INST(c), "fmi3DeserializeFMUState", serializedState, size,
                                    FMUState));
}

/* -- configuration mode, clocks, discrete states: none ----------------------------------- */
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return refuse(c, "fmi3EnterConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return refuse(c, "fmi3ExitConfigurationMode", "this FMU has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    return refuse(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return refuse(c, "fmi3EvaluateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return refuse(c, "fmi3UpdateDiscreteStates", NO_EVENTS);
}

/* -- Model Exchange: not this FMU's interface ----------------------------------------------- */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return refuse(c, "fmi3EnterContinuousTimeMode", CS_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return refuse(c, "fmi3CompletedIntegratorStep", CS_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return refuse(c, "fmi3SetTime", CS_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return refuse(c, "fmi3SetContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return refuse(c, "fmi3GetContinuousStateDerivatives", CS_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return refuse(c, "fmi3GetEventIndicators", CS_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return refuse(c, "fmi3GetContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return refuse(c, "fmi3GetNominalsOfContinuousStates", CS_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    (void)nEventIndicators;
    return refuse(c, "fmi3GetNumberOfEventIndicators", CS_ONLY);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    (void)nContinuousStates;
    return refuse(c, "fmi3GetNumberOfContinuousStates", CS_ONLY);
}

/* -- co-simulation ----------------------------------------------------------------------- */
fmi3Status fmi3EnterStepMode(fmi3Instance c) { return refuse(c, "fmi3EnterStepMode", NO_EVENTS); }

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = INST(c);
    CoreStatus status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst != NULL && (eventHandlingNeeded == NULL || terminateSimulation == NULL ||
                         earlyReturn == NULL || lastSuccessfulTime == NULL))
        return refuse(c, "fmi3DoStep", "NULL output argument (eventHandlingNeeded, "
                      "terminateSimulation, earlyReturn, lastSuccessfulTime)");
    status = core_do_step(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (inst != NULL && status != CORE_ERROR) {
        *eventHandlingNeeded = fmi3False;
        *earlyReturn = fmi3False;
        *terminateSimulation = inst->terminated ? fmi3True : fmi3False;
        *lastSuccessfulTime = inst->last_successful_time;
    }
    return S(status);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return refuse(c, "fmi3ActivateModelPartition", "this FMU is for co-simulation only (no "
                  "Scheduled Execution)");
}
