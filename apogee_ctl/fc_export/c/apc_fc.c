/* apc_fc.c: the flight computer's state machine around the CasADi-generated numerics.
 *
 * Phases: on the pad the boost filter only tracks the barometer and the pad's statistics
 * calibrate and check the inputs (apogee_ctl.control.pad: the accelerometer's bias and the
 * barometer's zero, subtracted from the launch on; a configuration error keeps the brakes shut);
 * launch is an axial specific force above 2 g, the ignition dated from it on the nominal thrust's
 * rise and the climb on the rail since integrated (apc_ignition). In the boost a linear Kalman filter on (z, v_z, z_baro) is driven by the
 * vertical specific force (through a gap: the last sample's drag held, the nominal thrust followed,
 * both on the dated ignition's clock); burnout is two negative axial samples after the motor's
 * burn time, or a negative prediction in a gap after it (or 1.5 burn times). In the coast the EKF (generated: apc_ekf_predict, apc_ekf_update),
 * started from the air filter's height, climb rate and barometer lag, runs
 * every step; the brakes stay locked while the estimated Mach number is above the limit and
 * for a settling time after burnout. The first brake plan is made during the lockout
 * (Gauss-Newton iterations from a mid-angle guess, one a step, each plan from the third on
 * checked in the step after it); after it, every unlocked
 * step is one real-time iteration from the last plan shifted to now, its first node sent through
 * the command's play (command_play). A failed or non-finite
 * step falls back to the last feasible plan (counted). Past apogee (the estimated climb rate below
 * -APC_DESCENT_VZ) the descent phase keeps the brakes shut. A missing sample (NaN) is skipped by
 * the filter it feeds.
 *
 * Sensor health (apogee_ctl.health.SensorHealth, the same rules and the limits of its
 * HealthSettings in apc_constants.h): implausible readings are missing; a sensor without a
 * usable sample for APC_DEAD_AFTER_S is dead and feeds no filter until it has given usable
 * samples for APC_RECOVER_S in all; a baro frozen while climbing fast is dead for the flight.
 * Mode: full, baro only, accel only, brakes closed (nothing trusted, or the filter's height or
 * climb-rate sigma beyond its limit: the command is 0). With brake position feedback (not NaN)
 * the filters use its mean over the last period, the controller the feedback itself, and a
 * feedback away from the servo model and still for APC_STUCK_AFTER_S is a stuck brake.
 *
 * The barometer gives static pressure (sample.pressure_pa) or, when that is NaN, a height
 * (baro_m: geometric, or a standard altimeter's reading zeroed on the pad when
 * APC_BARO_HEIGHT_ALTIMETER). A pressure is zeroed on the pad (the mean of the pad's samples)
 * and converted to height with the flight computer's own estimate of the day's air: the air
 * filter (generated: apc_air_predict, apc_air_update) runs from launch until the brakes unlock
 * on the accelerometer's climb against the pressure fall (apogee_ctl.control.air), then holds. A target on the
 * altimeter's scale (APC_TARGET_ALTIMETER) is converted to a geometric height in that air.
 *
 * No allocation: everything lives in the static struct below.
 */
#include <string.h>
#include "apc_fc.h"
#include "apc_casadi.h"

#define NX APC_NX
#define NN APC_N_NODES

typedef struct {
    apc_status_t st;
    /* boost filter */
    apc_real bP[3][3];
    apc_real a_last;
    apc_real elev_last;            /* the last elevation sample (the rail's before one) [rad] */
    apc_real t_rest;               /* the last accelerometer sample at rest on the pad [s] */
    int has_rest;
    apc_real acc_meas, t_acc_meas; /* the boost's last axial sample [m/s^2] and its motor time [s] */
    apc_real accel_prev;           /* the last usable axial specific force (NaN: none) */
    apc_real theta_prev;           /* the brake angle of the EKF's last step */
    int has_theta_prev;
    int neg_accel;
    /* air filter and the barometer's zero */
    apc_real air_P[APC_NA * APC_NA];  /* column-major */
    apc_real air_acc_prev, air_sel_prev, boost_acc, target_ratio, air_t;  /* air_t: since the dated ignition [s] */
    int air_on, has_air_prev, has_target_ratio, pad_p_n;
    double pad_p_sum;              /* the pad's pressure samples: their sum [Pa] */
    /* coast EKF */
    int ekf_on;
    apc_real P[NX * NX];           /* column-major, as CasADi stores it */
    /* controller */
    int seeded;                    /* the first plan's steps are over (unlocked after it, or it failed) */
    int seed_k;                    /* its iterations so far */
    int seed_check;                /* 1: the next step checks the last iteration's plan */
    int seed_failed;               /* the checks that failed */
    int seed_kept;                 /* 1: the first plan is made; its iterations go on until the unlock */
    apc_real seed_T0;              /* its first guess of the time to apogee [s] */
    apc_real seed_pv[6];           /* the estimate its last iteration was posed at */
    apc_real plan_t0, plan_tn[NN + 1], plan_th[NN + 1], plan_T, plan_z;
    /* the last QP's multipliers (the next QP's warm start: apogee_ctl.control.qp.shift_multipliers),
     * on the nodes of the plan it made (lam_t0 + i lam_T / NN); the rows: v_z(T) = 0, NN rate rows,
     * the hard terminal's if the problem has one */
    apc_real lam_x[NN + 1], lam_a[NN + 2], lam_t0, lam_T;
    int has_lam;                   /* 0: the next QP starts cold */
    /* a QP stopped at a step's iteration cap (APC_QP_STEP_ITER), gone on with the next step from its
     * iterate and multipliers: the inputs that posed it (so the same QP again) and the steps it has taken */
    int resume;                    /* 0: none */
    apc_real resume_t, resume_pv[6], resume_th[NN + 1], resume_T, resume_d[NN + 1], resume_lx[NN + 1], resume_la[NN + 2];
    /* the QP (apc_nmpc_qp's outputs: H dense, A on its rows' structure, at most (NN + 2) x (NN + 1)) */
    apc_real qp_h[(NN + 1) * (NN + 1)], qp_g[NN + 1], qp_a[(NN + 2) * (NN + 1)], qp_lba[NN + 2], qp_uba[NN + 2];
    apc_real qp_lbx[NN + 1], qp_ubx[NN + 1];
    apc_real dz_dth1;              /* the last roll-out's apogee sensitivity to its first nodes moved together [m/rad] */
    apc_real theta1_lin;           /* ... at this angle of its first node [rad] */
    apc_real cmd_last;             /* the last command of the controller (the play's position) [rad] */
    int has_cmd_last;
    /* sensor health: per sensor (baro, accel) */
    apc_real bad_s[2], good_s[2];
    apc_real frozen_s, last_baro, stuck_s, fb_prev, fb_last;
    int has_last_baro, frozen, has_fb;
    /* the pad's exponentially weighted means and variances (apogee_ctl.control.pad) */
    int pad_n[4];                  /* accel, baro, elev, dt */
    apc_real pad_mean[4], pad_var[4];
    /* work of the generated functions */
    const casadi_real *arg[APC_SZ_ARG];
    casadi_real *res[APC_SZ_RES];
    casadi_int iw[APC_SZ_IW];
    casadi_real w[APC_SZ_W];
} apc_fc_t;

static apc_fc_t fc;

int apc_state_bytes(void) { return (int) sizeof(fc); }
void apc_state_save(void *dst) { memcpy(dst, &fc, sizeof(fc)); }
void apc_state_load(const void *src) { memcpy(&fc, src, sizeof(fc)); }

static apc_real clampr(apc_real v, apc_real lo, apc_real hi) { return v < lo ? lo : (v > hi ? hi : v); }
static apc_real maxr(apc_real a, apc_real b) { return a > b ? a : b; }
static apc_real minr(apc_real a, apc_real b) { return a < b ? a : b; }
static int is_finite(apc_real v) { return v == v && v - v == 0; }

