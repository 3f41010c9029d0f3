/*
 * The guidance law shared by GuidanceC (FMI 2.0) and GuidanceC3 (FMI 3.0); see guidance_law.h.
 *
 *   initial phase (1):  theta_T = theta_tab(V_i), throttle = throttle_tab(V_i)
 *   terminal phase (3, latched once h >= h_star):
 *                       theta_T = theta_tab(V_i) + K1 (h - h_tab(V_i)) + K2 (h' - hp_tab(V_i)),
 *                       h' = h_dot / vdot_tab(V_i) (slope_from_model, the default: the V_dot the table was
 *                       flown with, which does not depend on the last command) or h_dot / V_i_dot (the
 *                       paper: measured, a one-step loop through K2); 0 if the divisor is <= 1e-6;
 *                       throttle = 1
 *   theta_T clamped to [theta_min, theta_max], then moved from the last command by at most
 *   theta_rate_max (t - t_last) (0 = unbounded, the paper; the first command after a reset is free);
 *   cutoff (4, latched once V_i >= v_final): throttle = 0, cutoff = true, theta_T held.
 * The tables are linear in V_i over knots table_x_0 < ... < table_x_{n-1} (n = table_n), held
 * constant outside.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "guidance_law.h"

static void gc_say(gc_report report, void *context, int is_error, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    if (report == NULL) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    report(context, is_error, text);
}

void gc_defaults(gc_state *s) {
    int k;
    memset(s, 0, sizeof *s);
    memcpy(s->r, GC_REAL_START, sizeof s->r);
    memcpy(s->i, GC_INTEGER_START, sizeof s->i);
    for (k = 0; k < GC_NB; k++) s->b[k] = GC_BOOLEAN_START[k] ? 1 : 0;
    s->mode = 0;
}

void gc_reset_latches(gc_state *s) {
    s->terminal = 0;
    s->commanded = 0;
    s->command_time = 0.0;
    s->b[GC_B_cutoff] = 0;
    s->i[GC_I_phase] = 1;
    s->r[GC_R_delta_theta] = 0.0;
}

int gc_check_parameters(const gc_state *s, gc_report report, void *context) {
    int n = s->i[GC_I_table_n], k;
    if (n < 2 || n > GC_N) {
        gc_say(report, context, 1, "table_n = %d must be in [2, %d]", n, GC_N);
        return 1;
    }
    for (k = 1; k < n; k++) {
        double a = s->r[GC_R_table_x + k - 1], b = s->r[GC_R_table_x + k];
        if (!(b > a)) {
            gc_say(report, context, 1,
                   "table_x_%d = %.17g must be greater than table_x_%d = %.17g (V_i knots strictly increasing)", k, b,
                   k - 1, a);
            return 1;
        }
    }
    for (k = 0; k < n; k++) {
        double thr = s->r[GC_R_table_throttle + k];
        if (!(thr >= 0.0 && thr <= 1.0)) {
            gc_say(report, context, 1, "table_throttle_%d = %.17g is outside [0, 1]", k, thr);
            return 1;
        }
    }
    if (!(s->r[GC_R_theta_max] > s->r[GC_R_theta_min])) {
        gc_say(report, context, 1, "theta_max = %.17g must exceed theta_min = %.17g", s->r[GC_R_theta_max],
               s->r[GC_R_theta_min]);
        return 1;
    }
    if (!(s->r[GC_R_v_final] > 0.0)) {
        gc_say(report, context, 1, "v_final = %.17g must be positive", s->r[GC_R_v_final]);
        return 1;
    }
    return 0;
}

/* linear interpolation of the five tables at v (held constant outside the knots) */
static void gc_lookup(const gc_state *s, double v, double *theta, double *throttle, double *h, double *hp,
                      double *vdot) {
    const double *x = s->r + GC_R_table_x;
    int n = s->i[GC_I_table_n], lo = 0, hi = n - 1;
    double w;
    if (v <= x[0]) {
        hi = 0;
        w = 0.0;
    } else if (v >= x[n - 1]) {
        lo = hi = n - 1;
        w = 0.0;
    } else {
        while (hi - lo > 1) { /* x[lo] <= v < x[hi] */
            int mid = (lo + hi) / 2;
            if (x[mid] <= v) lo = mid; else hi = mid;
        }
        w = (v - x[lo]) / (x[hi] - x[lo]);
    }
/* a + w (b - a): exactly a between two equal knots (a theta held at a gimbal limit stays bit-exact there) */
#define LERP(base) (s->r[(base) + lo] + w * (s->r[(base) + hi] - s->r[(base) + lo]))
    *theta = LERP(GC_R_table_theta);
    *throttle = LERP(GC_R_table_throttle);
    *h = LERP(GC_R_table_h);
    *hp = LERP(GC_R_table_hp);
    *vdot = LERP(GC_R_table_vdot);
#undef LERP
}

