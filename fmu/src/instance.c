/* The generic FMU instance: everything the FMI 2.0 and FMI 3.0 adapters share. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

#define MESSAGE_LENGTH 512
#define TIME_RELATIVE_TOLERANCE 1e-9 /* currentCommunicationPoint vs the FMU's own time */
#define STATE_MAGIC "VPLANT02" /* 02: counter-based noise state */

typedef struct { /* an FMU state snapshot */
    char magic[8];
    Phase phase;
    double start_time;
    ModelData data;
} Snapshot;

typedef struct { /* header of a serialized snapshot */
    char magic[8];
    char token[48];
    uint64_t size;
} SerializedHeader;

static const char *const PHASE_NAMES[] = {"Instantiated", "InitializationMode", "StepMode",
                                          "Terminated"};

static void log_message(const Instance *instance, Status status, const char *category,
                        const char *format, va_list args) {
    if (!instance || !instance->sink) return;
    char message[MESSAGE_LENGTH];
    vsnprintf(message, sizeof(message), format, args);
    instance->sink(instance, status, category, message);
}

void instance_log_error(const Instance *instance, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_message(instance, STATUS_ERROR, "logStatusError", format, args);
    va_end(args);
}

void instance_log_event(const Instance *instance, const char *format, ...) {
    if (!instance || !instance->logging_on) return;
    va_list args;
    va_start(args, format);
    log_message(instance, STATUS_OK, "logEvents", format, args);
    va_end(args);
}

Instance *instance_new(const char *name, LogSink sink, void *environment, bool logging_on) {
    Instance *instance = (Instance *)calloc(1, sizeof(Instance));
    if (!instance) return NULL;
    const char *instance_name = name ? name : MODEL_IDENTIFIER_STRING;
    instance->name = (char *)malloc(strlen(instance_name) + 1);
    if (!instance->name) {
        free(instance);
        return NULL;
    }
    strcpy(instance->name, instance_name);
    instance->sink = sink;
    instance->environment = environment;
    instance->logging_on = logging_on;
    instance->phase = PHASE_INSTANTIATED;
    model_set_start_values(&instance->data);
    ziggurat_init(&instance->tables);
    instance_log_event(instance, "instantiated");
    return instance;
}

void instance_free(Instance *instance) {
    if (!instance) return;
    free(instance->name);
    free(instance);
}

bool instance_check(const Instance *instance, const char *function, unsigned int allowed_phases) {
    if (!instance) return false;
    if (!(allowed_phases & PHASES(instance->phase))) {
        instance_log_error(instance, "%s must not be called in %s", function,
                           PHASE_NAMES[instance->phase]);
        return false;
    }
    return true;
}

Status instance_enter_initialization(Instance *instance, double start_time) {
    if (!instance_check(instance, "EnterInitializationMode", PHASES(PHASE_INSTANTIATED)))
        return STATUS_ERROR;
    if (!isfinite(start_time)) {
        instance_log_error(instance, "start time must be finite (got %g)", start_time);
        return STATUS_ERROR;
    }
    instance->start_time = start_time;
    instance->data.time = start_time;
    instance->phase = PHASE_INITIALIZATION;
    return STATUS_OK;
}

Status instance_exit_initialization(Instance *instance) {
    if (!instance_check(instance, "ExitInitializationMode", PHASES(PHASE_INITIALIZATION)))
        return STATUS_ERROR;
    char error[MODEL_ERROR_LENGTH];
    if (!model_initialize(&instance->data, &instance->tables, error, sizeof(error))) {
        instance_log_error(instance, "invalid parameters: %s", error);
        return STATUS_ERROR;
    }
    instance->phase = PHASE_STEP;
    instance_log_event(instance, "initialized at t = %g s (seed %d)", instance->data.time,
                       (int)instance->data.var.seed);
    return STATUS_OK;
}

Status instance_do_step(Instance *instance, double current_time, double step_size) {
    if (!instance_check(instance, "DoStep", PHASES(PHASE_STEP))) return STATUS_ERROR;
    const double time = instance->data.time;
    if (!isfinite(current_time) ||
        fabs(current_time - time) > TIME_RELATIVE_TOLERANCE * fmax(1.0, fabs(time))) {
        instance_log_error(instance,
                           "currentCommunicationPoint = %.17g s does not match the FMU time "
                           "%.17g s",
                           current_time, time);
        return STATUS_ERROR;
    }
    char error[MODEL_ERROR_LENGTH];
    if (!model_do_step(&instance->data, &instance->tables, step_size, error, sizeof(error))) {
        instance_log_error(instance, "DoStep at t = %g s: %s", time, error);
        return STATUS_ERROR;
    }
    instance->data.time = current_time + step_size;
    return STATUS_OK;
}

