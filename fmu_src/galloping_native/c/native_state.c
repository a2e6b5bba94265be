/*
 * native_state.c - the FMU state of the one FMI core (native_core.c), for both versions:
 * get, set and free a state, and its serialisation (the front ends' Get/Set/FreeFMUstate,
 * SerializedFMUstateSize, SerializeFMUstate, DeSerializeFMUstate). A state is every value,
 * the flags and the model's own state (native_model_get_state), bit-exact; its serialised
 * form is the same in an FMI 2.0 FMU and its FMI 3.0 twin.
 */
#include <string.h>

#include "native_core.h"

#define STATE_MAGIC 0x474c4e53u   /* "GLNS" */
#define STATE_VERSION 1u

/* an FMU state: every value, the flags and the model's state */
typedef struct {
    uint32_t magic;
    Phase phase;
    double time, last_successful_time;
    int terminated;
    double values[N_VARIABLES];
    unsigned char was_set[N_VARIABLES];
    size_t model_size;
    double *model_state;
} State;

/* -- FMU state ---------------------------------------------------------------------- */
static State *capture(Instance *inst) {
    State *s = (State *)calloc(1, sizeof(State));
    if (s == NULL) return NULL;
    s->model_size = inst->model ? native_model_state_size(inst->model) : 0;
    s->model_state = (double *)calloc(s->model_size ? s->model_size : 1, sizeof(double));
    if (s->model_state == NULL) { free(s); return NULL; }
    s->magic = STATE_MAGIC;
    refresh_outputs(inst);
    s->phase = inst->phase;
    s->time = inst->time;
    s->last_successful_time = inst->last_successful_time;
    s->terminated = inst->terminated;
    memcpy(s->values, inst->values, sizeof s->values);
    memcpy(s->was_set, inst->was_set, sizeof s->was_set);
    if (inst->model) native_model_get_state(inst->model, s->model_state);
    return s;
}

CoreStatus core_get_state(Instance *inst, const char *function, void **FMUstate) {
    State *s;
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (FMUstate == NULL) return fail(inst, function, "NULL FMUstate pointer");
    s = (State *)*FMUstate;
    if (s != NULL && s->magic == STATE_MAGIC) {   /* overwrite a state of ours in place */
        free(s->model_state);
        free(s);
    }
    s = capture(inst);
    if (s == NULL) return fail(inst, function, "out of memory");
    *FMUstate = s;
    return CORE_OK;
}

CoreStatus core_set_state(Instance *inst, const char *function, void *FMUstate) {
    State *s = (State *)FMUstate;
    char error[NATIVE_MESSAGE_SIZE] = "";
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (s == NULL || s->magic != STATE_MAGIC)
        return fail(inst, function, "not an FMU state of %s", NATIVE_MODEL_IDENTIFIER);
    if ((s->phase >= PHASE_STEPPING) != (inst->phase >= PHASE_STEPPING) ||
        (inst->model && native_model_state_size(inst->model) != s->model_size))
        return fail(inst, function, "a state saved in '%s' cannot be set in '%s' (the "
                    "model's parameters are fixed at initialisation)", PHASE_NAME[s->phase],
                    PHASE_NAME[inst->phase]);
    if (inst->model && native_model_set_state(inst->model, s->model_state, error))
        return fail(inst, function, "%s", error);
    inst->phase = s->phase;
    inst->time = s->time;
    inst->last_successful_time = s->last_successful_time;
    inst->terminated = s->terminated;
    memcpy(inst->values, s->values, sizeof inst->values);
    memcpy(inst->was_set, s->was_set, sizeof inst->was_set);
    inst->outputs_stale = 0;
    return CORE_OK;
}

CoreStatus core_free_state(Instance *inst, const char *function, void **FMUstate) {
    State *s;
    if (FMUstate == NULL || *FMUstate == NULL) return CORE_OK;
    s = (State *)*FMUstate;
    if (s->magic != STATE_MAGIC) return fail(inst, function, "not an FMU state of this FMU");
    s->magic = 0;
    free(s->model_state);
    free(s);
    *FMUstate = NULL;
    return CORE_OK;
}

