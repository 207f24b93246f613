/* Vehicle plant: the model equations (the only model-specific C file).
 *
 * Kinematic bicycle of Alcala et al., eq. 1, in standard axes (x' = v cos yaw, y' = v sin yaw;
 * the paper's eq. 1 swaps x and y), reference point the rear-axle centre:
 *     x'   = v cos(yaw) - vy_r sin(yaw)
 *     y'   = v sin(yaw) + vy_r cos(yaw)
 *     yaw' = r
 * kinematic (model 0):  r = v tan(delta) / l,  vy_r = 0.
 * dynamic single-track with linear tyres (model 1), states vy (CoG lateral velocity), r:
 *     alpha_f = delta - (vy + a r) / v,  alpha_r = -(vy - b r) / v
 *     vy' = (Cf alpha_f + Cr alpha_r) / m - v r,  r' = (a Cf alpha_f - b Cr alpha_r) / Iz
 * blended with the kinematic model by lambda(v) = clip((v - v_low) / (v_high - v_low), 0, 1):
 *     yaw' = lambda r + (1 - lambda) v tan(delta) / l,  vy_r = lambda (vy - b r),
 * and the tyre model evaluated at max(v, v_low), so nothing divides by v as v -> 0.
 *
 * Actuators (exact solution for a held command u, no integration error):
 *     delta' = clip((clip(u_delta, +-delta_max) - delta) / tau_delta, +-delta_rate_max)
 *     v'     = clip((clip(u_v, v_min, v_max) - v) / tau_v, -decel_max, accel_max)
 * tau = 0 means no lag: the state moves to the target at the rate limit.
 * The pose (and vy, r) is integrated by RK4 at integration_step with the exact actuator
 * trajectories as inputs; the last sub-step of a communication step may be shorter.
 *
 * Noise: process noise std * sqrt(h) * N(0,1) added to x, y, yaw, v after every sub-step;
 * sensor noise drawn once per communication point and held. Every N(0,1) sample is addressed
 * by (seed, k, channel), k = the number of sub-steps taken so far (counter-based: a
 * splitmix64 stream started at a hash of the three, fed to a Ziggurat sampler), so the same
 * seed gives the same trajectory whatever the communication step size, as long as it is a
 * whole number of integration steps.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"

#define PI 3.141592653589793
#define TWO_PI 6.283185307179586
#define SMALL_ANGLE 0.01            /* rad: below it, sin/cos/tan offsets use Taylor series */
#define ZIGGURAT_R 3.6541528853610088 /* start of the tail for 256 layers */
#define ZIGGURAT_V 4.92867323399e-3   /* area of each layer */
#define TWO_POW_MINUS_53 1.1102230246251565e-16
#define TWO_POW_53 9007199254740992.0

/* ------------------------------------------------------------------ counter-based noise */

/* splitmix64's finalizer (Steele, Lea & Flood 2014): a bijective 64-bit mix. */
static uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

#define GOLDEN_GAMMA 0x9e3779b97f4a7c15ULL

static uint64_t noise_key(int32_t seed) { return mix64((uint64_t)(uint32_t)seed ^ GOLDEN_GAMMA); }

/* The bits of one normal sample: a splitmix64 stream that starts at a hash of the seed key,
 * the sub-step index and the channel, so every sample is addressed by (seed, index, channel)
 * and does not depend on how many samples came before (the communication step size). */
static Stream noise_stream(const Noise *noise, uint64_t index, unsigned int channel) {
    Stream stream;
    stream.state = mix64(noise->key ^ mix64(index * NOISE_CHANNELS + channel + 1u));
    return stream;
}

static uint64_t stream_next(Stream *stream) {
    stream->state += GOLDEN_GAMMA;
    return mix64(stream->state);
}

static double uniform(Stream *stream) { /* [0, 1) */
    return (double)(stream_next(stream) >> 11) * TWO_POW_MINUS_53;
}

static double uniform_open_zero(Stream *stream) { /* (0, 1] */
    return (double)((stream_next(stream) >> 11) + 1) * TWO_POW_MINUS_53;
}

