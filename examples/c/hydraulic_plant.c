/*
 * The fluidamp controller, through its C ABI, on a small C plant: one axis
 * of the reference rig (20 kg tool, 25/12 mm cylinder, 6.895 MPa supply)
 * on a vertical axis, with the controller's own actuator model (ideal
 * kinematic actuator plus fluid spring, paper eq. 5-10) behind the
 * reference rig's 100 Hz spool (second order, zeta 0.7, the valve the
 * default configuration's valve model describes), viscous friction,
 * and an operator whose arm is a spring-damper following a 5 cm, 0.5 Hz
 * hand motion; at rest the operator carries 1/(1+rho) of the weight. The
 * controller runs at 1 kHz; the plant at 100 kHz (semi-implicit Euler).
 *
 * One simulated second, then checks: every command finite and in [-1, 1],
 * no fault reported, the tool inside its stroke, the actuator force
 * bounded and tracking rho*F_h; then a NaN load-cell sample must latch the
 * safe command, and an uninitialised block must get it too. Exit status 0
 * on success. Build: see `make c-example`.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fluidamp.h"

#define M_P 20.0      /* kg, moving mass */
#define C_VISC 50.0   /* N s/m, viscous friction */
#define G 9.81        /* m/s^2, gravity along -x */
#define K_ARM 2000.0  /* N/m, operator's arm stiffness */
#define B_ARM 100.0   /* N s/m, operator's arm damping */
#define H 1e-5        /* s, plant step */
#define N_CTRL 100    /* plant steps per controller period (1 kHz) */
#define PI 3.14159265358979323846
#define W_SPOOL (2.0 * PI * 100.0) /* rad/s, spool natural frequency */
#define Z_SPOOL 0.7                /* -, spool damping */

/* Fluid-spring stiffness K(x_I), eq. 7. */
static double stiffness(const FaCylinderConfig *c, double x_i) {
    return c->beta * (c->a1 / (c->l10 + x_i) + c->a2 / (c->l20 - x_i));
}

/* Loaded velocity gain gamma_q(sgn u, F_a), eq. 10 with tank at 0 Pa gauge. */
static double gamma_q(const FaCylinderConfig *c, int u_nonneg, double f_a) {
    double den = c->a1 * c->a1 * c->a1 + c->a2 * c->a2 * c->a2;
    double load = u_nonneg ? c->a1 * c->p_s - f_a : c->a2 * c->p_s + f_a;
    if (load < 0.0) load = 0.0; /* stalled: no flow */
    return c->k_v * sqrt(load / den);
}