/* serialised: magic, version, N_VARIABLES, model size, phase, terminated (6 x uint32),
 * time, last successful time, values, model state (doubles), was_set (bytes) */
#define HEADER_WORDS 6
static size_t serialized_size(size_t model_size) {
    return HEADER_WORDS * sizeof(uint32_t) + (2 + N_VARIABLES + model_size) * sizeof(double)
           + N_VARIABLES;
}

CoreStatus core_serialized_state_size(Instance *inst, const char *function, void *FMUstate,
                                      size_t *size) {
    State *s = (State *)FMUstate;
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (s == NULL || s->magic != STATE_MAGIC || size == NULL)
        return fail(inst, function, "not an FMU state of this FMU");
    *size = serialized_size(s->model_size);
    return CORE_OK;
}

CoreStatus core_serialize_state(Instance *inst, const char *function, void *FMUstate,
                                unsigned char *data, size_t size) {
    State *s = (State *)FMUstate;
    uint32_t header[HEADER_WORDS];
    char *p = (char *)data;
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (s == NULL || s->magic != STATE_MAGIC)
        return fail(inst, function, "not an FMU state of this FMU");
    if (data == NULL || size < serialized_size(s->model_size))
        return fail(inst, function, "buffer of %lu bytes: needs %lu",
                    (unsigned long)size, (unsigned long)serialized_size(s->model_size));
    header[0] = STATE_MAGIC;
    header[1] = STATE_VERSION;
    header[2] = (uint32_t)N_VARIABLES;
    header[3] = (uint32_t)s->model_size;
    header[4] = (uint32_t)s->phase;
    header[5] = (uint32_t)s->terminated;
    memcpy(p, header, sizeof header); p += sizeof header;
    memcpy(p, &s->time, sizeof(double)); p += sizeof(double);
    memcpy(p, &s->last_successful_time, sizeof(double)); p += sizeof(double);
    memcpy(p, s->values, sizeof s->values); p += sizeof s->values;
    memcpy(p, s->model_state, s->model_size * sizeof(double)); p += s->model_size * sizeof(double);
    memcpy(p, s->was_set, sizeof s->was_set);
    return CORE_OK;
}

CoreStatus core_deserialize_state(Instance *inst, const char *function,
                                  const unsigned char *serializedState, size_t size, void **FMUstate) {
    uint32_t header[HEADER_WORDS];
    const char *p = (const char *)serializedState;
    State *s;
    if (!allowed(inst, function, ANY_PHASE)) return CORE_ERROR;
    if (FMUstate == NULL) return fail(inst, function, "NULL FMUstate pointer");
    if (p == NULL || size < sizeof header)
        return fail(inst, function, "%lu bytes: not a serialised state of %s",
                    (unsigned long)size, NATIVE_MODEL_IDENTIFIER);
    memcpy(header, p, sizeof header);
    if (header[0] != STATE_MAGIC || header[1] != STATE_VERSION || header[2] != N_VARIABLES ||
        header[4] > PHASE_ERROR || size != serialized_size(header[3]))
        return fail(inst, function, "%lu bytes: not a serialised state of this "
                    "FMU and version (%s)", (unsigned long)size, NATIVE_MODEL_IDENTIFIER);
    p += sizeof header;
    s = (State *)calloc(1, sizeof(State));
    if (s == NULL) return fail(inst, function, "out of memory");
    s->model_size = header[3];
    s->model_state = (double *)calloc(s->model_size ? s->model_size : 1, sizeof(double));
    if (s->model_state == NULL) { free(s); return fail(inst, function, "out of memory"); }
    s->magic = STATE_MAGIC;
    s->phase = (Phase)header[4];
    s->terminated = (int)header[5];
    memcpy(&s->time, p, sizeof(double)); p += sizeof(double);
    memcpy(&s->last_successful_time, p, sizeof(double)); p += sizeof(double);
    memcpy(s->values, p, sizeof s->values); p += sizeof s->values;
    memcpy(s->model_state, p, s->model_size * sizeof(double)); p += s->model_size * sizeof(double);
    memcpy(s->was_set, p, sizeof s->was_set);
    *FMUstate = s;
    return CORE_OK;
}