void ziggurat_init(ZigguratTables *t) {
    double edge[ZIGGURAT_LAYERS + 1]; /* x_0 (virtual base width) > x_1 = R > ... > x_N = 0 */
    edge[0] = ZIGGURAT_V / exp(-0.5 * ZIGGURAT_R * ZIGGURAT_R);
    edge[1] = ZIGGURAT_R;
    for (int i = 1; i < ZIGGURAT_LAYERS - 1; i++) {
        edge[i + 1] = sqrt(-2.0 * log(ZIGGURAT_V / edge[i] + exp(-0.5 * edge[i] * edge[i])));
    }
    edge[ZIGGURAT_LAYERS] = 0.0;
    for (int i = 0; i <= ZIGGURAT_LAYERS; i++) t->density[i] = exp(-0.5 * edge[i] * edge[i]);
    for (int i = 0; i < ZIGGURAT_LAYERS; i++) {
        t->width[i] = edge[i] * TWO_POW_MINUS_53;
        t->inner[i] = (uint64_t)(edge[i + 1] / edge[i] * TWO_POW_53);
    }
}

/* Standard normal sample: layer from bits 0-7, sign from bit 8, abscissa from bits 11-63. */
static double standard_normal(Stream *stream, const ZigguratTables *t) {
    for (;;) {
        const uint64_t bits = stream_next(stream);
        const unsigned layer = (unsigned)(bits & (ZIGGURAT_LAYERS - 1));
        const double sign = ((bits >> 8) & 1u) ? -1.0 : 1.0;
        const uint64_t mantissa = bits >> 11;
        const double x = (double)mantissa * t->width[layer];
        if (mantissa < t->inner[layer]) return sign * x; /* inside the layer's rectangle */
        if (layer == 0) { /* tail beyond R, Marsaglia (1964) */
            double tail, height;
            do {
                tail = -log(uniform_open_zero(stream)) / ZIGGURAT_R;
                height = -log(uniform_open_zero(stream));
            } while (2.0 * height < tail * tail);
            return sign * (ZIGGURAT_R + tail);
        }
        const double y = t->density[layer] +
                         uniform(stream) * (t->density[layer + 1] - t->density[layer]);
        if (y < exp(-0.5 * x * x)) return sign * x; /* wedge: under the density */
    }
}

/* The standard normal sample of (index, channel). */
static double noise_sample(const Noise *noise, uint64_t index, unsigned int channel,
                           const ZigguratTables *tables) {
    Stream stream = noise_stream(noise, index, channel);
    return standard_normal(&stream, tables);
}

/* ------------------------------------------------------------------ small helpers */

static double clip(double value, double low, double high) {
    return value < low ? low : (value > high ? high : value);
}

static double wrap_angle(double angle) { /* to [-pi, pi) */
    double wrapped = angle - TWO_PI * floor((angle + PI) / TWO_PI);
    if (wrapped >= PI) wrapped -= TWO_PI;
    if (wrapped < -PI) wrapped += TWO_PI;
    return wrapped;
}

/* cos and sin of (angle0 + offset) from c0 = cos(angle0), s0 = sin(angle0). RK4 stage offsets
 * are tiny (h * yaw rate), so Taylor series replace libm calls (truncation < 1e-19). */
static void rotate(double c0, double s0, double offset, double *c, double *s) {
    double co, so;
    if (fabs(offset) < SMALL_ANGLE) {
        const double o2 = offset * offset;
        co = 1.0 - o2 / 2.0 * (1.0 - o2 / 12.0 * (1.0 - o2 / 30.0));
        so = offset * (1.0 - o2 / 6.0 * (1.0 - o2 / 20.0 * (1.0 - o2 / 42.0)));
    } else {
        co = cos(offset);
        so = sin(offset);
    }
    *c = c0 * co - s0 * so;
    *s = s0 * co + c0 * so;
}

/* tan(angle0 + offset) from t0 = tan(angle0) by the addition theorem. */
static double tan_offset(double t0, double angle0, double offset) {
    if (offset == 0.0) return t0;
    if (fabs(offset) >= SMALL_ANGLE) return tan(angle0 + offset);
    const double o2 = offset * offset;
    const double to =
        offset * (1.0 + o2 * (1.0 / 3.0 + o2 * (2.0 / 15.0 + o2 * (17.0 / 315.0 + o2 * 62.0 / 2835.0))));
    return (t0 + to) / (1.0 - t0 * to);
}