/* ------------------------------------------------------------------ boost filter */
/* one step, the vertical acceleration linear from a0 at its start to a1 at its end [m/s^2] */
static void boost_predict(apc_real a0, apc_real a1, apc_real dt) {
    apc_real tau = APC_BARO_LAG_S, a = APC_EXP(-dt / tau), a_vert = (apc_real) 0.5 * (a0 + a1);
    apc_real F[3][3] = {{1, dt, 0}, {0, 1, 0}, {1 - a, dt - tau * (1 - a), a}};
    apc_real B[3] = {dt * dt / 2, dt, dt * dt / 2 - dt * tau * (1 - a) / 2};
    apc_real G[3] = {dt * dt / 2, dt, 0};
    apc_real *x = fc.st.boost_x, xn[3], FP[3][3];
    int i, j, k;
    for (i = 0; i < 3; i++) {
        xn[i] = 0;
        for (k = 0; k < 3; k++) xn[i] += F[i][k] * x[k];
        xn[i] += B[i] * a_vert;
    }
    xn[0] += dt * dt * (a0 - a1) / 12;
    for (i = 0; i < 3; i++) x[i] = xn[i];
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            FP[i][j] = 0;
            for (k = 0; k < 3; k++) FP[i][j] += F[i][k] * fc.bP[k][j];
        }
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) {
            apc_real s = 0;
            for (k = 0; k < 3; k++) s += FP[i][k] * F[j][k];
            fc.bP[i][j] = s + APC_BOOST_QA * (G[i] * G[j]);
        }
}

static int boost_update(apc_real baro) {
    apc_real *x = fc.st.boost_x, innov, S, K[3], Pn[3][3];
    int i, j;
    if (!is_finite(baro)) return 0;
    innov = baro - x[2];
    {
        apc_real vz = x[1], sp = APC_FABS(x[1]), r;
        fc.arg[0] = &vz; fc.arg[1] = &sp;
        fc.res[0] = &r;
        apc_baro_variance(fc.arg, fc.res, fc.iw, fc.w, 0);
        S = fc.bP[2][2] + r;
    }
    if (innov * innov > APC_GATE_SIGMA * APC_GATE_SIGMA * S && x[1] > 1) {
        fc.st.rejected++;
        return 0;
    }
    for (i = 0; i < 3; i++) K[i] = fc.bP[i][2] / S;
    for (i = 0; i < 3; i++) x[i] += K[i] * innov;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) Pn[i][j] = i == 2 ? (1 - K[2]) * fc.bP[2][j] : fc.bP[i][j] - K[i] * fc.bP[2][j];
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) fc.bP[i][j] = Pn[i][j];
    return 1;
}

/* the launch sample gap [s] after the last at rest: the ignition dated on the nominal thrust's rise
 * (apc_ignition), the climb on the rail since it and its spread; returns the time since the ignition */
static apc_real boost_launch(apc_real accel, apc_real gap, apc_real sin_elev) {
    apc_real in[4], out[5];
    int i;
    in[0] = accel; in[1] = APC_REST_G * APC_G0; in[2] = gap; in[3] = sin_elev;
    for (i = 0; i < 4; i++) fc.arg[i] = &in[i];
    for (i = 0; i < 5; i++) fc.res[i] = &out[i];
    apc_ignition(fc.arg, fc.res, fc.iw, fc.w, 0);
    fc.st.boost_x[0] += out[1];
    fc.st.boost_x[1] = out[2];
    fc.bP[0][0] += out[3];
    fc.bP[1][1] += out[4];
    return out[0];
}

/* the nominal motor's thrust over the rocket's mass at t [s] after ignition [m/s^2] */
static apc_real specific_thrust(apc_real t) {
    apc_real a;
    fc.arg[0] = &t;
    fc.res[0] = &a;
    apc_specific_thrust(fc.arg, fc.res, fc.iw, fc.w, 0);
    return a;
}

/* ------------------------------------------------------------------ barometer and air filter */
static apc_real call_1(int (*f)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int),
                       apc_real a, apc_real b) {
    apc_real out;
    fc.arg[0] = &a; fc.arg[1] = &b;
    fc.res[0] = &out;
    f(fc.arg, fc.res, fc.iw, fc.w, 0);
    return out;
}

/* the barometer's zero [Pa]: the pad samples' mean, before one the file's pad pressure */
static apc_real pad_zero(void) { return fc.pad_p_n ? (apc_real) (fc.pad_p_sum / fc.pad_p_n) : APC_PAD_PRESSURE_PA; }

/* the barometer's geometric height in the estimated air [m]; *h_ref its height in the file's air
 * (NaN for a geometric height input) */
static apc_real baro_height(const apc_sample *s, apc_real *h_ref) {
    apc_real ratio;
    *h_ref = (apc_real) APC_NAN;
    if (is_finite(s->pressure_pa)) {
        if (fc.st.phase == APC_PAD && s->pressure_pa > 0) {
            fc.pad_p_sum += s->pressure_pa;
            fc.pad_p_n++;
        }
        ratio = s->pressure_pa / pad_zero();
    } else if (is_finite(s->baro_m) && APC_BARO_HEIGHT_ALTIMETER) {
        ratio = call_1(apc_altimeter_ratio, s->baro_m, 0);
    } else {
        return s->baro_m;
    }
    if (!(ratio > 0)) return (apc_real) APC_NAN;
    *h_ref = call_1(apc_site_height, ratio, 0);
    return call_1(apc_air_height, ratio, fc.st.air_x[2]);
}

static void air_launch(apc_real z, apc_real vz, apc_real var_z, apc_real var_vz, apc_real t_s) {
    fc.air_t = t_s;
    fc.st.air_x[0] = z;
    fc.st.air_x[1] = vz;
    fc.air_P[0] = 1 + var_z;
    fc.air_P[APC_NA + 1] = (apc_real) 0.01 + var_vz;
    fc.air_on = 1;
}

/* one step of the air filter, driven by the mean of the step's two ends */
static void air_step(apc_real accel, apc_real sel, apc_real dt, apc_real h_ref) {
    apc_real a0, e0, a, da, e, xn[APC_NA], Pn[APC_NA * APC_NA], valid = is_finite(h_ref) ? 1 : 0, y = valid ? h_ref : 0, used;
    int i;
    if (!is_finite(accel)) accel = fc.has_air_prev ? fc.air_acc_prev : 0;
    a0 = fc.has_air_prev ? fc.air_acc_prev : accel;
    e0 = fc.has_air_prev ? fc.air_sel_prev : sel;
    fc.air_acc_prev = accel;
    fc.air_sel_prev = sel;
    fc.has_air_prev = 1;
    a = (apc_real) 0.5 * (a0 + accel);
    da = accel - a0;
    e = (apc_real) 0.5 * (e0 + sel);
    fc.arg[0] = fc.st.air_x; fc.arg[1] = fc.air_P; fc.arg[2] = &a; fc.arg[3] = &da; fc.arg[4] = &e; fc.arg[5] = &dt;
    fc.res[0] = xn; fc.res[1] = Pn;
    if (apc_air_predict(fc.arg, fc.res, fc.iw, fc.w, 0)) return;
    fc.air_t += dt;
    fc.arg[0] = xn; fc.arg[1] = Pn; fc.arg[2] = &y; fc.arg[3] = &valid; fc.arg[4] = &a; fc.arg[5] = &e; fc.arg[6] = &fc.air_t;
    fc.res[0] = fc.st.air_x; fc.res[1] = fc.air_P; fc.res[2] = &used;
    if (apc_air_update(fc.arg, fc.res, fc.iw, fc.w, 0)) {
        for (i = 0; i < APC_NA; i++) fc.st.air_x[i] = xn[i];
        for (i = 0; i < APC_NA * APC_NA; i++) fc.air_P[i] = Pn[i];
    }
    fc.st.air_dT_sigma_K = APC_SQRT(maxr(fc.air_P[2 * APC_NA + 2], 0));
}

/* the target as a geometric height above the pad [m] in the estimated air */
static apc_real target_height(void) {
    if (!APC_TARGET_ALTIMETER) return APC_TARGET_AGL_M;
    if (!fc.has_target_ratio || fc.st.phase == APC_PAD) {
        fc.target_ratio = call_1(apc_target_ratio, pad_zero(), 0);
        fc.has_target_ratio = 1;
    }
    return call_1(apc_air_height, fc.target_ratio, fc.st.air_x[2]);
}

