/* apc_loop.c: one closed-loop flight in C, for studies (not part of the board's library).
 *
 * The truth is the 6-DoF model's RK4 step (generated from the same CasADi model as the Python
 * simulator: apc_truth_boost, apc_truth_coast, apc_truth_rail, apc_truth_partial, apc_truth_accel), stepped the
 * way apogee_ctl.simulate steps a flight with a flight computer in the loop: equal boost steps
 * ending at burnout, coast steps dividing the control period, the command held between calls,
 * the apogee found by Newton on a partial step. Around each call of the flight computer
 * (apc_step) the sensors and the true servo of apogee_ctl.flight (Sensors, Servo): state
 * latency; barometer lag, the brakes' wake and the static port's error, brake bias, noise,
 * spikes, quantisation; accelerometer lag, noise and bias; attitude noise and drift; dropouts
 * and dead sensors; the servo's latency, dead band, backlash and loaded opening rate, a stuck
 * servo (whose position feedback, the horn's, the flight computer reads). The
 * noise comes drawn by the caller (the same stream the Python
 * flight computer draws), five normals and six uniforms per call. The first n_pad calls are the
 * rocket at rest on the rail before the ignition (t = -n_pad .. -1 periods; not logged).
 *
 * The truth is double precision whatever the flight computer's precision.
 */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "apc_fc.h"
#include "apc_truth.h"
#include "apc_flight.h"

#define TNX APC_TNX
#define APC_LOG_COLUMNS 6   /* t, command, applied angle, step time, locked, has a plan */

typedef struct {
    apc_flight_opts f;
    /* sensors */
    double baro_sigma, baro_quantum, baro_lag, baro_wake_cp_per_deg, static_port_cp_mach2, accel_sigma, accel_bias,
        accel_lag, latency, att_sigma, att_drift, g0;
    /* faults (times: NaN = never) */
    double dropout_prob, spike_prob, spike_m, stuck_at_s, baro_bias_per_deg, baro_dead_at_s, accel_dead_at_s;
    /* servo (truth) */
    double rate_max, servo_lag, theta_max;
    /* the servo's imperfections (truth): command latency [s], dead band and backlash [rad], opening
     * rate lost per load_ref_pa of dynamic pressure [-] */
    double servo_latency, dead_band, backlash, load_rate_loss, load_ref_pa;
    /* calls at rest on the rail before the ignition (the flight computer's pad calibration) */
    int n_pad;
    /* each call of apc_step run this many times from the same state (apc_state_save/apc_state_load),
     * its time the least of them: a step's own cost without the host's preemptions (0 or 1: once) */
    int replays;
} apc_loop_opts;

/* the sensors' own state between calls */
typedef struct {
    double x_prev[TNX], zb, z_prev, drift, acc_lagged, t_prev;
    int have_prev, have_acc;
    void *saved;                  /* the flight computer's state before a replayed step (apc_loop_opts.replays) */
} sensors_t;

typedef struct {
    double apogee_m, t_apogee_s;
    int calls, status, fallbacks, rejected;
    double step_s_max, step_s_sum;
} apc_loop_out;


/* the true servo (apogee_ctl.flight.servo.Servo): the horn follows the command with its lag and
 * rate limit (the opening rate lost under load), not within its dead band; the plates follow the
 * horn within the backlash */
typedef struct {
    double horn, plates, cmd_prev;
} apc_servo;

static void servo_move(const apc_loop_opts *o, apc_servo *s, double cmd, double dt, double qdyn) {
    double want, lim, rate = o->rate_max, half = 0.5 * o->backlash;
    if (fabs(cmd - s->horn) <= o->dead_band) return;
    if (cmd > s->horn && o->load_rate_loss > 0) {
        double f = 1.0 - o->load_rate_loss * qdyn / o->load_ref_pa;
        rate *= f > 0.2 ? f : 0.2;
    }
    lim = rate * dt;
    want = o->servo_lag > 0 ? (cmd - s->horn) * (1 - exp(-dt / o->servo_lag)) : cmd - s->horn;
    s->horn += want > lim ? lim : (want < -lim ? -lim : want);
    s->plates = s->plates > s->horn - half ? s->plates : s->horn - half;
    s->plates = s->plates < s->horn + half ? s->plates : s->horn + half;
    s->plates = s->plates > 0 ? s->plates : 0;
    s->plates = s->plates < o->theta_max ? s->plates : o->theta_max;
}

/* one control interval dt [s] towards cmd [rad] at dynamic pressure qdyn [Pa]: the last command
 * still acts for the latency; the plates' mean angle over the interval */
static double servo(const apc_loop_opts *o, apc_servo *s, double cmd, double dt, double qdyn) {
    double pos = s->plates, lat = o->servo_latency > 0 ? o->servo_latency : 0;
    cmd = cmd > 0 ? cmd : 0;
    cmd = cmd < o->theta_max ? cmd : o->theta_max;
    lat = lat < dt ? lat : dt;
    if (lat > 0) servo_move(o, s, s->cmd_prev, lat, qdyn);
    if (dt - lat > 0) servo_move(o, s, cmd, dt - lat, qdyn);
    s->cmd_prev = cmd;
    return 0.5 * (pos + s->plates);
}