/* Exact solution after h of  z' = clip((u - z) / tau, -rate_down, rate_up)  for constant u:
 * at the rate limit until |u - z| = tau * rate, then exponential. decay = exp(-h / tau)
 * (0 for tau = 0), precomputed by the caller for the usual sub-step. */
static double first_order_rate_limited(double z, double u, double tau, double rate_up,
                                       double rate_down, double h, double decay) {
    const double error = u - z;
    const double direction = error > 0.0 ? 1.0 : -1.0;
    const double rate = error > 0.0 ? rate_up : rate_down;
    const double linear_error = tau * rate; /* below this |error| the filter is linear */
    if (fabs(error) <= linear_error) return u - error * decay;
    const double saturated_time = (fabs(error) - linear_error) / rate;
    if (saturated_time >= h) return z + direction * rate * h;
    if (tau == 0.0) return u;
    return u - direction * linear_error * exp(-(h - saturated_time) / tau);
}

static double blend_factor(const Variables *v, double speed) { /* lambda(v) */
    if (v->blend_speed_high > v->blend_speed_low) {
        return clip((speed - v->blend_speed_low) / (v->blend_speed_high - v->blend_speed_low),
                    0.0, 1.0);
    }
    return speed >= v->blend_speed_high ? 1.0 : 0.0;
}

/* ------------------------------------------------------------------ the model equations */

typedef struct {
    double x, y, yaw, lateral_velocity_cog, yaw_rate;
} Motion;

typedef struct { /* actuator outputs at an RK4 stage time */
    double speed, steering, tan_steering;
} Actuation;

typedef struct { /* reciprocals of parameters, computed once per doStep */
    double inv_wheelbase, inv_mass, inv_yaw_inertia;
} Reciprocals;

/* Right-hand side of the pose (and dynamic-state) equations, see the header comment. */
static void motion_derivative(const Variables *v, const Reciprocals *inv, const Actuation *u,
                              const Motion *s, double cos_yaw, double sin_yaw, Motion *ds) {
    const double kinematic_yaw_rate = u->speed * u->tan_steering * inv->inv_wheelbase;
    if (v->vehicle_model == MODEL_KINEMATIC) {
        ds->x = u->speed * cos_yaw;
        ds->y = u->speed * sin_yaw;
        ds->yaw = kinematic_yaw_rate;
        ds->lateral_velocity_cog = 0.0;
        ds->yaw_rate = 0.0;
        return;
    }
    const double a = v->cog_to_front, b = v->cog_to_rear;
    const double tyre_speed = u->speed > v->blend_speed_low ? u->speed : v->blend_speed_low;
    const double inv_tyre_speed = 1.0 / tyre_speed;
    const double slip_front =
        u->steering - (s->lateral_velocity_cog + a * s->yaw_rate) * inv_tyre_speed;
    const double slip_rear = -(s->lateral_velocity_cog - b * s->yaw_rate) * inv_tyre_speed;
    const double force_front = v->cornering_stiffness_front * slip_front;
    const double force_rear = v->cornering_stiffness_rear * slip_rear;
    ds->lateral_velocity_cog = (force_front + force_rear) * inv->inv_mass - tyre_speed * s->yaw_rate;
    ds->yaw_rate = (a * force_front - b * force_rear) * inv->inv_yaw_inertia;

    const double lambda = blend_factor(v, u->speed);
    const double rear_lateral_velocity = lambda * (s->lateral_velocity_cog - b * s->yaw_rate);
    ds->x = u->speed * cos_yaw - rear_lateral_velocity * sin_yaw;
    ds->y = u->speed * sin_yaw + rear_lateral_velocity * cos_yaw;
    ds->yaw = lambda * s->yaw_rate + (1.0 - lambda) * kinematic_yaw_rate;
}

static void motion_axpy(Motion *out, const Motion *s, double h, const Motion *d) {
    out->x = s->x + h * d->x;
    out->y = s->y + h * d->y;
    out->yaw = s->yaw + h * d->yaw;
    out->lateral_velocity_cog = s->lateral_velocity_cog + h * d->lateral_velocity_cog;
    out->yaw_rate = s->yaw_rate + h * d->yaw_rate;
}