/* ------------------------------------------------------------------ coast EKF */
static void ekf_start(apc_real z, apc_real vh, apc_real vz, apc_real zb, apc_real var_z, apc_real var_vh,
                      apc_real var_vz, apc_real var_zb) {
    apc_real d[NX] = {var_z, var_vh, var_vz, var_zb, APC_VAR_DRAG0, APC_VAR_BRAKE0, APC_VAR_BIAS0, APC_VAR_TAU0,
                      APC_VAR_PORT0, APC_VAR_BARO_BRAKE0};
    apc_real *x = fc.st.x;
    int i;
    x[0] = z; x[1] = vh; x[2] = vz; x[3] = zb; x[4] = 1; x[5] = 1; x[6] = 0; x[7] = APC_BARO_LAG_S; x[8] = 0; x[9] = 0;
    for (i = 0; i < NX * NX; i++) fc.P[i] = 0;
    for (i = 0; i < NX; i++) fc.P[i * NX + i] = d[i];
    fc.has_theta_prev = 0;
    fc.ekf_on = 1;
}

enum { BARO = 0, ACCEL = 1 };

static int ekf_predict(apc_real theta, apc_real dt, apc_real accel) {
    apc_real xn[NX], Pn[NX * NX], w = is_finite(accel) ? 1 : 0, a = w ? accel : 0;
    apc_real walk = fc.st.dead[BARO] ? 0 : 1;   /* a dead barometer: the corrections walk in time only */
    apc_real dtheta = fc.has_theta_prev ? theta - fc.theta_prev : 0;
    int i;
    fc.theta_prev = theta;
    fc.has_theta_prev = 1;
    fc.arg[0] = fc.st.x; fc.arg[1] = fc.P; fc.arg[2] = &theta; fc.arg[3] = &dt;
    fc.arg[4] = &a; fc.arg[5] = &w; fc.arg[6] = &dtheta; fc.arg[7] = &walk;
    fc.res[0] = xn; fc.res[1] = Pn;
    if (apc_ekf_predict(fc.arg, fc.res, fc.iw, fc.w, 0)) return 1;
    for (i = 0; i < NX; i++) fc.st.x[i] = xn[i];
    for (i = 0; i < NX * NX; i++) fc.P[i] = Pn[i];
    return 0;
}

static int ekf_update(const apc_real y[3], apc_real theta, apc_real used[3]) {
    apc_real yy[3], valid[4], xn[NX], Pn[NX * NX], rej;
    int i;
    for (i = 0; i < 3; i++) {
        valid[i] = is_finite(y[i]) ? 1 : 0;
        yy[i] = valid[i] ? y[i] : 0;
    }
    /* a short gap in the barometer keeps the accelerometer's row masked (its speed read through
     * the drag law only through a longer one) */
    valid[3] = (valid[0] != 0 || fc.bad_s[BARO] < APC_BARO_GAP_S - (apc_real) 1e-9) ? 1 : 0;
    fc.arg[0] = fc.st.x; fc.arg[1] = fc.P; fc.arg[2] = &theta; fc.arg[3] = yy; fc.arg[4] = valid;
    fc.res[0] = xn; fc.res[1] = Pn; fc.res[2] = &rej; fc.res[3] = used;
    for (i = 0; i < 3; i++) used[i] = 0;
    if (apc_ekf_update(fc.arg, fc.res, fc.iw, fc.w, 0)) return 1;
    for (i = 0; i < NX; i++) fc.st.x[i] = xn[i];
    for (i = 0; i < NX * NX; i++) fc.P[i] = Pn[i];
    fc.st.rejected += (int) rej;
    return 0;
}

/* ------------------------------------------------------------------ plan */
static void pvec(apc_real pv[6], apc_real theta) {
    pv[0] = fc.st.x[0]; pv[1] = fc.st.x[1]; pv[2] = fc.st.x[2];
    pv[3] = theta; pv[4] = fc.st.x[4]; pv[5] = fc.st.x[5];
}

static void store(apc_real t, const apc_real th[NN + 1], apc_real T, apc_real zN) {
    int i;
    apc_real step = T / NN;
    fc.plan_t0 = t;
    for (i = 0; i < NN; i++) fc.plan_tn[i] = t + i * step;
    fc.plan_tn[NN] = t + T;
    for (i = 0; i <= NN; i++) fc.plan_th[i] = th[i];
    fc.plan_T = T;
    fc.plan_z = zN;
    fc.st.has_plan = 1;
}

/* linear interpolation of the plan, held beyond its ends */
static apc_real plan_interp(apc_real t) {
    const apc_real *xp = fc.plan_tn, *fp = fc.plan_th;
    int j;
    if (t < xp[0]) return fp[0];
    if (t >= xp[NN]) return fp[NN];
    for (j = 0; j < NN - 1 && !(t < xp[j + 1]); j++) {}
    if (t == xp[j]) return fp[j];
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (t - xp[j]) + fp[j];
}

static apc_real plan_next_node(apc_real t) {
    int k = 0;
    while (k <= NN && fc.plan_tn[k] <= t) k++;
    return fc.plan_th[k < NN ? k : NN];
}

static int roll(const apc_real pv[6], const apc_real th[NN], apc_real T, apc_real *zN, apc_real *vzN, apc_real jac[2 * NN + 2]);

/* the last QP's multipliers carried to the nodes t + i T / NN (apogee_ctl.control.qp.shift_multipliers):
 * each new node takes the old node's nearest in time, T's bound and the apogee's rows their own; all
 * zero (a cold start) without a last QP */
static void shift_multipliers(apc_real t, apc_real T, apc_real lx[NN + 1], apc_real la[NN + 2]) {
    int i;
    if (!fc.has_lam) {
        for (i = 0; i <= NN; i++) lx[i] = 0;
        for (i = 0; i < NN + 2; i++) la[i] = 0;
        return;
    }
    for (i = 1; i <= NN; i++) {
        apc_real ti = i < NN ? t + i * (T / NN) : t + T;
        int j = (int) (clampr((ti - fc.lam_t0) / (fc.lam_T / NN), 0, NN) + (apc_real) 0.5);
        j = j < 1 ? 1 : (j > NN ? NN : j);
        lx[i - 1] = fc.lam_x[j - 1];
        la[i] = fc.lam_a[j];
    }
    lx[NN] = fc.lam_x[NN];
    la[0] = fc.lam_a[0];
    la[NN + 1] = fc.lam_a[NN + 1];
}

/* One Gauss-Newton iteration from the plan th (theta_0..NN), T at pv (apogee_ctl.control.mpc.Nmpc._gauss_newton):
 * 0 and the new plan in th, T, z; 1 the QP failed or stopped at its cap after APC_QP_STEP_CALLS steps (the
 * next QP starts cold); 2 a non-finite step; 4 the QP stopped at the step's cap (MpcSettings.qp_step_iter,
 * qp_seed_step_iter before the first plan is made) and
 * goes on the next step (fc.resume). resume: this is that QP again, from its iterate and multipliers.
 * A plan at the bound its miss asks for skips the QP: the nodes stay at the bound, T takes a Newton step. */
/* Every node (th[0..NN-1], after the first) at the travel with the apogee z above the target, or
 * at or below the warm start's floor with it below: out of reach there (apogee_ctl.control.qp.saturated). */
static int saturated(const apc_real th[NN], apc_real z) {
    int i, hi = 1, lo = 1;
    for (i = 0; i < NN; i++) {
        hi = hi && th[i] >= APC_THETA_MAX;
        lo = lo && th[i] <= APC_THETA_GUESS_MIN;
    }
    return (hi && z > fc.st.target_agl_m) || (lo && z < fc.st.target_agl_m);
}