int main(void) {
    /* Built against the header of the library it links? */
    if (fluidamp_abi_version() != FLUIDAMP_ABI_VERSION) {
        fprintf(stderr, "header ABI %d, library ABI %u\n", FLUIDAMP_ABI_VERSION, fluidamp_abi_version());
        return 1;
    }
    FaHydraulicConfig cfg;
    fluidamp_hydraulic_config_default(&cfg);
    cfg.law.supervisor.x_p_min = -0.1;            /* stroke limits as a supervised range */
    cfg.law.supervisor.x_p_max = 0.1;
    cfg.law.supervisor.max_rate_x_p = 2.0;        /* m/s */
    cfg.law.supervisor.deadline_tolerance = 0.25;

    /* Caller-owned: a static block, no allocation anywhere. */
    static FaController ctrl;
    FaOutput o = fluidamp_update(&ctrl, NULL, cfg.law.ts);
    if (o.u != 0.0 || !(o.status & FLUIDAMP_STATUS_NOT_INITIALISED)) {
        fprintf(stderr, "uninitialised block did not get the safe command\n");
        return 1;
    }

    /* Rejected configuration names its field. */
    FaParamError err;
    FaHydraulicConfig bad = cfg;
    bad.cylinder.beta = -1.0;
    if (fluidamp_hydraulic_init(&ctrl, &bad, &(FaSensed){0, 0, 0, NAN, NAN, NAN}, &err) != FLUIDAMP_ERR_PARAM ||
        strcmp(err.field, "cylinder.beta") != 0) {
        fprintf(stderr, "bad beta not reported\n");
        return 1;
    }
    /* So is a physically absurd one the law would accept but not compute with. */
    bad = cfg;
    bad.law.ts = 5e-324;
    if (fluidamp_hydraulic_init(&ctrl, &bad, &(FaSensed){0, 0, 0, NAN, NAN, NAN}, &err) != FLUIDAMP_ERR_PARAM ||
        strcmp(err.field, "law.ts") != 0) {
        fprintf(stderr, "absurd ts not reported\n");
        return 1;
    }

    /* Plant at rest at mid stroke: operator and actuator share the weight
     * as F_h = m g/(1+rho), F_a = rho F_h; the oil is compressed by F_a/K. */
    double f_h0 = M_P * G / (1.0 + cfg.law.rho), f_a0 = cfg.law.rho * f_h0;
    double x_p = 0.0, v_p = 0.0, x_i = f_a0 / stiffness(&cfg.cylinder, 0.0), u = 0.0;
    double spool = 0.0, spool_v = 0.0; /* spool position [-] and rate [1/s] */
    for (int i = 0; i < 3; i++) x_i = f_a0 / stiffness(&cfg.cylinder, x_i); /* K depends on x_I */
    FaSensed s = {x_p, f_a0, f_h0, NAN, NAN, NAN};
    if (fluidamp_hydraulic_init(&ctrl, &cfg, &s, &err) != FLUIDAMP_OK) {
        fprintf(stderr, "init failed: %s = %g\n", err.field, err.value);
        return 1;
    }

    double max_abs_x = 0.0, max_abs_f = 0.0, err_sq = 0.0, ref_sq = 0.0;
    unsigned faults = 0, updates = 0;
    long n_steps = (long)(1.0 / H + 0.5);
    for (long n = 0; n < n_steps; n++) {
        double t = n * H;
        double f_a = stiffness(&cfg.cylinder, x_i) * (x_i - x_p);
        double x_hand = 0.05 * sin(2.0 * PI * 0.5 * t);
        double v_hand = 0.05 * 2.0 * PI * 0.5 * cos(2.0 * PI * 0.5 * t);
        double f_h = f_h0 + K_ARM * (x_hand - x_p) + B_ARM * (v_hand - v_p);
        if (n % N_CTRL == 0) {
            s = (FaSensed){x_p, f_a, f_h, NAN, NAN, NAN};
            o = fluidamp_update(&ctrl, &s, N_CTRL * H);
            updates++;
            if (!isfinite(o.u) || o.u < -1.0 || o.u > 1.0) {
                fprintf(stderr, "t=%g: command %g out of range\n", t, o.u);
                return 1;
            }
            if (o.status & ~FLUIDAMP_STATUS_SATURATED) faults++;
            u = o.u;
        }
        /* Spool, ideal actuator and mass: semi-implicit Euler (symplectic for the springs). */
        spool_v += H * (W_SPOOL * W_SPOOL * (u - spool) - 2.0 * Z_SPOOL * W_SPOOL * spool_v);
        spool += H * spool_v;
        x_i += H * gamma_q(&cfg.cylinder, spool >= 0.0, f_a) * spool;
        v_p += H * (f_a + f_h - C_VISC * v_p - M_P * G) / M_P;
        x_p += H * v_p;
        if (t > 0.2) {
            double e = f_a - cfg.law.rho * f_h;
            err_sq += e * e;
            ref_sq += cfg.law.rho * f_h * cfg.law.rho * f_h;
        }
        if (fabs(x_p) > max_abs_x) max_abs_x = fabs(x_p);
        if (fabs(f_a) > max_abs_f) max_abs_f = fabs(f_a);
        if (!isfinite(x_p) || !isfinite(x_i)) {
            fprintf(stderr, "t=%g: plant diverged\n", t);
            return 1;
        }
    }
    double ratio = sqrt(err_sq / ref_sq);
    printf("c-example: %u updates, max|x_p| = %.4f m, max|F_a| = %.1f N, rms(F_a - rho F_h)/rms(rho F_h) = %.3f, %u faulted updates\n",
           updates, max_abs_x, max_abs_f, ratio, faults);
    if (faults != 0 || max_abs_x > 0.08 || max_abs_f > 2000.0 || !(ratio < 0.1)) {
        fprintf(stderr, "c-example: not bounded / not tracking\n");
        return 1;
    }

    /* A load cell that goes NaN: safe command in the same update, latched. */
    s.f_a = NAN;
    o = fluidamp_update(&ctrl, &s, cfg.law.ts);
    if (o.u != cfg.law.u_safe || !(o.status & FLUIDAMP_STATUS_FAULT) || !(fluidamp_fault_cause(&ctrl) & FLUIDAMP_STATUS_NONFINITE_INPUT)) {
        fprintf(stderr, "NaN sample did not latch the safe command\n");
        return 1;
    }
    printf("c-example: NaN load cell latched the safe command (cause 0x%x)\n", fluidamp_fault_cause(&ctrl));
    return 0;
}