typedef struct { /* exp(-h / tau) for the sub-step and its half; sqrt(h) for the noise */
    double steering_full, steering_half, speed_full, speed_half, root_h;
} Decays;

static double decay_of(double h, double tau) { return tau > 0.0 ? exp(-h / tau) : 0.0; }

static Decays decays_for(const Variables *v, double h) {
    Decays d;
    d.steering_full = decay_of(h, v->tau_steering);
    d.steering_half = decay_of(0.5 * h, v->tau_steering);
    d.speed_full = decay_of(h, v->tau_speed);
    d.speed_half = decay_of(0.5 * h, v->tau_speed);
    d.root_h = sqrt(h);
    return d;
}

typedef struct {
    double steering_target, speed_target;
} Targets;

typedef struct { /* tan(steering), cos(yaw), sin(yaw) of the current state, carried along */
    double tan_steering, cos_yaw, sin_yaw;
} Trig;

/* One RK4 sub-step of length h; updates the carried trigonometric values. */
static void sub_step(ModelData *m, const ZigguratTables *tables, const Reciprocals *inv,
                     const Targets *target, double h, const Decays *decay, Trig *trig) {
    const double tan_start = trig->tan_steering;
    const Variables *v = &m->var;
    PlantState *st = &m->state;

    Actuation u0, um, u1; /* start, middle and end of the sub-step */
    u0.speed = st->speed;
    u0.steering = st->steering;
    u0.tan_steering = tan_start;
    um.steering = first_order_rate_limited(st->steering, target->steering_target, v->tau_steering,
                                           v->steering_rate_max, v->steering_rate_max, 0.5 * h,
                                           decay->steering_half);
    u1.steering = first_order_rate_limited(st->steering, target->steering_target, v->tau_steering,
                                           v->steering_rate_max, v->steering_rate_max, h,
                                           decay->steering_full);
    um.speed = first_order_rate_limited(st->speed, target->speed_target, v->tau_speed,
                                        v->accel_max, v->decel_max, 0.5 * h, decay->speed_half);
    u1.speed = first_order_rate_limited(st->speed, target->speed_target, v->tau_speed,
                                        v->accel_max, v->decel_max, h, decay->speed_full);
    um.tan_steering = tan_offset(tan_start, st->steering, um.steering - st->steering);
    u1.tan_steering = tan_offset(tan_start, st->steering, u1.steering - st->steering);

    const Motion s0 = {st->x, st->y, st->yaw, st->lateral_velocity_cog, st->yaw_rate};
    const double c0 = trig->cos_yaw, sn0 = trig->sin_yaw;
    Motion k1, k2, k3, k4, stage;
    double c, sn;

    motion_derivative(v, inv, &u0, &s0, c0, sn0, &k1);
    motion_axpy(&stage, &s0, 0.5 * h, &k1);
    rotate(c0, sn0, 0.5 * h * k1.yaw, &c, &sn);
    motion_derivative(v, inv, &um, &stage, c, sn, &k2);
    motion_axpy(&stage, &s0, 0.5 * h, &k2);
    rotate(c0, sn0, 0.5 * h * k2.yaw, &c, &sn);
    motion_derivative(v, inv, &um, &stage, c, sn, &k3);
    motion_axpy(&stage, &s0, h, &k3);
    rotate(c0, sn0, h * k3.yaw, &c, &sn);
    motion_derivative(v, inv, &u1, &stage, c, sn, &k4);

    const double w = h / 6.0;
    st->x = s0.x + w * (k1.x + 2.0 * k2.x + 2.0 * k3.x + k4.x);
    st->y = s0.y + w * (k1.y + 2.0 * k2.y + 2.0 * k3.y + k4.y);
    st->yaw = s0.yaw + w * (k1.yaw + 2.0 * k2.yaw + 2.0 * k3.yaw + k4.yaw);
    st->lateral_velocity_cog =
        s0.lateral_velocity_cog + w * (k1.lateral_velocity_cog + 2.0 * k2.lateral_velocity_cog +
                                       2.0 * k3.lateral_velocity_cog + k4.lateral_velocity_cog);
    st->yaw_rate =
        s0.yaw_rate + w * (k1.yaw_rate + 2.0 * k2.yaw_rate + 2.0 * k3.yaw_rate + k4.yaw_rate);
    st->steering = u1.steering;
    st->speed = u1.speed;

    if (v->noise_enabled) { /* Wiener increments std * sqrt(h) * N(0, 1), keyed to sub-step k */
        const double root_h = decay->root_h;
        const uint64_t k = m->noise.substep;
        st->x += v->process_noise_xy * root_h * noise_sample(&m->noise, k, CHANNEL_X, tables);
        st->y += v->process_noise_xy * root_h * noise_sample(&m->noise, k, CHANNEL_Y, tables);
        st->yaw +=
            v->process_noise_yaw * root_h * noise_sample(&m->noise, k, CHANNEL_YAW, tables);
        st->speed +=
            v->process_noise_speed * root_h * noise_sample(&m->noise, k, CHANNEL_SPEED, tables);
        st->speed = clip(st->speed, v->speed_min, v->speed_max);
    }
    m->noise.substep += 1;
    trig->tan_steering = u1.tan_steering;
    rotate(c0, sn0, st->yaw - s0.yaw, &trig->cos_yaw, &trig->sin_yaw);
}