static int gauss_newton(apc_real t, const apc_real pv[6], apc_real th[NN + 1], apc_real *T, apc_real *z, int resume) {
    apc_real Tn, d[NN + 1], thn[NN], vz, jac[2 * NN + 2], cost;
    apc_real lx0[NN + 1], la0[NN + 2], lx[NN + 1], la[NN + 2], lxw[NN + 1], law[NN + 2];
    int i, calls;
    /* one roll-out with its Jacobian a step: the QP's data are made from it */
    if (roll(pv, th + 1, *T, z, &vz, jac)) return 1;
    fc.dz_dth1 = 0;
    for (i = 0; i < APC_PLAY_NODES; i++) fc.dz_dth1 += jac[i];
    fc.theta1_lin = th[1];
    if (!resume) {
        /* the target out of reach on the side the plan's nodes already sit */
        if (saturated(th + 1, *z)) {
            apc_real bound = *z > fc.st.target_agl_m ? APC_THETA_MAX : 0, dT = -vz / jac[2 * NN + 1], dz = 0;
            for (i = 0; i < NN; i++) dz += jac[i] * (bound - th[i + 1]);
            *z = *z + dz + jac[NN] * dT;
            th[0] = pv[3];
            for (i = 1; i <= NN; i++) th[i] = bound;
            *T = clampr(*T + dT, APC_T_MIN_S, APC_T_MAX_S);
            fc.has_lam = 0;
            return 0;
        }
    }
    if (resume) {
        for (i = 0; i <= NN; i++) lx0[i] = 0;
        for (i = 0; i < NN + 2; i++) la0[i] = 0;
    } else {
        shift_multipliers(t, *T, lx0, la0);
    }
    fc.arg[0] = pv; fc.arg[1] = th + 1; fc.arg[2] = T; fc.arg[3] = &fc.st.target_agl_m;
    fc.arg[4] = lx0; fc.arg[5] = la0; fc.arg[6] = z; fc.arg[7] = &vz; fc.arg[8] = jac;
    fc.res[0] = fc.qp_h; fc.res[1] = fc.qp_g; fc.res[2] = fc.qp_a; fc.res[3] = fc.qp_lba; fc.res[4] = fc.qp_uba;
    fc.res[5] = fc.qp_lbx; fc.res[6] = fc.qp_ubx; fc.res[7] = lxw; fc.res[8] = law;
    if (apc_nmpc_qp(fc.arg, fc.res, fc.iw, fc.w, 0)) return 1;
    fc.has_lam = 0;
    for (i = 0; i <= NN; i++) d[i] = resume ? fc.resume_d[i] : 0;
    fc.arg[0] = fc.qp_h; fc.arg[1] = fc.qp_g; fc.arg[2] = fc.qp_a; fc.arg[3] = fc.qp_lba; fc.arg[4] = fc.qp_uba;
    fc.arg[5] = fc.qp_lbx; fc.arg[6] = fc.qp_ubx; fc.arg[7] = d;
    fc.arg[8] = resume ? fc.resume_lx : lxw; fc.arg[9] = resume ? fc.resume_la : law; fc.arg[10] = 0; fc.arg[11] = 0;
    la[NN + 1] = 0;            /* written only with a hard terminal */
    fc.res[0] = d; fc.res[1] = &cost; fc.res[2] = la; fc.res[3] = lx;
    /* the first plan's QP (the brakes locked out): fewer iterations a step, APC_QP_SEED_STEP_CALLS steps */
    if (fc.seeded ? apc_qp(fc.arg, fc.res, fc.iw, fc.w, 0) : apc_qp_seed(fc.arg, fc.res, fc.iw, fc.w, 0)) {
        calls = resume ? fc.resume + 1 : 1;
        if (calls < (fc.seeded ? APC_QP_STEP_CALLS : APC_QP_SEED_STEP_CALLS)) {
            /* more iterations than a step allows: the plan is held and the next step goes on from here */
            if (!resume) {
                fc.resume_t = t;
                for (i = 0; i < 6; i++) fc.resume_pv[i] = pv[i];
                for (i = 0; i <= NN; i++) fc.resume_th[i] = th[i];
                fc.resume_T = *T;
            }
            for (i = 0; i <= NN; i++) fc.resume_d[i] = d[i];
            for (i = 0; i <= NN; i++) fc.resume_lx[i] = lx[i];
            for (i = 0; i < NN + 2; i++) fc.resume_la[i] = la[i];
            fc.resume = calls;
            return 4;
        }
        fc.resume = 0;
        return 1;
    }
    fc.resume = 0;
    for (i = 0; i <= NN; i++)
        if (!is_finite(d[i])) return 2;
    fc.arg[0] = th + 1; fc.arg[1] = T; fc.arg[2] = z; fc.arg[3] = jac; fc.arg[4] = d; fc.arg[5] = lx;
    fc.res[0] = thn; fc.res[1] = &Tn; fc.res[2] = z;
    if (apc_nmpc_step(fc.arg, fc.res, fc.iw, fc.w, 0)) return 1;
    th[0] = pv[3];
    for (i = 0; i < NN; i++) th[i + 1] = thn[i];
    *T = Tn;
    /* the multipliers belong to the new plan's nodes */
    for (i = 0; i <= NN; i++) fc.lam_x[i] = lx[i];
    for (i = 0; i < NN + 2; i++) fc.lam_a[i] = la[i];
    fc.lam_t0 = resume ? fc.resume_t : t;
    fc.lam_T = *T;
    fc.has_lam = 1;
    return 0;
}

/* Gauss-Newton iterations from the shifted plan; 0 and (th, T, zN) on success, the plan starting at
 * *t_plan (t, or the step that posed a QP spread over steps). A QP that fails or stops at its
 * iteration cap returns 1 and the next QP starts cold; one stopped at a step's cap 4 (the plan held,
 * the QP gone on with the next call). */
static int rti(apc_real t, apc_real theta, int iterations, apc_real th[NN + 1], apc_real *T_out, apc_real *zN,
               apc_real *t_plan) {
    apc_real pv[6], T, z = 0;
    int i, it, r;
    *t_plan = t;
    if (fc.resume) {          /* the QP a step stopped at its cap: the same QP, from where it stopped */
        for (i = 0; i <= NN; i++) th[i] = fc.resume_th[i];
        T = fc.resume_T;
        *t_plan = fc.resume_t;
        r = gauss_newton(fc.resume_t, fc.resume_pv, th, &T, &z, 1);
        if (r) return r;
        if (!is_finite(z)) return 3;
        *T_out = T;
        *zN = z;
        return 0;
    }
    T = maxr(fc.plan_tn[NN] - t, (apc_real) 0.1);
    {
        apc_real step = T / NN;
        for (i = 0; i <= NN; i++) th[i] = plan_interp(i < NN ? t + i * step : t + T);
    }
    for (i = 1; i <= NN; i++) th[i] = clampr(maxr(th[i], APC_THETA_GUESS_MIN), 0, APC_THETA_MAX);
    pvec(pv, theta);
    for (it = 0; it < iterations; it++) {
        r = gauss_newton(t, pv, th, &T, &z, 0);
        if (r) return r;
    }
    if (!is_finite(z)) return 3;
    *T_out = T;
    *zN = z;
    return 0;
}

static int roll(const apc_real pv[6], const apc_real th[NN], apc_real T, apc_real *zN, apc_real *vzN, apc_real jac[2 * NN + 2]) {
    fc.arg[0] = pv; fc.arg[1] = th; fc.arg[2] = &T;
    fc.res[0] = zN; fc.res[1] = vzN; fc.res[2] = jac;
    return apc_roll(fc.arg, fc.res, fc.iw, fc.w, 0);
}

/* One iteration of the first plan a step (apogee_ctl.control.mpc.Nmpc.seed_step): Gauss-Newton
 * from a mid-angle guess, each iteration from the last one's plan shifted to now. From the
 * APC_SEED_MIN_ITERATIONS-th on each iteration's plan is checked in the step after it (one roll-out,
 * from the estimate the iteration was posed at) and accepted when it meets v_z(T) = 0 and the
 * target (or sits at the bound its miss asks for), else the
 * iterations go on, each failed check counted with them; after APC_SEED_ITERATIONS iterations and
 * failed checks, or an iteration that fails, the brakes shut and one iteration a step from there.
 * Once made, each further call (the brakes still locked) is one real-time iteration from the plan
 * until the first unlocked step ends them. 1 while seeding, 0 made, -1 failed. */
