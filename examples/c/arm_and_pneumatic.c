/*
 * The pneumatic rig's controller and the 2-DOF arm's through the C ABI,
 * from C. Pneumatic: the default configuration (the rig of Figs. 7-8), a
 * named refusal, a second of samples of the tool at rest (the pressures
 * that carry it, F_a from them by eq. 11) with the operator's force
 * varying by 5 N (no plant), then a NaN pressure
 * that must latch the safe command. Arm: the shipped arm's
 * default configuration, a named refusal, a few seconds of samples of a
 * slow handle motion at the start configuration (no plant: the closed loop
 * on the arm is the simulator's, whose law this is bit for bit, as the
 * crate's tests check), then a NaN load-cell sample that must latch the
 * safe commands until a re-enable, a pitch angle beyond the joint's range
 * that the supervisor's range check must catch, and an uninitialised
 * block that must get the safe commands too. Exit status 0 on success. Build: see `make c-example`.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fluidamp.h"

#define PI 3.14159265358979323846

/* A slow handle motion around the start configuration (65 deg, 0.6 m). */
static FaArmSensed sample(double t) {
    FaArmSensed s = {{1.1345 + 0.05 * sin(2.0 * PI * 0.3 * t), 0.6 + 0.04 * sin(2.0 * PI * 0.5 * t)},
                     {2400.0, 40.0},
                     {10.0 * cos(2.0 * PI * 0.3 * t), 30.0},
                     {NAN, NAN}, /* no pressure transducers: p1, p2, supply */
                     {NAN, NAN},
                     {NAN, NAN}};
    return s;
}

/* The pneumatic rig held at rest: F_h + F_a = m g shared 1 : rho. */
static int pneumatic(void) {
    FaPneumaticConfig cfg;
    fluidamp_pneumatic_config_default(&cfg);
    const FaPneumaticCylinderConfig *c = &cfg.cylinder;
    double f_h = 4.3 * 9.81 / (1.0 + cfg.law.rho), f_a = cfg.law.rho * f_h, p2 = 5.0e5;
    double p1 = (f_a + p2 * c->a2 + c->p_atm * (c->a1 - c->a2)) / c->a1;
    FaSensed s = {-0.03, f_a, f_h, p1, p2, NAN};
    static FaController ctrl;
    FaParamError err;
    FaPneumaticConfig bad = cfg;
    bad.cylinder.valve_b = 1.5;
    if (fluidamp_pneumatic_init(&ctrl, &bad, &s, &err) != FLUIDAMP_ERR_PARAM || strcmp(err.field, "cylinder.valve_b") != 0) {
        fprintf(stderr, "bad cylinder.valve_b not reported (got %s)\n", err.field);
        return 1;
    }
    if (fluidamp_pneumatic_init(&ctrl, &cfg, &s, &err) != FLUIDAMP_OK) {
        fprintf(stderr, "pneumatic init failed: %s = %g\n", err.field, err.value);
        return 1;
    }
    double max_u = 0.0;
    for (int k = 0; k < 1000; k++) {
        s.f_h = f_h + 5.0 * sin(2.0 * PI * k * cfg.law.ts); /* the operator pushes a little */
        FaOutput o = fluidamp_update(&ctrl, &s, cfg.law.ts);
        if (!isfinite(o.u) || fabs(o.u) > 1.0 || (o.status & FLUIDAMP_STATUS_FAULT)) {
            fprintf(stderr, "pneumatic update %d: u %g, status %#x\n", k, o.u, o.status);
            return 1;
        }
        if (fabs(o.u) > max_u) max_u = fabs(o.u);
    }
    s.p1 = NAN;
    FaOutput o = fluidamp_update(&ctrl, &s, cfg.law.ts);
    if (o.u != cfg.law.u_safe || !(o.status & FLUIDAMP_STATUS_FAULT) || !(fluidamp_fault_cause(&ctrl) & FLUIDAMP_STATUS_NONFINITE_INPUT)) {
        fprintf(stderr, "NaN pressure did not latch the safe command\n");
        return 1;
    }
    printf("pneumatic c-example: 1000 updates, max|u| = %.4f, NaN pressure latched\n", max_u);
    return max_u > 0.0 ? 0 : 1;
}