Status instance_terminate(Instance *instance) {
    if (!instance_check(instance, "Terminate", PHASES(PHASE_INITIALIZATION) | PHASES(PHASE_STEP)))
        return STATUS_ERROR;
    instance->phase = PHASE_TERMINATED;
    return STATUS_OK;
}

Status instance_reset(Instance *instance) {
    if (!instance) return STATUS_ERROR;
    model_set_start_values(&instance->data);
    instance->start_time = 0.0;
    instance->phase = PHASE_INSTANTIATED;
    instance_log_event(instance, "reset to the start values");
    return STATUS_OK;
}

/* ------------------------------------------------------------------ variable access */

/* Outputs read before ExitInitializationMode are computed on a scratch copy. */
static Status data_for_reading(Instance *instance, const ModelData **data, ModelData *scratch,
                               bool needs_outputs) {
    *data = &instance->data;
    if (!needs_outputs || instance->phase == PHASE_STEP || instance->phase == PHASE_TERMINATED)
        return STATUS_OK;
    *scratch = instance->data;
    char error[MODEL_ERROR_LENGTH];
    if (!model_initialize(scratch, &instance->tables, error, sizeof(error))) {
        instance_log_error(instance, "cannot compute initial outputs: %s", error);
        return STATUS_ERROR;
    }
    *data = scratch;
    return STATUS_OK;
}

Status instance_get_real(Instance *instance, const unsigned int vr[], size_t n, double value[]) {
    if (!instance_check(instance, "GetReal/GetFloat64", ANY_PHASE)) return STATUS_ERROR;
    if (n > 0 && (!vr || !value)) {
        instance_log_error(instance, "GetReal/GetFloat64: NULL array");
        return STATUS_ERROR;
    }
    bool needs_outputs = false;
    for (size_t i = 0; i < n; i++) {
        const VariableRole role = model_real_role(vr[i]);
        if (role == ROLE_NONE) {
            instance_log_error(instance, "GetReal/GetFloat64: unknown value reference %u", vr[i]);
            return STATUS_ERROR;
        }
        needs_outputs = needs_outputs || role == ROLE_OUTPUT;
    }
    const ModelData *data;
    ModelData scratch;
    const Status status = data_for_reading(instance, &data, &scratch, needs_outputs);
    if (status != STATUS_OK) return status;
    for (size_t i = 0; i < n; i++) model_get_real(data, vr[i], &value[i]);
    return STATUS_OK;
}

/* Whether a variable with this role may be set now; logs the reason if not. */
static bool settable(const Instance *instance, unsigned int vr, VariableRole role,
                     const char *type) {
    switch (role) {
    case ROLE_NONE:
        instance_log_error(instance, "Set%s: unknown value reference %u", type, vr);
        return false;
    case ROLE_INDEPENDENT:
    case ROLE_OUTPUT:
        instance_log_error(instance, "Set%s: %s (value reference %u) cannot be set", type,
                           model_variable_name(vr), vr);
        return false;
    case ROLE_PARAMETER:
        if (instance->phase == PHASE_INSTANTIATED || instance->phase == PHASE_INITIALIZATION)
            return true;
        instance_log_error(instance,
                           "Set%s: parameter %s is fixed; set it before ExitInitializationMode",
                           type, model_variable_name(vr));
        return false;
    case ROLE_INPUT:
        if (instance->phase != PHASE_TERMINATED) return true;
        instance_log_error(instance, "Set%s: %s cannot be set after Terminate", type,
                           model_variable_name(vr));
        return false;
    }
    return false;
}

Status instance_set_real(Instance *instance, const unsigned int vr[], size_t n,
                         const double value[]) {
    if (!instance_check(instance, "SetReal/SetFloat64", ANY_PHASE)) return STATUS_ERROR;
    if (n > 0 && (!vr || !value)) {
        instance_log_error(instance, "SetReal/SetFloat64: NULL array");
        return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) { /* all or nothing */
        if (!settable(instance, vr[i], model_real_role(vr[i]), "Real/SetFloat64")) {
            return STATUS_ERROR;
        }
        if (!isfinite(value[i])) {
            instance_log_error(instance, "SetReal/SetFloat64: %s must be finite (got %g)",
                               model_variable_name(vr[i]), value[i]);
            return STATUS_ERROR;
        }
    }
    for (size_t i = 0; i < n; i++) model_set_real(&instance->data, vr[i], value[i]);
    return STATUS_OK;
}