/* h' = h_dot / V_dot, 0 where the vehicle barely accelerates */
static double gc_slope(double h_dot, double v_dot) { return v_dot > 1e-6 ? h_dot / v_dot : 0.0; }

void gc_law(gc_state *s, gc_report report, void *context) {
    double *r = s->r;
    double v = r[GC_R_V_i], h = r[GC_R_h];
    double theta, throttle, h_tab, hp_tab, vdot_tab, hp, dtheta = 0.0;
    if (s->b[GC_B_cutoff]) return; /* latched: hold everything */
    if (v >= r[GC_R_v_final]) {
        s->b[GC_B_cutoff] = 1;
        s->i[GC_I_phase] = 4;
        r[GC_R_throttle] = 0.0;
        gc_say(report, context, 0, "cutoff at t = %.3f s: V_i = %.3f m/s >= v_final = %.3f m/s, h = %.1f m", s->time,
               v, r[GC_R_v_final], h);
        return;
    }
    gc_lookup(s, v, &theta, &throttle, &h_tab, &hp_tab, &vdot_tab);
    hp = gc_slope(r[GC_R_h_dot], s->b[GC_B_slope_from_model] ? vdot_tab : r[GC_R_V_i_dot]);
    if (!s->terminal && h >= r[GC_R_h_star]) {
        s->terminal = 1;
        s->i[GC_I_phase] = 3;
        gc_say(report, context, 0, "terminal phase at t = %.3f s: h = %.1f m >= h_star = %.1f m, V_i = %.3f m/s",
               s->time, h, r[GC_R_h_star], v);
    }
    if (s->terminal) {
        dtheta = r[GC_R_k1] * (h - h_tab) + r[GC_R_k2] * (hp - hp_tab); /* Eq. (26) */
        throttle = 1.0;
    }
    theta += dtheta;
    if (!isfinite(theta)) theta = r[GC_R_theta_T]; /* cannot happen with finite inputs; hold */
    if (theta < r[GC_R_theta_min]) theta = r[GC_R_theta_min];
    if (theta > r[GC_R_theta_max]) theta = r[GC_R_theta_max];
    if (r[GC_R_theta_rate_max] > 0.0 && s->commanded && s->time >= s->command_time) {
        /* a slew the thrust-vector actuator can follow (the rate bound of the Python guidance) */
        double bound = r[GC_R_theta_rate_max] * (s->time - s->command_time), last = r[GC_R_theta_T];
        if (theta > last + bound) theta = last + bound;
        if (theta < last - bound) theta = last - bound;
    }
    if (throttle < 0.0) throttle = 0.0;
    if (throttle > 1.0) throttle = 1.0;
    s->commanded = 1;
    s->command_time = s->time;
    r[GC_R_theta_T] = theta;
    r[GC_R_throttle] = throttle;
    r[GC_R_h_des] = h_tab;
    r[GC_R_hp_des] = hp_tab;
    r[GC_R_hp] = hp;
    r[GC_R_delta_theta] = dtheta;
}