static int seed_step(apc_real t, apc_real theta) {
    apc_real th[NN + 1], T, zN, z, vz, jac[2 * NN + 2], t_plan;
    int i, r, ok = 0, resumed;
    if (fc.seed_kept) {
        /* the first plan made: one real-time iteration a locked step until the unlock, its QP
         * capped as the first plan's */
        if (rti(t, theta, 1, th, &T, &zN, &t_plan) == 0) store(t_plan, th, T, zN);
        return 0;
    }
    if (fc.seed_check) {
        /* the last iteration's plan checked in a step of its own (one roll-out) */
        fc.seed_check = 0;
        ok = roll(fc.seed_pv, fc.plan_th + 1, fc.plan_T, &z, &vz, jac) == 0 && APC_FABS(vz) < APC_SEED_VZ_TOL
             && (APC_FABS(z - fc.st.target_agl_m) < APC_SEED_APOGEE_TOL || saturated(fc.plan_th + 1, z));
        if (!ok) {
            fc.seed_failed++;
            if (fc.seed_k + fc.seed_failed < APC_SEED_ITERATIONS) return 1;   /* the iterations go on */
        }
    } else {
        if (fc.seed_k == 0 && !fc.resume) {
            fc.has_lam = 0;
            fc.seed_T0 = minr(maxr(fc.st.x[2] / APC_G0 * (apc_real) 0.8, (apc_real) 0.5), (apc_real) 50.0);
            th[0] = theta;
            for (i = 1; i <= NN; i++) th[i] = (apc_real) 0.5 * APC_THETA_MAX;
            store(t, th, fc.seed_T0, (apc_real) APC_NAN);
        }
        resumed = fc.resume;
        r = rti(t, theta, 1, th, &T, &zN, &t_plan);
        if (r == 4) return 1;      /* its QP goes on the next step */
        fc.seed_k++;
        if (r == 0) {
            store(t_plan, th, T, zN);
            /* a QP spread over steps was posed at the estimate of its first step */
            if (resumed) for (i = 0; i < 6; i++) fc.seed_pv[i] = fc.resume_pv[i];
            else pvec(fc.seed_pv, theta);
            fc.seed_check = fc.seed_k >= (APC_SEED_MIN_ITERATIONS < APC_SEED_ITERATIONS ? APC_SEED_MIN_ITERATIONS
                                                                                       : APC_SEED_ITERATIONS);
            fc.st.has_plan = 0;
            return 1;              /* the next step iterates again or checks this plan */
        }
    }
    if (!ok) {   /* no first plan: the brakes shut, one iteration a step from there */
        for (i = 1; i <= NN; i++) th[i] = 0;
        th[0] = theta;
        store(t, th, fc.seed_T0, (apc_real) APC_NAN);
        fc.seeded = 1;
    }
    fc.seed_kept = ok;
    fc.st.has_plan = 1;
    return ok ? 0 : -1;
}

static apc_real nmpc_plan_step(apc_real t, apc_real theta, apc_real dt) {
    apc_real th[NN + 1], T, zN, t_plan;
    if (fc.seed_kept && !fc.seeded) {
        /* unlocked: the first plan's locked iterations end (a QP they left spread over steps with
         * them), this step is a real-time iteration from their plan */
        fc.seeded = 1;
        fc.resume = 0;
    }
    if (!fc.seeded) {      /* the first plan's iterations, one a step, the brakes shut meanwhile */
        int r = seed_step(t, theta);
        if (r == 1) return 0;
        fc.seeded = 1;
        if (r == -1) {
            fc.st.fallbacks++;
            fc.st.last_solve_ok = 0;
        }
        return plan_next_node(t + dt);
    }
    if (fc.st.x[2] < APC_STOP_VZ) return plan_next_node(t + dt);
    if (rti(t, theta, APC_SQP_ITERATIONS, th, &T, &zN, &t_plan) == 0) {
        store(t_plan, th, T, zN);
        fc.st.last_solve_ok = 1;
        /* a QP spread over steps: its plan's first node after the next period */
        return t_plan == t ? th[1] : plan_next_node(t + dt);
    }
    fc.st.fallbacks++;
    fc.st.last_solve_ok = 0;
    return plan_next_node(t + dt);
}

/* the plates' drag law per unit C_D0 and its slope at theta (apogee_ctl.control.mpc.plate_law_function) */
static void plate_law(apc_real theta, apc_real *u, apc_real *du) {
    fc.arg[0] = &theta;
    fc.res[0] = u; fc.res[1] = du;
    apc_plate_law(fc.arg, fc.res, fc.iw, fc.w, 0);
}

/* the plan can make up for a command held at cmd instead of its first node
 * (apogee_ctl.control.mpc.plan_can_absorb): not when every node sits at the travel's end
 * the hold would need the plan to go beyond */
static int plan_can_absorb(apc_real cmd) {
    int i, free = 0;
    for (i = 1; i <= NN; i++) {
        if (cmd > fc.plan_th[1]) free = free || fc.plan_th[i] > APC_PLAY_BOUND_TOL;
        else if (cmd < fc.plan_th[1]) free = free || fc.plan_th[i] < APC_THETA_MAX - APC_PLAY_BOUND_TOL;
        else free = 1;
    }
    return free;
}

/* the command through the play around the plan (apogee_ctl.control.mpc.command_play): the last
 * command kept while holding it instead of the plan's first node moves the plan's apogee by no
 * more than the play (APC_COMMAND_PLAY_M, shrinking with the time to apogee), else moved to the
 * band's edge; the first command sent as it is. The shift is
 * the roll-out's sensitivity to its first APC_PLAY_NODES nodes moved together (the offset held
 * over them) carried to a secant in the plate law. */
static apc_real command_play(apc_real plan) {
    apc_real play_m = APC_COMMAND_PLAY_M * minr(maxr(fc.plan_T / APC_PLAY_T_REF_S, APC_PLAY_FLOOR), (apc_real) 1);
    apc_real c = plan;
    if (fc.has_cmd_last && !plan_can_absorb(fc.cmd_last)) play_m = 0;
    if (fc.has_cmd_last && play_m > 0) {
        apc_real u_lin, du_lin, u_plan, d, u_last, dz_du, du, band, lo, hi;
        int i;
        plate_law(fc.theta1_lin, &u_lin, &du_lin);
        dz_du = fc.dz_dth1 / maxr(du_lin, APC_PLATE_DU_FLOOR);
        plate_law(plan, &u_plan, &d);
        plate_law(fc.cmd_last, &u_last, &d);
        du = u_last - u_plan;
        band = play_m / maxr(APC_FABS(dz_du), (apc_real) 1e-9);
        if (APC_FABS(du) <= band) {
            c = fc.cmd_last;
        } else {   /* the edge: Newton on the plate law from the last command */
            apc_real u_edge = u_plan + (du > 0 ? band : -band), u;
            lo = minr(plan, fc.cmd_last);
            hi = maxr(plan, fc.cmd_last);
            c = fc.cmd_last;
            for (i = 0; i < APC_PLAY_NEWTON_ITERATIONS; i++) {
                plate_law(c, &u, &d);
                c = clampr(c - (u - u_edge) / maxr(d, APC_PLATE_DU_FLOOR), lo, hi);
            }
        }
    }
    fc.cmd_last = c;
    fc.has_cmd_last = 1;
    return c;
}

static apc_real nmpc_step(apc_real t, apc_real theta, apc_real dt) {
    apc_real plan = nmpc_plan_step(t, theta, dt);
    return command_play(plan);
}

/* ------------------------------------------------------------------ servo belief */
static void servo(apc_real cmd, apc_real dt) {
    apc_real pos = fc.st.theta_belief_rad, want, nw, lim = APC_RATE_MAX * dt;
    cmd = clampr(cmd, 0, APC_THETA_MAX);
    want = APC_SERVO_LAG_S > 0 ? (cmd - pos) * (1 - APC_EXP(-dt / APC_SERVO_LAG_S)) : cmd - pos;
    nw = pos + maxr(-lim, minr(lim, want));
    fc.st.theta_belief_rad = nw;
    fc.st.applied_belief_rad = (apc_real) 0.5 * (pos + nw);
}