static double density(double z) {
    static int iw[APC_TRUTH_SZ_IW];
    static double w[APC_TRUTH_SZ_W];
    static const double *arg[APC_TRUTH_SZ_ARG];
    static double *res[APC_TRUTH_SZ_RES];
    double rho;
    arg[0] = &z; res[0] = &rho;
    apc_truth_density(arg, res, iw, w, 0);
    return rho;
}

/* The sensors sample the true state x at t (the brakes' mean angle over the last interval
 * applied_true, their servo at theta_true) with the noise nz[5], uu[6] (apogee_ctl.flight.Sensors);
 * the flight computer steps on the sample; its command, the step's time in sec_out [s], the
 * dynamic pressure the servo works against in qdyn_out [Pa]. */
static double sample_and_step(const apc_loop_opts *o, sensors_t *ss, const double *x, double t, const double *p,
                              double applied_true, double theta_true, const double *nz, const double *uu,
                              double *dt_out, double *sec_out, double *qdyn_out) {
    double dt = ss->t_prev != ss->t_prev ? o->f.period_s : t - ss->t_prev, baro, acc, elev, ex_z, cmd, sense[3], dcp;
    double deg = applied_true * (180.0 / 3.14159265358979323846), xs[TNX];
    apc_sample s;
    struct timespec c0, c1;
    int i;
    ss->t_prev = t;
    if (o->latency > 0 && ss->have_prev && dt > 0) {     /* the state latency ago */
        double f = 1.0 - o->latency / dt;
        f = f > 0 ? f : 0;
        for (i = 0; i < TNX; i++) xs[i] = ss->x_prev[i] + (x[i] - ss->x_prev[i]) * f;
    } else {
        memcpy(xs, x, sizeof(xs));
    }
    memcpy(ss->x_prev, x, sizeof(ss->x_prev));
    ss->have_prev = 1;
    if (dt > 0 && o->baro_lag > 0) {
        double a = exp(-dt / o->baro_lag), sl = (xs[2] - ss->z_prev) / dt;
        ss->zb = xs[2] - sl * o->baro_lag + (ss->zb - ss->z_prev + sl * o->baro_lag) * a;
    } else {
        ss->zb = xs[2];
    }
    ss->z_prev = xs[2];
    {
        double ut[2] = {applied_true, 0};
        apc_truth_sense(xs, t, ut, p, sense);
    }
    *qdyn_out = 0.5 * density(xs[2]) * sense[1] * sense[1];
    dcp = o->baro_wake_cp_per_deg * deg + o->static_port_cp_mach2 * sense[2] * sense[2];
    baro = ss->zb + dcp * (sense[1] * sense[1]) / (2 * o->g0) + o->baro_bias_per_deg * deg + o->baro_sigma * nz[0];
    if (uu[3] < o->spike_prob) baro += copysign(o->spike_m * (0.25 + 0.75 * uu[4]), uu[5] - 0.5);
    if (o->baro_quantum > 0) baro = nearbyint(baro / o->baro_quantum) * o->baro_quantum;
    acc = sense[0];
    if (o->accel_lag > 0 && ss->have_acc) acc = ss->acc_lagged + (acc - ss->acc_lagged) * (1 - exp(-dt / o->accel_lag));
    ss->acc_lagged = acc;
    ss->have_acc = 1;
    acc = acc + o->accel_bias + o->accel_sigma * nz[1];
    ss->drift += o->att_drift * sqrt(dt > 0 ? dt : 0) * nz[2];
    ex_z = 2 * (xs[7] * xs[9] - xs[6] * xs[8]);
    elev = asin(ex_z < -1 ? -1 : (ex_z > 1 ? 1 : ex_z)) + ss->drift + o->att_sigma * nz[3];
    if (uu[0] < o->dropout_prob || t >= o->baro_dead_at_s) baro = NAN;
    if (uu[1] < o->dropout_prob || t >= o->accel_dead_at_s) acc = NAN;
    if (uu[2] < o->dropout_prob) elev = NAN;
    s.t_s = (apc_real) t; s.baro_m = (apc_real) baro; s.accel_mps2 = (apc_real) acc; s.elev_rad = (apc_real) elev;
    s.brake_fb_rad = (apc_real) theta_true;
    s.pressure_pa = (apc_real) NAN;
    *sec_out = INFINITY;
    for (i = 0; i < (o->replays > 1 ? o->replays : 1); i++) {
        double sec;
        if (o->replays > 1) {
            if (i == 0) apc_state_save(ss->saved);
            else apc_state_load(ss->saved);
        }
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c0);
        cmd = (double) apc_step(&s, (apc_real) dt);
        clock_gettime(CLOCK_THREAD_CPUTIME_ID, &c1);
        sec = (c1.tv_sec - c0.tv_sec) + 1e-9 * (c1.tv_nsec - c0.tv_nsec);
        if (sec < *sec_out) *sec_out = sec;
    }
    *dt_out = dt;
    return cmd;
}

