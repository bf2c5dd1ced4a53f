/* apc_flight.h: the 6-DoF truth stepped as apogee_ctl.simulate steps it (double precision). */
#ifndef APC_FLIGHT_H
#define APC_FLIGHT_H

#define APC_TNX 13

typedef struct {
    double dt_boost, h_coast, burn_s, t_max_s, ceiling_m, period_s;
    int n_boost, per, iz, ivz, nu;
    int stretched;   /* 1: the burn is stretched (apogee_ctl.simulate.boost_span): the longer boost grid */
} apc_flight_opts;

/* which generated RK4 step flies step k: the boost's (on the burn's grid or the stretched burn's) or the coast's */
#define APC_STEP_BOOST 0
#define APC_STEP_COAST 1
#define APC_STEP_BOOST_STRETCHED 2
int apc_step_kind(const apc_flight_opts *o, int k);

/* time of step k [s]: equal boost steps ending at burnout, then coast steps */
double apc_time_of(const apc_flight_opts *o, int k);
/* one RK4 step of the boost or the coast model (kind: APC_STEP_*) */
void apc_truth_step(int kind, const double *x, double t, const double *u, const double *p, double *xn);
/* what the sensors sense: axial specific force [m/s^2], airspeed [m/s], Mach number [-] */
void apc_truth_sense(const double *x, double t, const double *u, const double *p, double out[3]);
/* the sub-step [s] from (x, t) where v_z = 0, and the state there */
double apc_truth_apogee_step(const apc_flight_opts *o, const double *x, double t, const double *u, const double *p,
                             double *xa);
/* pad to apogee with the brakes at brake_rad, in one call: 0, or 2 non-finite, 3 above the ceiling,
 * 4 no apogee by t_max, 5 never leaves the pad */
int apc_fly_open(const apc_flight_opts *o, const double *p, const double *x0, double brake_rad, double *apogee_m,
                 double *t_apogee_s);

#endif
