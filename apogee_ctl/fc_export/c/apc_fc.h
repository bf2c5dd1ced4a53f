/* apc_fc.h: the air-brake flight computer, three calls.
 *
 *   apc_init()                      once on the pad (also resets a flight);
 *   apc_step(&sample, dt_s)         every control period: the brake command [rad];
 *   apc_status()                    what the flight computer believes (read-only).
 *
 * The pad is a calibration: call apc_step from power-up, the rocket at rest on the rail, every
 * control period (at least APC_PAD_MIN_S before ignition, APC_PAD_WINDOW_S is best). The rest
 * samples give the accelerometer's bias (reading less g sin(elevation)) and the barometer's zero,
 * and are checked for their units: an accelerometer in g or with gravity removed, a barometer
 * above sea level, an elevation in degrees, a dt in ms, and (at any time) brake feedback in
 * degrees each set a bit of apc_status()->config_error (enum apc_config_error, apc_config_text())
 * and keep the brakes shut. Units: baro_m [m above the pad], accel_mps2 [m/s^2, at rest +g
 * sin(elevation)], elev_rad [rad], brake_fb_rad [rad], dt_s [s].
 *
 * All memory is static (one flight computer per program): the state and the work arrays of
 * the generated functions are fixed-size arrays whose sizes apc_constants.h states
 * (APC_SZ_W reals, APC_SZ_IW ints, APC_SZ_ARG / APC_SZ_RES pointers). Nothing is allocated,
 * on the heap or otherwise, after apc_init, nor by it.
 *
 * A sensor sample that is missing (dropout) is NaN; apc_is_missing() tests for it.
 */
#ifndef APC_FC_H
#define APC_FC_H

#include "apc_constants.h"