Status instance_get_integer(Instance *instance, const unsigned int vr[], size_t n,
                            int32_t value[]) {
    if (!instance_check(instance, "GetInteger/GetInt32", ANY_PHASE)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!model_get_integer(&instance->data, vr[i], &value[i])) {
            instance_log_error(instance, "GetInteger/GetInt32: unknown value reference %u", vr[i]);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

Status instance_set_integer(Instance *instance, const unsigned int vr[], size_t n,
                            const int32_t value[]) {
    if (!instance_check(instance, "SetInteger/SetInt32", ANY_PHASE)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!settable(instance, vr[i], model_integer_role(vr[i]), "Integer/SetInt32"))
            return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) model_set_integer(&instance->data, vr[i], value[i]);
    return STATUS_OK;
}

Status instance_get_enumeration(Instance *instance, const unsigned int vr[], size_t n,
                                int64_t value[]) {
    if (!instance_check(instance, "GetInteger/GetInt64", ANY_PHASE)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!model_get_enumeration(&instance->data, vr[i], &value[i])) {
            instance_log_error(instance, "GetInteger/GetInt64: unknown value reference %u", vr[i]);
            return STATUS_ERROR;
        }
    }
    return STATUS_OK;
}

Status instance_set_enumeration(Instance *instance, const unsigned int vr[], size_t n,
                                const int64_t value[]) {
    if (!instance_check(instance, "SetInteger/SetInt64", ANY_PHASE)) return STATUS_ERROR;
    for (size_t i = 0; i < n; i++) {
        if (!settable(instance, vr[i], model_enumeration_role(vr[i]), "Integer/SetInt64"))
            return STATUS_ERROR;
    }
    for (size_t i = 0; i < n; i++) model_set_enumeration(&instance->data, vr[i], value[i]);
    return STATUS_OK;
}

Status instance_get_boolean(Instance *instance, unsigned int vr, bool *value) {
    if (!instance_check(instance, "GetBoolean", ANY_PHASE)) return STATUS_ERROR;
    if (!model_get_boolean(&instance->data, vr, value)) {
        instance_log_error(instance, "GetBoolean: unknown value reference %u", vr);
        return STATUS_ERROR;
    }
    return STATUS_OK;
}

Status instance_set_boolean(Instance *instance, unsigned int vr, bool value) {
    if (!instance_check(instance, "SetBoolean", ANY_PHASE)) return STATUS_ERROR;
    if (!settable(instance, vr, model_boolean_role(vr), "Boolean")) return STATUS_ERROR;
    model_set_boolean(&instance->data, vr, value);
    return STATUS_OK;
}

/* ------------------------------------------------------------------ FMU state */

Status instance_get_state(Instance *instance, void **state) {
    if (!instance_check(instance, "GetFMUState", ANY_PHASE)) return STATUS_ERROR;
    if (!state) {
        instance_log_error(instance, "GetFMUState: NULL state pointer");
        return STATUS_ERROR;
    }
    Snapshot *snapshot = (Snapshot *)*state;
    if (!snapshot) {
        snapshot = (Snapshot *)calloc(1, sizeof(Snapshot));
        if (!snapshot) {
            instance_log_error(instance, "GetFMUState: out of memory");
            return STATUS_ERROR;
        }
    } else if (memcmp(snapshot->magic, STATE_MAGIC, sizeof(snapshot->magic)) != 0) {
        instance_log_error(instance, "GetFMUState: the state to overwrite is not a plant state");
        return STATUS_ERROR;
    }
    memcpy(snapshot->magic, STATE_MAGIC, sizeof(snapshot->magic));
    snapshot->phase = instance->phase;
    snapshot->start_time = instance->start_time;
    snapshot->data = instance->data;
    *state = snapshot;
    instance_log_event(instance, "FMU state saved at t = %g s", instance->data.time);
    return STATUS_OK;
}

