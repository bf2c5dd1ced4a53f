/* apc_flight.c: the 6-DoF truth (generated RK4 steps of the one flight model) stepped to apogee
 * the way apogee_ctl.simulate does: the boost's grid (cut at the thrust curve's knots, fine around
 * the launch's events) ending at burnout, fixed coast steps, the
 * apogee located by bracketed Newton on a partial RK4 step. */
#include <math.h>
#include <string.h>
#include "apc_truth.h"
#include "apc_flight.h"

/* the generated functions' work arrays, one set per thread (flights fly on several threads at once) */
static _Thread_local int iw_t[APC_TRUTH_SZ_IW];
static _Thread_local double w_t[APC_TRUTH_SZ_W];
static _Thread_local const double *arg_t[APC_TRUTH_SZ_ARG];
static _Thread_local double *res_t[APC_TRUTH_SZ_RES];

double apc_time_of(const apc_flight_opts *o, int k) {
    return k <= o->n_boost ? o->t_grid[k] : o->burn_s + (k - o->n_boost) * o->h_coast;
}

double apc_step_of(const apc_flight_opts *o, int k) {
    return k < o->n_boost ? o->t_grid[k + 1] - o->t_grid[k] : o->h_coast;
}

int apc_step_kind(const apc_flight_opts *o, int k) {
    if (k >= o->n_boost) return APC_STEP_COAST;
    return k >= o->k_rail0 && k < o->k_rail1 ? APC_STEP_RAIL : APC_STEP_BOOST;
}

void apc_truth_step(int kind, const double *x, double t, double h, const double *u, const double *p, double *xn) {
    arg_t[0] = x; arg_t[1] = &t; arg_t[2] = u; arg_t[3] = p; arg_t[4] = &h; res_t[0] = xn;
    if (kind == APC_STEP_COAST) apc_truth_coast(arg_t, res_t, iw_t, w_t, 0);
    else if (kind == APC_STEP_RAIL) apc_truth_rail(arg_t, res_t, iw_t, w_t, 0);
    else apc_truth_boost(arg_t, res_t, iw_t, w_t, 0);
}

void apc_truth_sense(const double *x, double t, const double *u, const double *p, double out[3]) {
    arg_t[0] = &t; arg_t[1] = x; arg_t[2] = u; arg_t[3] = p; res_t[0] = out;
    apc_truth_accel_axial(arg_t, res_t, iw_t, w_t, 0);
}

static void partial(const double *x, double t, const double *u, const double *p, double tau, double *xt, double *dx) {
    arg_t[0] = x; arg_t[1] = &t; arg_t[2] = u; arg_t[3] = p; arg_t[4] = &tau; res_t[0] = xt; res_t[1] = dx;
    apc_truth_partial(arg_t, res_t, iw_t, w_t, 0);
}

double apc_truth_apogee_step(const apc_flight_opts *o, int k, const double *x, const double *u, const double *p,
                             double *xa) {
    double t = apc_time_of(o, k), a = 0, b = apc_step_of(o, k), tau = 0.5 * (a + b), xt[APC_TNX], dx[APC_TNX];
    int it;
    for (it = 0; it < 40; it++) {
        double g, dg, nw;
        partial(x, t, u, p, tau, xt, dx);
        g = -xt[o->ivz];
        dg = -dx[o->ivz];
        if (fabs(g) < 1e-12) break;
        if (g > 0) b = tau; else a = tau;
        nw = dg != 0 ? tau - g / dg : 0.5 * (a + b);
        if (!(a < nw && nw < b)) nw = 0.5 * (a + b);
        if (fabs(nw - tau) < 1e-12) { tau = nw; break; }
        tau = nw;
    }
    partial(x, t, u, p, tau, xa, dx);
    return tau;
}

int apc_diverged(const apc_flight_opts *o, const double *x) {
    double speed2 = 0, rate = 0;
    int j;
    for (j = 3; j < 6; j++) speed2 += x[j] * x[j];
    for (j = 10; j < 13; j++) rate = fabs(x[j]) > rate ? fabs(x[j]) : rate;
    return speed2 > o->speed_diverged * o->speed_diverged || rate > o->rate_diverged;
}

