/* apc_flight.h: the 6-DoF truth stepped as apogee_ctl.simulate steps it (double precision). */
#ifndef APC_FLIGHT_H
#define APC_FLIGHT_H

#define APC_TNX 13

typedef struct {
    double dt_boost, h_coast, burn_s, t_max_s, ceiling_m, period_s;
    /* a speed [m/s] or a body rate [rad/s] beyond these: the flight diverged numerically
     * (apogee_ctl.model.plausibility), a failure and never an apogee */
    double speed_diverged, rate_diverged;
    int n_boost, per, iz, ivz, nu;
    int stretched;   /* 1: the burn is stretched (apogee_ctl.simulate.boost_span): the grid runs to the stretch */
    int k_rail0, k_rail1;   /* boost steps k_rail0 <= k < k_rail1 may leave the rail (split where they leave) */
    const double *t_grid;   /* the boost's n_boost + 1 step boundaries [s] (apogee_ctl.model.stepgrid) */
} apc_flight_opts;

/* 1 when the state x has diverged numerically (o->speed_diverged, o->rate_diverged), else 0 */
int apc_diverged(const apc_flight_opts *o, const double *x);
/* time of step k [s]: the boost's grid (cut at the thrust curve's knots) ending at burnout, then coast steps */
double apc_time_of(const apc_flight_opts *o, int k);
/* length of step k [s] */
double apc_step_of(const apc_flight_opts *o, int k);
/* what steps step k: APC_STEP_BOOST, APC_STEP_COAST, or APC_STEP_RAIL (the boost step split where it leaves the rail) */
enum { APC_STEP_BOOST = 0, APC_STEP_COAST = 1, APC_STEP_RAIL = 2 };
int apc_step_kind(const apc_flight_opts *o, int k);
/* one RK4 step of size h of the boost or the coast model (kind: apc_step_kind) */
void apc_truth_step(int kind, const double *x, double t, double h, const double *u, const double *p, double *xn);
/* what the sensors sense: axial specific force [m/s^2], airspeed [m/s], Mach number [-] */
void apc_truth_sense(const double *x, double t, const double *u, const double *p, double out[3]);
/* the sub-step [s] of step k (from x) where v_z = 0, and the state there */
double apc_truth_apogee_step(const apc_flight_opts *o, int k, const double *x, const double *u, const double *p,
                             double *xa);
/* pad to apogee with the brakes at brake_rad, in one call: 0, or 2 non-finite, 3 above the ceiling,
 * 4 no apogee by t_max, 5 never leaves the pad, 6 diverged (apc_diverged) */
int apc_fly_open(const apc_flight_opts *o, const double *p, const double *x0, double brake_rad, double *apogee_m,
                 double *t_apogee_s);
/* from step k0 at state x0 to apogee on a brake schedule: angle[k] [rad] at the start of step k
 * (apc_time_of), the last held beyond n_angle - 1, linear across each coast step, each coast step cut
 * into subs equal RK4 steps (the boost's angles zero: the caller checks). subs 0: stop at burnout
 * (status 8, its state in x_burnout; a caller asks the coast's substeps there and goes on from it).
 * out: the apogee [m], its time [s], and the first step start at or after limits[0] [s] whose Mach
 * number is at most limits[1] (where the brakes may first open; the apogee's time if none; out[2]
 * not NaN on entry: found before). A state apc_diverged finds
 * [rad/s] is status 6 (diverged); else the status as apc_fly_open's */
int apc_fly_ramp(const apc_flight_opts *o, const double *p, const double *x0, int k0, int subs, const double *angle,
                 int n_angle, const double limits[2], double out[3], double *x_burnout);
/* n flights, one after another: row i of P (np parameters) from row i of X0 (the pad state); status[i] as
 * apc_fly_open's (apogee and time NaN where it is not 0); returns how many failed. Reentrant: the work
 * arrays are per thread, so threads may fly disjoint rows at once */
int apc_fly_open_many(const apc_flight_opts *o, int n, int np, const double *P, const double *X0, double brake_rad,
                      double *apogee_m, double *t_apogee_s, int *status);

#endif