#ifdef __cplusplus
extern "C" {
#endif

/* One sensor sample. The field order is part of the API and stays: new fields are appended.
 * The barometer gives pressure_pa (static pressure [Pa]): it is zeroed on the pad (the mean of the
 * pad's samples) and converted to height with the flight computer's own estimate of the day's
 * air. Alternatively (pressure_pa NaN) a height baro_m: geometric height above the pad, or, when
 * the export was made with --baro-height standard_altimeter (APC_BARO_HEIGHT_ALTIMETER 1), the
 * reading of a standard-atmosphere altimeter zeroed on the pad. */
typedef struct {
    apc_real t_s;          /* time of the sample since power-up [s] (the flight computer's clock) */
    apc_real baro_m;       /* barometric height above the pad [m] (see above), NaN if missing or if pressure_pa is given */
    apc_real accel_mps2;   /* axial specific force [m/s^2], NaN if missing */
    apc_real elev_rad;     /* elevation of the body axis from the attitude reference [rad], NaN if missing */
    apc_real brake_fb_rad; /* brake servo position feedback [rad], NaN if the servo has none */
    apc_real pressure_pa;  /* static pressure [Pa], NaN if missing or if the barometer gives a height */
} apc_sample;

enum apc_phase { APC_PAD = 0, APC_BOOST = 1, APC_COAST = 2, APC_DESCENT = 3 };  /* descent: past apogee, brakes shut */
enum apc_mode { APC_FULL = 0, APC_BARO_ONLY = 1, APC_ACCEL_ONLY = 2, APC_BRAKES_CLOSED = 3 };

/* What the flight computer believes and how it got there. */
typedef struct {
    int phase;                 /* enum apc_phase */
    int locked;                /* 1: brakes held shut (boost, Mach above the limit, settling) */
    int has_plan;              /* 1: a feasible brake plan exists */
    int fallbacks;             /* steps that fell back to the last feasible plan */
    int rejected;              /* measurements rejected by the innovation gates */
    int steps;                 /* calls of apc_step */
    int last_solve_ok;         /* 1: the last plan update succeeded */
    int mode;                  /* enum apc_mode */
    int dead[2];               /* 1: sensor (baro, accel) dead: it feeds no filter */
    int missing[2], implausible[2], rejected_by[2];  /* samples not used, per sensor (baro, accel) */
    int mode_changes, untrusted_steps, closed_steps; /* mode changes; steps the estimate was untrusted;
                                                        steps in brakes_closed */
    int brake_stuck;           /* 1: the brake's feedback stayed away from the servo model (stuck) */
    apc_real t_launch_s, t_coast_s;       /* the dated ignition and the detected burnout [s] */
    apc_real x[APC_NX];        /* coast EKF state: z [m], v_h, v_z [m/s], z_baro [m], drag_scale,
                                  brake_cd0_scale [-], accel bias [m/s^2], baro lag [s],
                                  static-port coefficient [-], baro error per brake angle [m/rad] */
    apc_real boost_x[3];       /* boost filter: z [m], v_z [m/s], z_baro [m] */
    apc_real theta_cmd_rad;    /* last command [rad] */
    apc_real theta_belief_rad; /* servo position the flight computer believes [rad] */
    apc_real applied_belief_rad; /* its mean over the last control period [rad] */
    apc_real plan_apogee_m;    /* apogee of the current plan [m] (NaN without one) */
    apc_real plan_T_s;         /* time to apogee of the current plan [s] */
    apc_real stuck_at_rad;     /* feedback angle at which the brake was found stuck [rad] (NaN: not) */
    apc_real brake_rad;        /* where the flight computer takes the brakes to be: feedback, else model [rad] */
    /* appended: the day's air (field order stable, new fields after these) */
    apc_real air_x[APC_NA];    /* air filter: z [m], v_z [m/s], air temperature offset from the rocket
                                  file's [K], accelerometer bias [m/s^2], barometer lag [s] */
    apc_real air_dT_sigma_K;   /* standard deviation of the temperature offset [K] */
    apc_real pad_pressure_pa;  /* the barometer's zero [Pa] */
    apc_real target_agl_m;     /* the target as a geometric height above the pad in the estimated air [m] */
    /* the pad (apogee_ctl.control.pad): configuration errors, calibration, the missing elevation */
    int config_error;          /* 0, or a sum of enum apc_config_error bits: the brakes stay shut */
    int pad_calibrated;        /* 1: the launch froze a calibration from enough rest samples */
    int pad_samples;           /* rest samples of the accelerometer taken on the pad */
    int elev_missing;          /* samples without an elevation (NaN) */
    apc_real accel_bias_mps2;  /* the accelerometer's bias learnt on the pad [m/s^2] */
    apc_real baro_zero_m;      /* the barometer's rest reading, subtracted from the launch on [m] */
    apc_real pad_accel_sigma_mps2, pad_baro_sigma_m;  /* the rest noise of each [m/s^2], [m] */
} apc_status_t;

/* Configuration errors, found on the pad (and brake feedback at any time): each keeps the brakes
 * shut for the flight; apc_config_text() says which in words. */
enum apc_config_error {
    APC_CFG_ACCEL_UNITS = 1,     /* accelerometer at rest not near g along the rail (in g? gravity removed?) */
    APC_CFG_BARO_ZERO = 2,       /* barometer at rest not near the pad's height (above sea level?) */
    APC_CFG_ELEV_UNITS = 4,      /* elevation at rest not near the rail's in radians (degrees?) */
    APC_CFG_BRAKE_FB_RANGE = 8,  /* brake feedback outside the brakes' travel in radians (degrees?) */
    APC_CFG_DT_UNITS = 16,       /* sample interval not near the export's period in seconds (ms?) */
    APC_CFG_PRESSURE_PAD = 32    /* static pressure at rest not near the rocket file's pad pressure */
};

void apc_init(void);
apc_real apc_step(const apc_sample *sample, apc_real dt_s);
const apc_status_t *apc_status(void);

/* The configuration errors of code (apc_status()->config_error) in words; "ok" for 0. One error's
 * text for a single bit; for several, the first's (test the bits for the others). */
const char *apc_config_text(int code);

/* The pressure check of the pad (APC_CFG_PRESSURE_PAD when mean_pa [Pa] is not within
 * APC_PAD_PRESSURE_REL_TOL of pad_pa [Pa], else 0; NaN: not checked). */
int apc_pad_pressure_error(apc_real mean_pa, apc_real pad_pa);

/* Apogee [m] predicted on board from the current estimate with the brakes held at theta_rad
 * (Newton on the time to apogee over the generated roll-out); NaN before burnout. */
apc_real apc_predict_apogee(apc_real theta_rad);

/* Sizes of what the library holds, for the linker map of a board (bytes). */
int apc_state_bytes(void);

/* The whole state copied out to dst (apc_state_bytes() bytes) and back in from src: a step run
 * again from the same state gives the same command (a benchmark replays steps to time them). */
void apc_state_save(void *dst);
void apc_state_load(const void *src);

static inline int apc_is_missing(apc_real v) { return v != v; }

#ifdef __cplusplus
}
#endif
#endif