Status instance_set_state(Instance *instance, const void *state) {
    if (!instance_check(instance, "SetFMUState", ANY_PHASE)) return STATUS_ERROR;
    const Snapshot *snapshot = (const Snapshot *)state;
    if (!snapshot || memcmp(snapshot->magic, STATE_MAGIC, sizeof(snapshot->magic)) != 0) {
        instance_log_error(instance, "SetFMUState: not a state of this FMU");
        return STATUS_ERROR;
    }
    instance->phase = snapshot->phase;
    instance->start_time = snapshot->start_time;
    instance->data = snapshot->data;
    instance_log_event(instance, "FMU state restored to t = %g s", instance->data.time);
    return STATUS_OK;
}

Status instance_free_state(Instance *instance, void **state) {
    if (!instance) return STATUS_ERROR;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return STATUS_OK;
}

size_t instance_serialized_size(void) { return sizeof(SerializedHeader) + sizeof(Snapshot); }

Status instance_serialize(Instance *instance, const void *state, char *buffer, size_t size) {
    if (!instance_check(instance, "SerializeFMUState", ANY_PHASE)) return STATUS_ERROR;
    const Snapshot *snapshot = (const Snapshot *)state;
    if (!snapshot || memcmp(snapshot->magic, STATE_MAGIC, sizeof(snapshot->magic)) != 0) {
        instance_log_error(instance, "SerializeFMUState: not a state of this FMU");
        return STATUS_ERROR;
    }
    if (!buffer || size < instance_serialized_size()) {
        instance_log_error(instance, "SerializeFMUState: buffer of %zu bytes, need %zu", size,
                           instance_serialized_size());
        return STATUS_ERROR;
    }
    SerializedHeader header;
    memset(&header, 0, sizeof(header));
    memcpy(header.magic, STATE_MAGIC, sizeof(header.magic));
    strncpy(header.token, INSTANTIATION_TOKEN, sizeof(header.token) - 1);
    header.size = sizeof(Snapshot);
    memcpy(buffer, &header, sizeof(header));
    memcpy(buffer + sizeof(header), snapshot, sizeof(Snapshot));
    return STATUS_OK;
}

Status instance_deserialize(Instance *instance, const char *buffer, size_t size, void **state) {
    if (!instance_check(instance, "DeserializeFMUState", ANY_PHASE)) return STATUS_ERROR;
    if (!state) {
        instance_log_error(instance, "DeserializeFMUState: NULL state pointer");
        return STATUS_ERROR;
    }
    SerializedHeader header;
    if (!buffer || size != instance_serialized_size()) {
        instance_log_error(instance, "DeserializeFMUState: %zu bytes, expected %zu", size,
                           instance_serialized_size());
        return STATUS_ERROR;
    }
    memcpy(&header, buffer, sizeof(header));
    if (memcmp(header.magic, STATE_MAGIC, sizeof(header.magic)) != 0 ||
        strncmp(header.token, INSTANTIATION_TOKEN, sizeof(header.token)) != 0 ||
        header.size != sizeof(Snapshot)) {
        instance_log_error(instance,
                           "DeserializeFMUState: not a serialized state of this FMU version");
        return STATUS_ERROR;
    }
    Snapshot decoded;
    memcpy(&decoded, buffer + sizeof(header), sizeof(Snapshot));
    if (memcmp(decoded.magic, STATE_MAGIC, sizeof(decoded.magic)) != 0 ||
        decoded.phase > PHASE_TERMINATED) {
        instance_log_error(instance, "DeserializeFMUState: corrupt state");
        return STATUS_ERROR;
    }
    Snapshot *snapshot = (Snapshot *)*state; /* a previous state may be reused */
    if (snapshot && memcmp(snapshot->magic, STATE_MAGIC, sizeof(snapshot->magic)) != 0) {
        instance_log_error(instance, "DeserializeFMUState: the state to reuse is not a plant state");
        return STATUS_ERROR;
    }
    if (!snapshot) snapshot = (Snapshot *)malloc(sizeof(Snapshot));
    if (!snapshot) {
        instance_log_error(instance, "DeserializeFMUState: out of memory");
        return STATUS_ERROR;
    }
    *snapshot = decoded;
    *state = snapshot;
    return STATUS_OK;
}

Status instance_not_supported(const Instance *instance, const char *function) {
    instance_log_error(instance, "%s is not supported by this co-simulation FMU", function);
    return STATUS_ERROR;
}