int main(void) {
    if (fluidamp_abi_version() != FLUIDAMP_ABI_VERSION) {
        fprintf(stderr, "header ABI %d, library ABI %u\n", FLUIDAMP_ABI_VERSION, fluidamp_abi_version());
        return 1;
    }
    if (pneumatic() != 0) return 1;
    FaArmConfig cfg;
    fluidamp_arm_config_default(&cfg);
    static FaArmController ctrl; /* caller-owned, no allocation */

    FaArmOutput o = fluidamp_arm_update(&ctrl, NULL, cfg.ts);
    if (o.u[0] != 0.0 || o.u[1] != 0.0 || !(o.status & FLUIDAMP_STATUS_NOT_INITIALISED)) {
        fprintf(stderr, "uninitialised block did not get the safe commands\n");
        return 1;
    }
    FaParamError err;
    FaArmConfig bad = cfg;
    bad.reach.k_f = -1.0;
    FaArmSensed s = sample(0.0);
    if (fluidamp_arm_init(&ctrl, &bad, &s, &err) != FLUIDAMP_ERR_PARAM || strcmp(err.field, "reach.k_f") != 0) {
        fprintf(stderr, "bad reach.k_f not reported (got %s)\n", err.field);
        return 1;
    }
    if (fluidamp_arm_init(&ctrl, &cfg, &s, &err) != FLUIDAMP_OK) {
        fprintf(stderr, "init failed: %s = %g\n", err.field, err.value);
        return 1;
    }
    double max_u = 0.0;
    int n = (int)(3.0 / cfg.ts);
    for (int k = 1; k <= n; k++) {
        s = sample(k * cfg.ts);
        o = fluidamp_arm_update(&ctrl, &s, cfg.ts);
        for (int i = 0; i < 2; i++) {
            if (!isfinite(o.u[i]) || fabs(o.u[i]) > 1.0) {
                fprintf(stderr, "update %d: command %g\n", k, o.u[i]);
                return 1;
            }
            if (fabs(o.u[i]) > max_u) max_u = fabs(o.u[i]);
        }
        if (o.status & FLUIDAMP_STATUS_FAULT) {
            fprintf(stderr, "update %d: fault %#x\n", k, o.status);
            return 1;
        }
    }
    FaArmSensed nan_sample = s;
    nan_sample.f_a[1] = NAN;
    o = fluidamp_arm_update(&ctrl, &nan_sample, cfg.ts);
    FaArmOutput held = fluidamp_arm_update(&ctrl, &s, cfg.ts);
    uint32_t v = 0;
    int refused = fluidamp_arm_reenable(&ctrl, &nan_sample, &v);
    int ok = fluidamp_arm_reenable(&ctrl, &s, &v);
    FaArmOutput again = fluidamp_arm_update(&ctrl, &s, cfg.ts);
    if (!(o.status & FLUIDAMP_STATUS_FAULT) || !(o.status & FLUIDAMP_STATUS_NONFINITE_INPUT) || o.u[0] != cfg.pitch.u_safe ||
        !(held.status & FLUIDAMP_STATUS_FAULT) || refused != FLUIDAMP_ERR_REFUSED || ok != FLUIDAMP_OK ||
        (again.status & FLUIDAMP_STATUS_FAULT) || fluidamp_arm_fault_cause(&ctrl) != 0) {
        fprintf(stderr, "NaN sample: status %#x, held %#x, re-enable %d then %d, after %#x\n", o.status, held.status, refused, ok,
                again.status);
        return 1;
    }
    /* The default supervisor checks each joint's range: 95 deg is beyond the pitch joint's 90. */
    FaArmSensed beyond = s;
    beyond.q[0] = 95.0 * PI / 180.0;
    o = fluidamp_arm_update(&ctrl, &beyond, cfg.ts);
    if (!(o.status & FLUIDAMP_STATUS_OUT_OF_RANGE) || !(o.status & FLUIDAMP_STATUS_FAULT) || o.u[1] != cfg.reach.u_safe) {
        fprintf(stderr, "pitch beyond its range: status %#x\n", o.status);
        return 1;
    }
    printf("arm c-example: %d updates, max|u| = %.3f, NaN latched and re-enabled, joint range checked; block %zu bytes\n", n, max_u, sizeof ctrl);
    return max_u > 0.0 ? 0 : 1;
}