static double true_yaw_rate(const Variables *v, const PlantState *st) {
    const double kinematic = st->speed * tan(st->steering) / v->wheelbase;
    if (v->vehicle_model == MODEL_KINEMATIC) return kinematic;
    const double lambda = blend_factor(v, st->speed);
    return lambda * st->yaw_rate + (1.0 - lambda) * kinematic;
}

/* Outputs at a communication point: true values, then measured = true + sensor noise. */
static void update_outputs(ModelData *m, const ZigguratTables *tables) {
    Variables *v = &m->var;
    const PlantState *st = &m->state;
    v->x_true = st->x;
    v->y_true = st->y;
    v->yaw_true = wrap_angle(st->yaw);
    v->speed_true = st->speed;
    v->yaw_rate_true = true_yaw_rate(v, st);
    v->steering_angle = st->steering;
    v->lateral_velocity =
        v->vehicle_model == MODEL_KINEMATIC
            ? 0.0
            : blend_factor(v, st->speed) * (st->lateral_velocity_cog - v->cog_to_rear * st->yaw_rate);
    if (!v->noise_enabled) {
        v->x = v->x_true;
        v->y = v->y_true;
        v->yaw = v->yaw_true;
        v->speed = v->speed_true;
        v->yaw_rate = v->yaw_rate_true;
        return;
    }
    /* keyed to the number of sub-steps so far: the same sample at the same time whatever
     * the communication step */
    const Noise *noise = &m->noise;
    const uint64_t k = noise->substep;
    v->x = st->x + v->noise_x * noise_sample(noise, k, CHANNEL_SENSOR_X, tables);
    v->y = st->y + v->noise_y * noise_sample(noise, k, CHANNEL_SENSOR_Y, tables);
    v->yaw =
        wrap_angle(st->yaw + v->noise_yaw * noise_sample(noise, k, CHANNEL_SENSOR_YAW, tables));
    v->speed = st->speed + v->noise_speed * noise_sample(noise, k, CHANNEL_SENSOR_SPEED, tables);
    v->yaw_rate = v->yaw_rate_true +
                  v->noise_yaw_rate * noise_sample(noise, k, CHANNEL_SENSOR_YAW_RATE, tables);
}

static Targets targets_of(const Variables *v) {
    Targets t;
    t.steering_target = clip(v->steering_cmd, -v->steering_max, v->steering_max);
    t.speed_target = clip(v->speed_cmd, v->speed_min, v->speed_max);
    return t;
}

/* Speed-filter derivative at the current state (tau_speed > 0). */
static double filter_acceleration(const Variables *v, double speed) {
    return clip((clip(v->speed_cmd, v->speed_min, v->speed_max) - speed) / v->tau_speed,
                -v->decel_max, v->accel_max);
}

/* ------------------------------------------------------------------ parameters */

#define FAIL(...)                                                                                 \
    do {                                                                                          \
        snprintf(error, length, __VA_ARGS__);                                                     \
        return false;                                                                             \
    } while (0)