/* ------------------------------------------------------------------ sensor health */

/* the reading if plausible, else NaN (counted) */
static apc_real usable(int k, apc_real v, apc_real lo, apc_real hi) {
    if (!is_finite(v)) {
        fc.st.missing[k]++;
        return (apc_real) APC_NAN;
    }
    if (!(lo <= v && v <= hi)) {
        fc.st.implausible[k]++;
        return (apc_real) APC_NAN;
    }
    return v;
}

static void health_update(apc_real dt, const int used[2]) {
    int k;
    for (k = 0; k < 2; k++) {
        if (used[k]) {
            fc.good_s[k] += dt;
            fc.bad_s[k] = 0;
            if (fc.st.dead[k] && fc.good_s[k] >= APC_RECOVER_S - (apc_real) 1e-9 && !(k == BARO && fc.frozen))
                fc.st.dead[k] = 0;
        } else {
            fc.bad_s[k] += dt;
            if (!fc.st.dead[k] || fc.bad_s[k] >= APC_DEAD_AFTER_S - (apc_real) 1e-9) fc.good_s[k] = 0;
            if (!fc.st.dead[k] && fc.bad_s[k] >= APC_DEAD_AFTER_S - (apc_real) 1e-9) fc.st.dead[k] = 1;
        }
    }
}

static void baro_frozen(apc_real dt, apc_real baro, apc_real climb) {
    if (!is_finite(baro)) return;
    if (fc.has_last_baro && baro == fc.last_baro && climb > APC_FROZEN_MIN_CLIMB) {
        fc.frozen_s += dt;
        if (fc.frozen_s >= APC_FROZEN_AFTER_S - (apc_real) 1e-9 && !fc.st.dead[BARO]) {
            fc.st.dead[BARO] = 1;
            fc.good_s[BARO] = 0;
            fc.frozen = 1;
        }
    } else {
        fc.frozen_s = 0;
    }
    fc.last_baro = baro;
    fc.has_last_baro = 1;
}

static void brake_feedback(apc_real dt, apc_real belief, apc_real fb) {
    int moving = fc.has_fb && APC_FABS(fb - fc.fb_prev) > APC_MOVING_RAD;
    fc.fb_prev = fb;
    if (!fc.st.brake_stuck) {
        if (APC_FABS(fb - belief) > APC_STUCK_RAD && !moving) {
            fc.stuck_s += dt;
            if (fc.stuck_s >= APC_STUCK_AFTER_S - (apc_real) 1e-9) {
                fc.st.brake_stuck = 1;
                fc.st.stuck_at_rad = fb;
            }
        } else {
            fc.stuck_s = 0;
        }
    }
}

/* the mode from the sensor states and the filter's covariance P (n x n, column-major; none: NULL) */
static int choose_mode(const apc_real *P, int n, int ivz) {
    int b = !fc.st.dead[BARO], a = !fc.st.dead[ACCEL];
    int mode = (a && b) ? APC_FULL : b ? APC_BARO_ONLY : a ? APC_ACCEL_ONLY : APC_BRAKES_CLOSED;
    if (mode != APC_BRAKES_CLOSED && P) {
        apc_real sz = APC_SQRT(maxr(P[0], 0)), svz = APC_SQRT(maxr(P[ivz * n + ivz], 0));
        if (!(sz <= APC_SIGMA_Z_MAX && svz <= APC_SIGMA_VZ_MAX)) {
            fc.st.untrusted_steps++;
            mode = APC_BRAKES_CLOSED;
        }
    }
    if (mode != fc.st.mode) {
        fc.st.mode_changes++;
        fc.st.mode = mode;
    }
    if (mode == APC_BRAKES_CLOSED) fc.st.closed_steps++;
    return mode;
}

/* ------------------------------------------------------------------ pad */
enum { PAD_ACCEL = 0, PAD_BARO = 1, PAD_ELEV = 2, PAD_DT = 3 };

static void pad_add(int k, apc_real v, apc_real alpha) {
    apc_real a, d;
    fc.pad_n[k]++;
    a = maxr((apc_real) 1 / (apc_real) fc.pad_n[k], alpha);
    d = v - fc.pad_mean[k];
    fc.pad_mean[k] += a * d;
    fc.pad_var[k] = (1 - a) * (fc.pad_var[k] + a * d * d);
}

static int pad_enough(int k) { return (apc_real) fc.pad_n[k] * APC_PERIOD_S >= APC_PAD_MIN_S - (apc_real) 1e-9; }

/* the elevation at rest: the pad's mean when it has one near the rail's, else the rail's */
static apc_real pad_elevation(void) {
    int ok = pad_enough(PAD_ELEV) && APC_FABS(fc.pad_mean[PAD_ELEV] - APC_RAIL_ELEV) <= APC_PAD_ELEV_TOL;
    return ok ? fc.pad_mean[PAD_ELEV] : APC_RAIL_ELEV;
}

static int pad_errors(void) {
    int err = 0;
    apc_real dt = fc.pad_mean[PAD_DT];
    if (pad_enough(PAD_ELEV) && APC_FABS(fc.pad_mean[PAD_ELEV] - APC_RAIL_ELEV) > APC_PAD_ELEV_TOL) err |= APC_CFG_ELEV_UNITS;
    if (pad_enough(PAD_ACCEL) && APC_FABS(fc.pad_mean[PAD_ACCEL] - APC_G0 * APC_SIN(pad_elevation())) > APC_PAD_ACCEL_TOL)
        err |= APC_CFG_ACCEL_UNITS;
    if (pad_enough(PAD_BARO) && APC_FABS(fc.pad_mean[PAD_BARO]) > APC_PAD_BARO_TOL_M) err |= APC_CFG_BARO_ZERO;
    if (pad_enough(PAD_DT) && !(APC_PAD_DT_LO * APC_PERIOD_S <= dt && dt <= APC_PAD_DT_HI * APC_PERIOD_S))
        err |= APC_CFG_DT_UNITS;
    return err;
}

/* one pad sample (NaN: missing), then the checks */
static void pad_sample(apc_real baro, apc_real accel, apc_real elev, apc_real dt) {
    apc_real alpha = minr(APC_PERIOD_S / APC_PAD_WINDOW_S, (apc_real) 1);
    if (is_finite(dt)) pad_add(PAD_DT, dt, 0);
    if (is_finite(accel) && accel < APC_REST_G * APC_G0) pad_add(PAD_ACCEL, accel, alpha);
    if (is_finite(baro)) pad_add(PAD_BARO, baro, alpha);
    if (is_finite(elev)) pad_add(PAD_ELEV, elev, alpha);
    fc.st.config_error |= pad_errors();
    fc.st.pad_samples = fc.pad_n[PAD_ACCEL];
    fc.st.pad_accel_sigma_mps2 = APC_SQRT(fc.pad_var[PAD_ACCEL]);
    fc.st.pad_baro_sigma_m = APC_SQRT(fc.pad_var[PAD_BARO]);
}

/* the variance of the calibrated bias as the pad's rest noise leaves it (control.pad's bias_variance) */
static apc_real pad_bias_variance(void) {
    apc_real alpha = minr(APC_PERIOD_S / APC_PAD_WINDOW_S, (apc_real) 1);
    apc_real n = (apc_real) (fc.pad_n[PAD_ACCEL] > 1 ? fc.pad_n[PAD_ACCEL] : 1);
    return fc.pad_var[PAD_ACCEL] * maxr((apc_real) 1 / n, alpha / (2 - alpha));
}

/* the launch freezes the calibration (none from too few rest samples, or with an error) */
static void pad_launch(void) {
    fc.st.pad_calibrated = pad_enough(PAD_ACCEL) && pad_enough(PAD_BARO) && !fc.st.config_error;
    if (fc.st.pad_calibrated) {
        fc.st.accel_bias_mps2 = fc.pad_mean[PAD_ACCEL] - APC_G0 * APC_SIN(pad_elevation());
        fc.st.baro_zero_m = fc.pad_mean[PAD_BARO];
    }
}

