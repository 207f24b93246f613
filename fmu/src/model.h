/* The vehicle plant model: variables, continuous state, PRNG, and the functions the FMI
 * plumbing (instance.c) calls. Independent of the FMI version. */
#ifndef MODEL_H
#define MODEL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "config.h"

/* Everything declared here is internal to the shared library: only the FMI API (declared
 * with FMI2_Export / FMI3_Export in the FMI headers) is exported, with or without
 * -fvisibility=hidden on the compiler's command line. Windows DLLs export dllexport only. */
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#pragma GCC visibility push(hidden)
#define MODEL_VISIBILITY_PUSHED
#endif

/* All FMI variables by name, generated from fmu/variables.py (see variables.h). */
typedef struct {
#define X(name, start) double name;
    REAL_INPUTS(X)
    REAL_OUTPUTS(X)
    REAL_PARAMETERS(X)
#undef X
#define X(name, start) int32_t name;
    INTEGER_PARAMETERS(X)
    ENUMERATION_PARAMETERS(X) /* FMI 2.0 Integer, FMI 3.0 Int64 access; values fit int32 */
#undef X
#define X(name, start) bool name;
    BOOLEAN_PARAMETERS(X)
#undef X
} Variables;

/* Continuous state. x, y: rear-axle centre [m]; yaw: unwrapped [rad]; speed: longitudinal
 * [m/s]; steering: actual front steering angle [rad]; lateral_velocity_cog [m/s] and
 * yaw_rate [rad/s]: the dynamic single-track states (unused by the kinematic model). */
typedef struct {
    double x, y, yaw, speed, steering, lateral_velocity_cog, yaw_rate;
} PlantState;

/* Counter-based noise: the seed's key and the number of sub-steps taken (the sample index). */
typedef struct {
    uint64_t key;
    uint64_t substep;
} Noise;

/* A splitmix64 stream: the bits of one normal sample (model.c). */
typedef struct {
    uint64_t state;
} Stream;

/* Everything an FMU state snapshot has to restore. */
typedef struct {
    double time;
    Variables var;
    PlantState state;
    Noise noise;
} ModelData;

/* Ziggurat tables (Marsaglia & Tsang 2000), constant per instance. */
typedef struct {
    double width[ZIGGURAT_LAYERS];         /* layer width / 2^53 */
    double density[ZIGGURAT_LAYERS + 1];   /* exp(-x_i^2 / 2) at the layer edges */
    uint64_t inner[ZIGGURAT_LAYERS];       /* 2^53 * x_{i+1} / x_i: fast-accept threshold */
} ZigguratTables;

typedef enum {
    ROLE_NONE,        /* no such value reference for this type */
    ROLE_INDEPENDENT, /* time */
    ROLE_INPUT,
    ROLE_OUTPUT,
    ROLE_PARAMETER
} VariableRole;

void ziggurat_init(ZigguratTables *tables);

/* Start values of all variables, time 0. */
void model_set_start_values(ModelData *m);

/* Checks the parameters, sets the initial state from them, seeds the PRNG and computes the
 * outputs (first sensor-noise sample). Returns false and a message on invalid parameters. */
bool model_initialize(ModelData *m, const ZigguratTables *tables, char *error, size_t length);

/* Advances the plant by step_size [s] with the inputs held; updates the outputs (new
 * sensor-noise sample). On failure m is unchanged and a message is returned. */
bool model_do_step(ModelData *m, const ZigguratTables *tables, double step_size, char *error,
                   size_t length);

VariableRole model_real_role(unsigned int vr);
VariableRole model_integer_role(unsigned int vr);
VariableRole model_boolean_role(unsigned int vr);
VariableRole model_enumeration_role(unsigned int vr);
const char *model_variable_name(unsigned int vr);

bool model_get_real(const ModelData *m, unsigned int vr, double *value);
bool model_set_real(ModelData *m, unsigned int vr, double value);
bool model_get_integer(const ModelData *m, unsigned int vr, int32_t *value);
bool model_set_integer(ModelData *m, unsigned int vr, int32_t value);
bool model_get_enumeration(const ModelData *m, unsigned int vr, int64_t *value);
bool model_set_enumeration(ModelData *m, unsigned int vr, int64_t value);
bool model_get_boolean(const ModelData *m, unsigned int vr, bool *value);
bool model_set_boolean(ModelData *m, unsigned int vr, bool value);

#if defined(MODEL_VISIBILITY_PUSHED)
#pragma GCC visibility pop
#endif

#endif /* MODEL_H */