static bool check_parameters(const Variables *v, char *error, size_t length) {
#define X(name, start)                                                                            \
    if (!isfinite(v->name)) FAIL(#name " must be finite (got %g)", v->name);
    REAL_PARAMETERS(X)
    REAL_INPUTS(X)
#undef X
    if (v->vehicle_model != MODEL_KINEMATIC && v->vehicle_model != MODEL_DYNAMIC)
        FAIL("parameter vehicle_model must be 0 (kinematic) or 1 (dynamic) (got %d)",
             (int)v->vehicle_model);
    if (v->wheelbase <= 0.0) FAIL("parameter wheelbase must be > 0 m (got %g)", v->wheelbase);
    if (v->tau_steering < 0.0)
        FAIL("parameter tau_steering must be >= 0 s (got %g)", v->tau_steering);
    if (v->tau_speed < 0.0) FAIL("parameter tau_speed must be >= 0 s (got %g)", v->tau_speed);
    if (v->steering_max <= 0.0 || v->steering_max >= 0.5 * PI)
        FAIL("parameter steering_max must be in (0, pi/2) rad (got %g)", v->steering_max);
    if (v->steering_rate_max <= 0.0)
        FAIL("parameter steering_rate_max must be > 0 rad/s (got %g)", v->steering_rate_max);
    if (v->speed_min > v->speed_max)
        FAIL("parameter speed_min (%g) must be <= speed_max (%g)", v->speed_min, v->speed_max);
    if (v->accel_max <= 0.0) FAIL("parameter accel_max must be > 0 m/s2 (got %g)", v->accel_max);
    if (v->decel_max <= 0.0) FAIL("parameter decel_max must be > 0 m/s2 (got %g)", v->decel_max);
    if (v->integration_step <= 0.0)
        FAIL("parameter integration_step must be > 0 s (got %g)", v->integration_step);
    const double noise[] = {v->noise_x, v->noise_y, v->noise_yaw, v->noise_speed,
                            v->noise_yaw_rate, v->process_noise_xy, v->process_noise_yaw,
                            v->process_noise_speed};
    const char *const noise_names[] = {"noise_x", "noise_y", "noise_yaw", "noise_speed",
                                       "noise_yaw_rate", "process_noise_xy",
                                       "process_noise_yaw", "process_noise_speed"};
    for (size_t i = 0; i < sizeof(noise) / sizeof(noise[0]); i++) {
        if (noise[i] < 0.0)
            FAIL("parameter %s must be >= 0 (a standard deviation, got %g)", noise_names[i],
                 noise[i]);
    }
    if (v->speed0 < v->speed_min || v->speed0 > v->speed_max)
        FAIL("parameter speed0 (%g) must lie in [speed_min, speed_max] = [%g, %g]", v->speed0,
             v->speed_min, v->speed_max);
    if (fabs(v->steering0) > v->steering_max)
        FAIL("parameter steering0 (%g) must lie in [-steering_max, steering_max] (%g)",
             v->steering0, v->steering_max);
    /* The dynamic model's parameters are checked whichever model is chosen: a value that
     * would be rejected with vehicle_model = 1 is rejected with 0 as well. */
    if (v->cog_to_front <= 0.0)
        FAIL("parameter cog_to_front must be > 0 m (got %g)", v->cog_to_front);
    if (v->cog_to_rear <= 0.0)
        FAIL("parameter cog_to_rear must be > 0 m (got %g)", v->cog_to_rear);
    if (fabs(v->cog_to_front + v->cog_to_rear - v->wheelbase) >
        GEOMETRY_RELATIVE_TOLERANCE * v->wheelbase)
        FAIL("cog_to_front + cog_to_rear (%g) must equal wheelbase (%g)",
             v->cog_to_front + v->cog_to_rear, v->wheelbase);
    if (v->mass <= 0.0) FAIL("parameter mass must be > 0 kg (got %g)", v->mass);
    if (v->yaw_inertia <= 0.0)
        FAIL("parameter yaw_inertia must be > 0 kg.m2 (got %g)", v->yaw_inertia);
    if (v->cornering_stiffness_front <= 0.0)
        FAIL("parameter cornering_stiffness_front must be > 0 N/rad (got %g)",
             v->cornering_stiffness_front);
    if (v->cornering_stiffness_rear <= 0.0)
        FAIL("parameter cornering_stiffness_rear must be > 0 N/rad (got %g)",
             v->cornering_stiffness_rear);
    if (v->blend_speed_low <= 0.0)
        FAIL("parameter blend_speed_low must be > 0 m/s (got %g)",
             v->blend_speed_low);
    if (v->blend_speed_low > v->blend_speed_high)
        FAIL("parameter blend_speed_low (%g) must be <= blend_speed_high (%g)",
             v->blend_speed_low, v->blend_speed_high);
    return true;
}

/* ------------------------------------------------------------------ public functions */

void model_set_start_values(ModelData *m) {
    memset(m, 0, sizeof(*m));
#define X(name, start) m->var.name = start;
    REAL_INPUTS(X)
    REAL_OUTPUTS(X)
    REAL_PARAMETERS(X)
    INTEGER_PARAMETERS(X)
    ENUMERATION_PARAMETERS(X)
#undef X
#define X(name, start) m->var.name = (start) != 0;
    BOOLEAN_PARAMETERS(X)
#undef X
}

bool model_initialize(ModelData *m, const ZigguratTables *tables, char *error, size_t length) {
    Variables *v = &m->var;
    if (!check_parameters(v, error, length)) return false;
    PlantState *st = &m->state;
    st->x = v->x0;
    st->y = v->y0;
    st->yaw = v->yaw0;
    st->speed = v->speed0;
    st->steering = v->steering0;
    /* dynamic states start on the kinematic solution: no slip at the rear axle */
    st->yaw_rate = v->speed0 * tan(v->steering0) / v->wheelbase;
    st->lateral_velocity_cog = v->cog_to_rear * st->yaw_rate;
    v->accel = v->tau_speed > 0.0 ? filter_acceleration(v, st->speed) : 0.0;
    m->noise.key = noise_key(v->seed);
    m->noise.substep = 0;
    update_outputs(m, tables);
    return true;
}

bool model_do_step(ModelData *m, const ZigguratTables *tables, double step_size, char *error,
                   size_t length) {
    Variables *v = &m->var;
    if (!(step_size > 0.0) || !isfinite(step_size))
        FAIL("communication step size must be finite and > 0 s (got %g)", step_size);
    if (!isfinite(v->steering_cmd) || !isfinite(v->speed_cmd))
        FAIL("inputs must be finite (steering_cmd = %g, speed_cmd = %g)", v->steering_cmd,
             v->speed_cmd);

    const PlantState before = m->state;
    const Noise noise_before = m->noise;
    const Targets target = targets_of(v);
    const double dt = v->integration_step;
    double whole = floor(step_size / dt + SUBSTEP_ROUNDING);
    double rest = step_size - whole * dt;
    if (fabs(rest) < SUBSTEP_ROUNDING * dt) rest = 0.0;
    if (rest < 0.0) { /* floor landed one too high */
        whole -= 1.0;
        rest += dt;
    }
    const Decays full = decays_for(v, dt);
    Reciprocals inv;
    inv.inv_wheelbase = 1.0 / v->wheelbase;
    inv.inv_mass = 1.0 / v->mass;
    inv.inv_yaw_inertia = 1.0 / v->yaw_inertia;
    /* libm once per communication step; within it, sub-steps rotate these values */
    Trig trig;
    trig.tan_steering = tan(m->state.steering);
    trig.cos_yaw = cos(m->state.yaw);
    trig.sin_yaw = sin(m->state.yaw);
    double last_h = dt, speed_before_last = m->state.speed;
    for (double i = 0.0; i < whole; i += 1.0) {
        speed_before_last = m->state.speed;
        sub_step(m, tables, &inv, &target, dt, &full, &trig);
    }
    if (rest > 0.0) {
        const Decays partial = decays_for(v, rest);
        speed_before_last = m->state.speed;
        last_h = rest;
        sub_step(m, tables, &inv, &target, rest, &partial, &trig);
    }
    const PlantState *st = &m->state;
    if (!isfinite(st->x) || !isfinite(st->y) || !isfinite(st->yaw) || !isfinite(st->speed) ||
        !isfinite(st->steering) || !isfinite(st->lateral_velocity_cog) || !isfinite(st->yaw_rate)) {
        m->state = before;
        m->noise = noise_before;
        FAIL("the plant state became non-finite; step rejected");
    }
    v->accel = v->tau_speed > 0.0 ? filter_acceleration(v, st->speed)
                                  : (st->speed - speed_before_last) / last_h;
    update_outputs(m, tables);
    return true;
}

/* ------------------------------------------------------------------ variable access */

VariableRole model_real_role(unsigned int vr) {
    switch (vr) {
    case vr_time: return ROLE_INDEPENDENT;
#define X(name, start) case vr_##name:
    REAL_INPUTS(X) return ROLE_INPUT;
    REAL_OUTPUTS(X) return ROLE_OUTPUT;
    REAL_PARAMETERS(X) return ROLE_PARAMETER;
#undef X
    default: return ROLE_NONE;
    }
}

VariableRole model_integer_role(unsigned int vr) {
    switch (vr) {
#define X(name, start) case vr_##name:
    INTEGER_PARAMETERS(X) return ROLE_PARAMETER;
#undef X
    default: return ROLE_NONE;
    }
}

VariableRole model_enumeration_role(unsigned int vr) {
    switch (vr) {
#define X(name, start) case vr_##name:
    ENUMERATION_PARAMETERS(X) return ROLE_PARAMETER;
#undef X
    default: return ROLE_NONE;
    }
}

VariableRole model_boolean_role(unsigned int vr) {
    switch (vr) {
#define X(name, start) case vr_##name:
    BOOLEAN_PARAMETERS(X) return ROLE_PARAMETER;
#undef X
    default: return ROLE_NONE;
    }
}

const char *model_variable_name(unsigned int vr) {
    switch (vr) {
    case vr_time: return "time";
#define X(name, start) case vr_##name: return #name;
    REAL_INPUTS(X)
    REAL_OUTPUTS(X)
    REAL_PARAMETERS(X)
    INTEGER_PARAMETERS(X)
    ENUMERATION_PARAMETERS(X)
    BOOLEAN_PARAMETERS(X)
#undef X
    default: return "(unknown)";
    }
}

bool model_get_real(const ModelData *m, unsigned int vr, double *value) {
    switch (vr) {
    case vr_time: *value = m->time; return true;
#define X(name, start) case vr_##name: *value = m->var.name; return true;
    REAL_INPUTS(X)
    REAL_OUTPUTS(X)
    REAL_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_set_real(ModelData *m, unsigned int vr, double value) {
    switch (vr) {
#define X(name, start) case vr_##name: m->var.name = value; return true;
    REAL_INPUTS(X)
    REAL_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_get_integer(const ModelData *m, unsigned int vr, int32_t *value) {
    switch (vr) {
#define X(name, start) case vr_##name: *value = m->var.name; return true;
    INTEGER_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_set_integer(ModelData *m, unsigned int vr, int32_t value) {
    switch (vr) {
#define X(name, start) case vr_##name: m->var.name = value; return true;
    INTEGER_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_get_enumeration(const ModelData *m, unsigned int vr, int64_t *value) {
    switch (vr) {
#define X(name, start) case vr_##name: *value = m->var.name; return true;
    ENUMERATION_PARAMETERS(X)
#undef X
    default: return false;
    }
}

/* Values outside int32 are stored as an invalid item (INT32_MIN) that initialization rejects. */
bool model_set_enumeration(ModelData *m, unsigned int vr, int64_t value) {
    const int32_t stored = (value < INT32_MIN || value > INT32_MAX) ? INT32_MIN : (int32_t)value;
    switch (vr) {
#define X(name, start) case vr_##name: m->var.name = stored; return true;
    ENUMERATION_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_get_boolean(const ModelData *m, unsigned int vr, bool *value) {
    switch (vr) {
#define X(name, start) case vr_##name: *value = m->var.name; return true;
    BOOLEAN_PARAMETERS(X)
#undef X
    default: return false;
    }
}

bool model_set_boolean(ModelData *m, unsigned int vr, bool value) {
    switch (vr) {
#define X(name, start) case vr_##name: m->var.name = value; return true;
    BOOLEAN_PARAMETERS(X)
#undef X
    default: return false;
    }
}