int apc_pad_pressure_error(apc_real mean_pa, apc_real pad_pa) {
    if (!is_finite(mean_pa)) return 0;
    return APC_FABS(mean_pa - pad_pa) <= APC_PAD_PRESSURE_REL_TOL * pad_pa ? 0 : APC_CFG_PRESSURE_PAD;
}

static const char *const config_texts[6] = {
    "accelerometer at rest not near g along the rail (in g? gravity removed? mounted reversed?)",
    "barometer at rest not near the pad's height (height above sea level instead of the pad?)",
    "elevation at rest not near the rail's in radians (degrees?)",
    "brake feedback outside the brakes' travel in radians (degrees?)",
    "sample interval not near the export's period in seconds (milliseconds?)",
    "static pressure at rest not near the rocket file's pad pressure (hPa? kPa? sea level?)"};

const char *apc_config_text(int code) {
    int i;
    if (code == 0) return "ok";
    for (i = 0; i < 6; i++)
        if (code & (1 << i)) return config_texts[i];
    return "unknown configuration error";
}

/* ------------------------------------------------------------------ API */
void apc_init(void) {
    int i, j;
    apc_status_t z = {0};
    fc.st = z;
    for (i = 0; i < 3; i++) {
        fc.st.boost_x[i] = 0;
        for (j = 0; j < 3; j++) fc.bP[i][j] = 0;
    }
    fc.bP[0][0] = 1; fc.bP[1][1] = (apc_real) 0.01; fc.bP[2][2] = 1;
    fc.a_last = 0;
    fc.elev_last = APC_RAIL_ELEV;
    fc.t_rest = 0;
    fc.has_rest = 0;
    fc.acc_meas = fc.t_acc_meas = 0;
    fc.accel_prev = (apc_real) APC_NAN;
    fc.has_theta_prev = 0;
    fc.neg_accel = 0;
    fc.ekf_on = 0;
    fc.seeded = 0;
    fc.seed_k = 0;
    fc.seed_check = 0;
    fc.seed_failed = 0;
    fc.seed_kept = 0;
    fc.has_lam = 0;
    fc.resume = 0;
    fc.seed_T0 = (apc_real) 0.5;
    fc.dz_dth1 = 0;
    fc.theta1_lin = 0;
    fc.cmd_last = 0;
    fc.has_cmd_last = 0;
    for (i = 0; i < NX; i++) fc.st.x[i] = (apc_real) APC_NAN;
    fc.st.plan_apogee_m = (apc_real) APC_NAN;
    fc.st.plan_T_s = (apc_real) APC_NAN;
    fc.st.t_launch_s = (apc_real) APC_NAN;
    fc.st.t_coast_s = (apc_real) APC_NAN;
    fc.st.phase = APC_PAD;
    fc.st.last_solve_ok = 1;
    fc.st.mode = APC_FULL;
    fc.st.stuck_at_rad = (apc_real) APC_NAN;
    fc.st.brake_rad = 0;
    for (i = 0; i < 2; i++) fc.bad_s[i] = fc.good_s[i] = 0;
    fc.frozen_s = fc.last_baro = fc.stuck_s = fc.fb_prev = fc.fb_last = 0;
    fc.has_last_baro = fc.frozen = fc.has_fb = 0;
    {
        apc_real d[APC_NA] = {1, (apc_real) 0.01, APC_AIR_VAR_T0, APC_AIR_VAR_BIAS0, APC_AIR_VAR_TAU0};
        for (i = 0; i < APC_NA * APC_NA; i++) fc.air_P[i] = 0;
        for (i = 0; i < APC_NA; i++) {
            fc.air_P[i * APC_NA + i] = d[i];
            fc.st.air_x[i] = 0;
        }
        fc.st.air_x[3] = APC_AIR_BIAS0;
        fc.st.air_x[4] = APC_AIR_TAU0;
    }
    fc.st.air_dT_sigma_K = APC_SQRT(APC_AIR_VAR_T0);
    fc.air_acc_prev = fc.air_sel_prev = fc.boost_acc = fc.target_ratio = fc.air_t = 0;
    fc.air_on = fc.has_air_prev = fc.has_target_ratio = fc.pad_p_n = 0;
    fc.pad_p_sum = 0;
    fc.st.target_agl_m = APC_TARGET_AGL_M;
    fc.st.pad_pressure_pa = APC_PAD_PRESSURE_PA;
    for (i = 0; i < 4; i++) {
        fc.pad_n[i] = 0;
        fc.pad_mean[i] = fc.pad_var[i] = 0;
    }
}