/* Fly one flight. p: the flight's parameters; x0: the state on the pad; normal[5 n], u01[6 n]:
 * the noise of n calls. log (optional): log_cap rows of t [s], command, applied angle [rad], step time
 * [s] (the thread's CPU time: what a board running nothing else would spend), locked, has a plan
 * (the first plan made). Returns 0, or
 * 1 noise exhausted, 2 non-finite state, 3 above the ceiling, 4 no apogee by t_max, 5 never
 * leaves the pad, 6 diverged numerically (apc_diverged: a tumble's speed or body rate no rocket reaches). */
static int fly(const apc_loop_opts *o, const double *p, const double *x0, const double *normal, const double *u01,
               int n_noise, apc_loop_out *out, double *log, int log_cap, void *saved) {
    double x[TNX], X[TNX], u[2] = {0, 0}, applied_true = 0, qdyn = 0;
    sensors_t ss;
    int k = 0, next_call = 0, calls = 0, i;
    apc_servo sv = {0, 0, 0};
    memcpy(x, x0, sizeof(x));
    memset(out, 0, sizeof(*out));
    memset(&ss, 0, sizeof(ss));
    ss.saved = saved;
    ss.t_prev = NAN;
    apc_init();
    for (i = 0; i < o->n_pad; i++) {     /* at rest on the rail before the ignition */
        double t = -(double) (o->n_pad - i) * o->f.period_s, dt, cmd, sec;
        if (i >= n_noise) return out->status = 1;
        cmd = sample_and_step(o, &ss, x, t, p, applied_true, sv.horn, normal + 5 * i, u01 + 6 * i, &dt, &sec, &qdyn);
        applied_true = servo(o, &sv, cmd, dt, qdyn);
    }
    for (;;) {
        double t = apc_time_of(&o->f, k);
        int coast = k >= o->f.n_boost, n;
        if (t > o->f.t_max_s) return out->status = 4;
        if (k == next_call) {
            const double *nz = normal + 5 * (o->n_pad + calls), *uu = u01 + 6 * (o->n_pad + calls);
            double dt, cmd, sec;
            if (o->n_pad + calls >= n_noise) return out->status = 1;
            cmd = sample_and_step(o, &ss, x, t, p, applied_true, sv.horn, nz, uu, &dt, &sec, &qdyn);
            out->step_s_sum += sec;
            if (sec > out->step_s_max) out->step_s_max = sec;
            if (o->stuck_at_s == o->stuck_at_s && t >= o->stuck_at_s) applied_true = sv.plates;
            else applied_true = servo(o, &sv, cmd, dt, qdyn);
            u[0] = applied_true;
            if (log && calls < log_cap) {
                double *row = log + APC_LOG_COLUMNS * calls;
                row[0] = t; row[1] = cmd; row[2] = applied_true;
                row[3] = sec;
                row[4] = apc_status()->locked;
                row[5] = apc_status()->has_plan;
            }
            calls++;
            next_call += o->f.per;
        }
        n = coast ? next_call - k : (next_call < o->f.n_boost ? next_call : o->f.n_boost) - k;
        for (i = 0; i < n; i++) {
            double ti = apc_time_of(&o->f, k + i);
            int j;
            apc_truth_step(apc_step_kind(&o->f, k + i), x, ti, apc_step_of(&o->f, k + i), u, p, X);
            for (j = 0; j < TNX; j++)
                if (!(X[j] - X[j] == 0)) return out->status = 2;
            if (apc_diverged(&o->f, X)) return out->status = 6;
            if (X[o->f.ivz] <= 0 && X[o->f.iz] > 0.5) {
                double xa[TNX], tau = apc_truth_apogee_step(&o->f, k + i, x, u, p, xa);
                out->apogee_m = xa[o->f.iz];
                out->t_apogee_s = ti + tau;
                out->calls = calls;
                out->fallbacks = apc_status()->fallbacks;
                out->rejected = apc_status()->rejected;
                return out->status = 0;
            }
            if (X[o->f.iz] > o->f.ceiling_m) return out->status = 3;
            memcpy(x, X, sizeof(x));
        }
        if (k > o->f.n_boost && x[o->f.iz] < 0.5) return out->status = 5;
        k += n;
    }
}

int apc_fly(const apc_loop_opts *o, const double *p, const double *x0, const double *normal, const double *u01,
            int n_noise, apc_loop_out *out, double *log, int log_cap) {
    void *saved = o->replays > 1 ? malloc((size_t) apc_state_bytes()) : NULL;
    int rc;
    if (o->replays > 1 && !saved) return out->status = 1;
    rc = fly(o, p, x0, normal, u01, n_noise, out, log, log_cap, saved);
    free(saved);
    return rc;
}