int apc_fly_open(const apc_flight_opts *o, const double *p, const double *x0, double brake_rad, double *apogee_m,
                 double *t_apogee_s) {
    double x[APC_TNX], X[APC_TNX], u[2] = {0, 0};
    int k, j;
    memcpy(x, x0, sizeof(x));
    for (k = 0;; k++) {
        double t = apc_time_of(o, k);
        int coast = k >= o->n_boost;
        if (t > o->t_max_s) return 4;
        u[0] = coast ? brake_rad : 0;
        apc_truth_step(apc_step_kind(o, k), x, t, apc_step_of(o, k), u, p, X);
        for (j = 0; j < APC_TNX; j++)
            if (!(X[j] - X[j] == 0)) return 2;
        if (apc_diverged(o, X)) return 6;
        if (X[o->ivz] <= 0 && X[o->iz] > 0.5) {
            double xa[APC_TNX], tau = apc_truth_apogee_step(o, k, x, u, p, xa);
            *apogee_m = xa[o->iz];
            *t_apogee_s = t + tau;
            return 0;
        }
        if (X[o->iz] > o->ceiling_m) return 3;
        if (k > o->n_boost + 100 && X[o->iz] < 0.5) return 5;
        memcpy(x, X, sizeof(x));
    }
}

static void ramp_step(const double *x, double t, double h, const double *u0, const double *u1, const double *p,
                      double *xn) {
    arg_t[0] = x; arg_t[1] = &t; arg_t[2] = u0; arg_t[3] = u1; arg_t[4] = p; arg_t[5] = &h; res_t[0] = xn;
    apc_truth_coast_ramp(arg_t, res_t, iw_t, w_t, 0);
}

int apc_fly_ramp(const apc_flight_opts *o, const double *p, const double *x0, int k0, int subs, const double *angle,
                 int n_angle, const double limits[2], double out[3], double *x_burnout) {
    double x[APC_TNX], X[APC_TNX], u0[2] = {0, 0}, u1[2] = {0, 0}, sense[3];
    int k, j, found = out[2] == out[2];
    memcpy(x, x0, sizeof(x));
    for (k = k0;; k++) {
        double t = apc_time_of(o, k);
        int coast = k >= o->n_boost;
        if (t > o->t_max_s) return 4;
        if (k == o->n_boost) {
            memcpy(x_burnout, x, sizeof(x));
            if (subs < 1) return 8;
        }
        u0[0] = coast ? angle[k < n_angle ? k : n_angle - 1] : 0;
        u1[0] = coast ? angle[k + 1 < n_angle ? k + 1 : n_angle - 1] : 0;
        if (!found && t >= limits[0]) {      /* the first sample past limits[0] whose Mach is within limits[1] */
            apc_truth_sense(x, t, u0, p, sense);
            if (sense[2] <= limits[1]) {
                out[2] = t;
                found = 1;
            }
        }
        if (coast) {      /* subs equal RK4 steps, the angle linear across them (rk4_step's substeps) */
            double h = apc_step_of(o, k), hs = subs == 1 ? h : h / subs, xs[APC_TNX], ua[2] = {0, 0}, ub[2] = {0, 0};
            int i;
            memcpy(xs, x, sizeof(xs));
            for (i = 0; i < subs; i++) {
                ua[0] = i == 0 ? u0[0] : u0[0] + (u1[0] - u0[0]) * ((double) i / subs);
                ub[0] = i == subs - 1 ? u1[0] : u0[0] + (u1[0] - u0[0]) * ((double) (i + 1) / subs);
                ramp_step(xs, i == 0 ? t : t + i * hs, hs, ua, ub, p, X);
                memcpy(xs, X, sizeof(xs));
            }
        } else {
            apc_truth_step(apc_step_kind(o, k), x, t, apc_step_of(o, k), u0, p, X);
        }
        for (j = 0; j < APC_TNX; j++)
            if (!(X[j] - X[j] == 0)) return 2;
        if (apc_diverged(o, X)) return 6;
        if (X[o->ivz] <= 0 && X[o->iz] > 0.5) {
            double xa[APC_TNX], tau = apc_truth_apogee_step(o, k, x, u0, p, xa);
            out[0] = xa[o->iz];
            out[1] = t + tau;
            if (!found) out[2] = out[1];
            return 0;
        }
        if (X[o->iz] > o->ceiling_m) return 3;
        if (k > o->n_boost + 100 && X[o->iz] < 0.5) return 5;
        memcpy(x, X, sizeof(x));
    }
}

int apc_fly_open_many(const apc_flight_opts *o, int n, int np, const double *P, const double *X0, double brake_rad,
                      double *apogee_m, double *t_apogee_s, int *status) {
    int i, failed = 0;
    for (i = 0; i < n; i++) {
        status[i] = apc_fly_open(o, P + (long)i * np, X0 + (long)i * APC_TNX, brake_rad, apogee_m + i, t_apogee_s + i);
        if (status[i]) {
            apogee_m[i] = t_apogee_s[i] = NAN;
            failed++;
        }
    }
    return failed;
}