apc_real apc_step(const apc_sample *s, apc_real dt) {
    apc_real t = s->t_s, cmd, raw[2], baro, accel, mean, climb, bP[9], h_ref, baro_geo;
    const apc_real *P = 0;
    int locked = 1, used[2], k, n = 3, ivz = 1;
    fc.st.steps++;
    baro_geo = baro_height(s, &h_ref);
    raw[BARO] = usable(BARO, baro_geo, APC_BARO_MIN_M, APC_BARO_MAX_M);
    raw[ACCEL] = usable(ACCEL, s->accel_mps2, APC_ACCEL_MIN, APC_ACCEL_MAX);
    if (fc.st.pad_calibrated) {        /* the pad's zero and bias, from the launch on */
        raw[BARO] -= fc.st.baro_zero_m;
        raw[ACCEL] -= fc.st.accel_bias_mps2;
    }
    if (!is_finite(s->elev_rad)) fc.st.elev_missing++;
    /* a dead sensor feeds no filter until it is back */
    baro = fc.st.dead[BARO] ? (apc_real) APC_NAN : raw[BARO];
    accel = fc.st.dead[ACCEL] ? (apc_real) APC_NAN : raw[ACCEL];
    if (is_finite(s->brake_fb_rad)) {
        if (!(-APC_PAD_BRAKE_TOL <= s->brake_fb_rad && s->brake_fb_rad <= APC_THETA_MAX + APC_PAD_BRAKE_TOL))
            fc.st.config_error |= APC_CFG_BRAKE_FB_RANGE;
        brake_feedback(dt, fc.st.theta_belief_rad, s->brake_fb_rad);
        mean = fc.has_fb ? (apc_real) 0.5 * (fc.fb_last + s->brake_fb_rad) : s->brake_fb_rad;
        fc.fb_last = s->brake_fb_rad;
        fc.has_fb = 1;
    } else {
        mean = fc.st.applied_belief_rad;
    }
    if (fc.st.phase == APC_PAD) {
        if (is_finite(s->elev_rad)) fc.elev_last = s->elev_rad;
        if (!fc.has_rest) {
            fc.t_rest = t;
            fc.has_rest = 1;
        }
        if (is_finite(accel) && accel > APC_LAUNCH_G * APC_G0) {
            apc_real tau;
            fc.st.phase = APC_BOOST;
            if (fc.pad_p_n)       /* a pressure input: its units */
                fc.st.config_error |= apc_pad_pressure_error(pad_zero(), APC_PAD_PRESSURE_PA);
            pad_launch();
            if (fc.st.pad_calibrated) {   /* the filter's pad height was the barometer's rest reading */
                fc.st.boost_x[2] -= fc.st.baro_zero_m;
                accel -= fc.st.accel_bias_mps2;
                baro -= fc.st.baro_zero_m;
            }
            /* the ignition dated on the nominal thrust's rise, the climb on the rail since */
            tau = boost_launch(accel, t - fc.t_rest, APC_SIN(fc.elev_last));
            fc.st.t_launch_s = t - tau;
            fc.a_last = accel * APC_SIN(fc.elev_last) - APC_G0;
            fc.acc_meas = accel;
            fc.t_acc_meas = tau;
            if (fc.st.pad_calibrated) {   /* the bias known as well as the pad's mean measured it */
                for (k = 0; k < APC_NA; k++) fc.air_P[3 * APC_NA + k] = fc.air_P[k * APC_NA + 3] = 0;
                fc.air_P[3 * APC_NA + 3] = pad_bias_variance() + APC_AIR_VAR_DRIFT;
            }
            air_launch(fc.st.boost_x[0], fc.st.boost_x[1], fc.bP[0][0], fc.bP[1][1], tau);
            fc.air_acc_prev = accel;
            fc.air_sel_prev = APC_SIN(fc.elev_last);
            fc.has_air_prev = 1;
        } else {
            pad_sample(baro, accel, s->elev_rad, dt);
            if (is_finite(accel) && accel < APC_REST_G * APC_G0) fc.t_rest = t;
        }
        boost_update(baro);
        used[BARO] = is_finite(baro);
        used[ACCEL] = is_finite(accel);
    } else if (fc.st.phase == APC_BOOST) {
        apc_real tb = t - fc.st.t_launch_s, acc;   /* since the dated ignition: the thrust curve's clock */
        int out;
        if (is_finite(s->elev_rad)) fc.elev_last = s->elev_rad;
        if (is_finite(accel)) {
            fc.acc_meas = accel;
            fc.t_acc_meas = tb;
            acc = accel;
        } else {   /* the last sample's drag held, the motor's thrust followed on the curve's clock */
            acc = fc.acc_meas + specific_thrust(tb) - specific_thrust(fc.t_acc_meas);
        }
        fc.boost_acc = acc;
        {   /* linear from the last sample's */
            apc_real a_vert = acc * APC_SIN(fc.elev_last) - APC_G0;
            boost_predict(fc.a_last, a_vert, dt);
            fc.a_last = a_vert;
        }
        used[BARO] = boost_update(baro);
        used[ACCEL] = is_finite(accel);
        if (is_finite(accel)) fc.neg_accel = accel < 0 ? fc.neg_accel + 1 : 0;   /* a gap does not break the run */
        /* past the burn time: two negative samples, or in a gap the prediction negative */
        out = fc.neg_accel >= 2 || (!is_finite(accel) && acc < 0);
        if ((out && tb >= APC_BURN_S) || tb > (apc_real) 1.5 * APC_BURN_S) {
            fc.st.phase = APC_COAST;
            fc.st.t_coast_s = t;
        }
        air_step(fc.boost_acc, APC_SIN(fc.elev_last), dt, is_finite(baro) ? h_ref : (apc_real) APC_NAN);
        if (fc.st.phase == APC_COAST) {
            /* the coast EKF from the air filter's height and climb rate (its bias and the barometer's
               lag learnt with the day's air) and its lag, within the EKF's range */
            apc_real z = fc.st.air_x[0], vz = fc.st.air_x[1];
            apc_real tau = minr(maxr(fc.st.air_x[4], APC_EKF_TAU_MIN), APC_EKF_TAU_MAX);
            apc_real path = is_finite(s->elev_rad) ? s->elev_rad : APC_RAIL_ELEV;
            apc_real vh = vz / APC_TAN(maxr(path, (apc_real) 0.2)), sp = APC_SQRT(vh * vh + vz * vz), r;
            /* the lagged baro height carries the barometer's unknown lag and port error at this speed */
            fc.arg[0] = &vz; fc.arg[1] = &sp;
            fc.res[0] = &r;
            apc_baro_variance(fc.arg, fc.res, fc.iw, fc.w, 0);
            ekf_start(z, vh, vz, z - tau * vz, fc.air_P[0] + 4, 100, fc.air_P[APC_NA + 1] + 9, fc.bP[2][2] + 4 + r);
            fc.st.x[7] = tau;
            if (fc.st.pad_calibrated) fc.P[6 * NX + 6] = APC_PAD_BIAS_VAR0;   /* the bias's drift since the pad */
        }
        for (k = 0; k < 9; k++) bP[k] = fc.bP[k % 3][k / 3];
        P = bP;
    } else {
        apc_real y[3], u[3], a, mach;
        y[0] = baro; y[1] = accel; y[2] = s->elev_rad;
        /* the speeds follow the accelerometer over the step (its two ends), the model without it */
        ekf_predict(mean, dt, is_finite(fc.accel_prev) ? (apc_real) 0.5 * (fc.accel_prev + accel) : accel);
        ekf_update(y, mean, u);
        used[BARO] = u[0] != 0;
        used[ACCEL] = u[1] != 0;
        {
            apc_real z = maxr(fc.st.x[0], 0);
            fc.arg[0] = &z;
            fc.res[0] = &a;
            apc_sound_speed(fc.arg, fc.res, fc.iw, fc.w, 0);
        }
        if (fc.st.phase == APC_COAST && fc.air_on) {
            if (is_finite(s->elev_rad)) fc.elev_last = s->elev_rad;
            air_step(accel, APC_SIN(fc.elev_last), dt, is_finite(baro) ? h_ref : (apc_real) APC_NAN);
        }
        if (fc.st.x[2] < -APC_DESCENT_VZ) fc.st.phase = APC_DESCENT;   /* past apogee: shut for good */
        mach = APC_SQRT(fc.st.x[1] * fc.st.x[1] + fc.st.x[2] * fc.st.x[2]) / a;
        locked = fc.st.phase == APC_DESCENT || mach > APC_MACH_LIMIT || t < fc.st.t_coast_s + APC_SETTLE_S;
        P = fc.P; n = NX; ivz = 2;
    }
    fc.accel_prev = accel;
    for (k = 0; k < 2; k++) {
        if (fc.st.dead[k]) used[k] = is_finite(raw[k]);
        else if (is_finite(raw[k]) && !used[k]) fc.st.rejected_by[k]++;
    }
    climb = fc.st.phase >= APC_COAST ? fc.st.x[2] : fc.st.boost_x[1];
    health_update(dt, used);
    baro_frozen(dt, raw[BARO], climb);
    locked = choose_mode(P, n, ivz) == APC_BRAKES_CLOSED || locked || fc.st.config_error != 0;
    fc.st.target_agl_m = target_height();
    fc.st.pad_pressure_pa = pad_zero();
    /* the controller starts from where the brakes are: the feedback, else the servo model */
    fc.st.brake_rad = fc.has_fb ? fc.fb_last : fc.st.theta_belief_rad;
    if (locked) {
        if (fc.st.phase == APC_COAST && fc.ekf_on && !fc.seeded) seed_step(t, fc.st.brake_rad);
        cmd = 0;
    } else {
        cmd = nmpc_step(t, fc.st.brake_rad, dt);
    }
    fc.st.locked = locked;
    if (!locked) fc.air_on = 0;    /* the brakes move from now on: the air estimate is held */
    fc.st.theta_cmd_rad = cmd;
    fc.st.plan_apogee_m = fc.st.has_plan ? fc.plan_z : (apc_real) APC_NAN;
    fc.st.plan_T_s = fc.st.has_plan ? fc.plan_T : (apc_real) APC_NAN;
    servo(cmd, dt);
    return cmd;
}

const apc_status_t *apc_status(void) { return &fc.st; }

apc_real apc_predict_apogee(apc_real theta) {
    apc_real pv[6], nodes[NN], T, z, vz, jac[2 * NN + 2];
    int i, it;
    if (!fc.ekf_on) return (apc_real) APC_NAN;
    if (fc.st.x[2] <= 0) return fc.st.x[0];
    pvec(pv, theta);
    for (i = 0; i < NN; i++) nodes[i] = theta;
    T = maxr(fc.st.x[2] / APC_G0 * (apc_real) 0.8, (apc_real) 0.05);
    for (it = 0; it < 8; it++) {
        apc_real dv, step;
        if (roll(pv, nodes, T, &z, &vz, jac)) return (apc_real) APC_NAN;
        dv = jac[2 * NN + 1];
        if (!(dv < 0)) break;
        step = -vz / dv;
        T = minr(maxr(T + step, (apc_real) 0.05), (apc_real) 60.0);
        if (APC_FABS(step) < (apc_real) 1e-4) break;
    }
    if (roll(pv, nodes, T, &z, &vz, jac)) return (apc_real) APC_NAN;
    return z;
}
