/*
 * line_model.c - the model file of GallopingLineNative: one galloping iced span.
 *
 * The physics is the package's kernel compiled ahead of time (galloping_kernel.h, entry
 * points gl_*): the set-up (catenary, Galerkin matrices, quadrature, the step-size table)
 * is gl_assemble, a communication step gl_step, the outputs gl_outputs. This file only
 * moves values between the FMU's variables and the kernel's vectors, checks the
 * parameter ranges that depend on other parameters (as galloping.parameters.validate
 * does: e_r < sqrt(I/m), x_probe <= l, the shallow-cable bound on H, the initial values)
 * and words the messages as the pythonfmu FMU does.
 *
 * model_table.h (generated from the variable table) gives the value references VR_<name>,
 * the build's NATIVE_N_MODES and the constants of galloping.parameters.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "native_model.h"
#include "model_table.h"
#include "galloping_kernel.h"

#define N NATIVE_N_MODES
#define NS (6 * N)

struct NativeModel {
    int64_t nq;
    double *M;       /* the packed model buffer (kernel.layout) */
    double *work;    /* gl_step's scratch */
    double s[NS];    /* the state: q_v, q_w, q_theta [m, m, rad], then their rates */
    double trial[NS];
};

static const char *STATUS_TEXT[] = {"ok", "the state is no longer finite",
                                    "the state left the model's range",
                                    "an input is not finite or out of its range"};

static void shown(char *buffer, double v) { native_format_double(buffer, 64, v); }

/* the ranges that depend on other parameters (galloping.parameters.validate and
 * galloping_fmi.line's initial values); 0 when all hold, else the message */
static int check_dependent(const double *values, char *error, char *warning) {
    char a[64], b[64];
    double l = values[VR_l], m = values[VR_m], g = values[VR_g], H = values[VR_H];
    double e_max = sqrt(values[VR_I] / m);
    double limit_q = GL_LIMIT_DISPLACEMENT_FRACTION * l, slope2, h_needed, bound;
    int i;
    if (!(values[VR_e_r] >= 0.0 && values[VR_e_r] < e_max)) {
        shown(a, values[VR_e_r]);
        snprintf(error, NATIVE_MESSAGE_SIZE, "e_r = %s: must be in [0, %.6g) m = [0, sqrt(I/m)) so "
                 "that the mass matrix stays positive definite (eccentricity of the iced section)",
                 a, e_max);
        return 1;
    }
    if (!(values[VR_x_probe] >= 0.0 && values[VR_x_probe] <= l)) {
        shown(a, values[VR_x_probe]);
        shown(b, l);
        snprintf(error, NATIVE_MESSAGE_SIZE, "x_probe = %s: must be in [0, l] = [0, %s] m (probe "
                 "position along the span)", a, b);
        return 1;
    }
    slope2 = sinh(m * g * l / (2.0 * H));
    slope2 = slope2 * slope2;
    if (!(slope2 <= SHALLOW_CABLE_SLOPE2_WARN)) {
        int reject = !(slope2 <= SHALLOW_CABLE_SLOPE2_MAX);
        bound = reject ? SHALLOW_CABLE_SLOPE2_MAX : SHALLOW_CABLE_SLOPE2_WARN;
        h_needed = m * g * l / (2.0 * asinh(sqrt(bound)));
        shown(a, H);
        if (reject) {
            snprintf(error, NATIVE_MESSAGE_SIZE, "H = %s: must be >= %.6g N so that y0_x^2 <= %g: "
                     "the catenary's end slope squared y0_x^2 = sinh(m g l/(2H))^2 = %.3g with "
                     "m = %g kg/m, g = %g m/s^2, l = %g m; the shallow-cable model "
                     "(docs/MODEL.md s.2) needs y0_x^2 << 1 (horizontal static tension [N])",
                     a, h_needed, SHALLOW_CABLE_SLOPE2_MAX, slope2, m, g, l);
            return 1;
        }
        snprintf(warning, NATIVE_MESSAGE_SIZE, "GallopingLineNative: H = %s N: the catenary's end "
                 "slope squared y0_x^2 = sinh(m g l/(2H))^2 = %.3g with m = %g kg/m, g = %g m/s^2, "
                 "l = %g m; the shallow-cable model (docs/MODEL.md s.2) needs y0_x^2 << 1; above "
                 "%g (H < %.6g N) its sag terms lose accuracy", a, slope2, m, g, l,
                 SHALLOW_CABLE_SLOPE2_WARN, h_needed);
    }
    for (i = 0; i < 3 * N; i++) {
        double limit = i < 2 * N ? limit_q : GL_LIMIT_THETA, v = values[VR_q_v1_start + i];
        const char *name = NATIVE_VARIABLES[VR_q_v1_start + i].name;
        if (!isfinite(v) || fabs(v) > limit) {
            shown(a, v);
            if (!isfinite(v))
                snprintf(error, NATIVE_MESSAGE_SIZE, "%s = %s: must be finite (initial value of "
                         "%.*s [%s])", name, a, (int)(strlen(name) - 6), name, i < 2 * N ? "m" : "rad");
            else
                snprintf(error, NATIVE_MESSAGE_SIZE, "%s = %s: must be in [%g, %g] (initial value of "
                         "%.*s [%s])", name, a, -limit, limit, (int)(strlen(name) - 6), name,
                         i < 2 * N ? "m" : "rad");
            return 1;
        }
    }
    return 0;
}

NativeModel *native_model_create(double *values, const unsigned char *was_set, char *error,
                                 char *warning) {
    double R[GL_R_N_SCALARS + 3 * N + 12];
    double *jac, *work;
    NativeModel *model;
    int64_t size;
    int d, k;
    if (!was_set[VR_R_c]) values[VR_R_c] = 0.5 * values[VR_D];   /* R_c follows D */
    if (check_dependent(values, error, warning)) return NULL;
    R[GL_R_H] = values[VR_H];
    R[GL_R_L] = values[VR_l];
    R[GL_R_M] = values[VR_m];
    R[GL_R_E] = values[VR_E];
    R[GL_R_A] = values[VR_A];
    R[GL_R_GJ] = values[VR_GJ];
    R[GL_R_I] = values[VR_I];
    R[GL_R_THETA0] = values[VR_theta0];
    R[GL_R_RHO] = values[VR_rho_a];
    R[GL_R_G] = values[VR_g];
    R[GL_R_D] = values[VR_D];
    R[GL_R_RC] = values[VR_R_c];
    R[GL_R_ER] = values[VR_e_r];
    R[GL_R_X_PROBE] = values[VR_x_probe];
    R[GL_R_MAX_STEP] = values[VR_max_internal_step];
    for (d = 0; d < 3; d++)   /* xi_v1.., xi_w1.., xi_theta1..: NATIVE_N_DAMPING each */
        for (k = 0; k < N; k++)
            R[GL_R_N_SCALARS + d * N + k] = values[VR_xi_v1 + d * NATIVE_N_DAMPING + k];
    for (k = 0; k < 12; k++) R[GL_R_N_SCALARS + 3 * N + k] = values[VR_r_y0 + k];
    model = (NativeModel *)calloc(1, sizeof(NativeModel));
    if (model == NULL) { snprintf(error, NATIVE_MESSAGE_SIZE, "out of memory"); return NULL; }
    model->nq = (int64_t)values[VR_n_quad];
    size = gl_packed_size(N, model->nq);
    model->M = (double *)calloc((size_t)size, sizeof(double));
    model->work = (double *)calloc((size_t)gl_step_work_size(N), sizeof(double));
    jac = (double *)calloc((size_t)(4 * NS * NS), sizeof(double));
    work = (double *)calloc((size_t)gl_assemble_work_size(N), sizeof(double));
    if (!model->M || !model->work || !jac || !work) {
        free(jac); free(work); native_model_free(model);
        snprintf(error, NATIVE_MESSAGE_SIZE, "out of memory");
        return NULL;
    }
    model->M[GL_M_N] = N;
    model->M[GL_M_NQ] = (double)model->nq;
    gl_assemble(R, model->M, jac, work);
    free(jac);
    free(work);
    for (k = 0; k < NS; k++) model->s[k] = k < 3 * N ? values[VR_q_v1_start + k] : 0.0;
    return model;
}

void native_model_free(NativeModel *model) {
    if (model == NULL) return;
    free(model->M);
    free(model->work);
    free(model);
}

/* the first input out of its range, in words (GallopingModel.input_violation) */
static void input_violation(const double *u, const double *M, char *error) {
    char a[64];
    double limit = M[GL_M_HEADER + GL_P_LIMIT_DISP], lo, hi;
    const char *unit;
    int i;
    for (i = 0; i < GL_N_INPUTS; i++) {
        const char *name = NATIVE_VARIABLES[VR_FIRST_INPUT + i].name;
        if (i == GL_IN_U) { lo = 0.0; hi = GL_INPUT_U_MAX; unit = "m/s (wind toward +z; the ice on the windward side)"; }
        else if (i <= GL_IN_WB) { lo = -limit; hi = limit; unit = "m (|support displacement| <= l/2)"; }
        else if (i <= GL_IN_WB_T) { lo = -GL_INPUT_RATE_MAX; hi = GL_INPUT_RATE_MAX; unit = "m/s"; }
        else { lo = -GL_INPUT_ACCELERATION_MAX; hi = GL_INPUT_ACCELERATION_MAX; unit = "m/s^2"; }
        shown(a, u[i]);
        if (!isfinite(u[i])) {
            snprintf(error, NATIVE_MESSAGE_SIZE, "input %s = %s: must be finite", name, a);
            return;
        }
        if (!(u[i] >= lo && u[i] <= hi)) {
            snprintf(error, NATIVE_MESSAGE_SIZE, "input %s = %s: must be in [%g, %g] %s", name, a, lo, hi, unit);
            return;
        }
    }
    snprintf(error, NATIVE_MESSAGE_SIZE, "an input is out of its range");
}

/* which coordinates failed in a refused step (GallopingModel.divergence_report) */
static void divergence_report(NativeModel *model, const double *u, double dt, int status,
                              char *error) {
    char found[NATIVE_MESSAGE_SIZE] = "", item[160], a[64];
    double limit_q = model->M[GL_M_HEADER + GL_P_LIMIT_DISP];
    int64_t n_sub = gl_substep_count(dt, u[GL_IN_U], model->M), i;
    double h = dt / (double)n_sub;
    int k, named = 0;
    memcpy(model->trial, model->s, sizeof model->trial);
    for (i = 0; i < n_sub; i++)
        if (gl_advance(model->trial, u, h, 1, model->M, model->work)) break;
    for (k = 0; k < NS; k++) {
        const char *name = NATIVE_VARIABLES[VR_FIRST_OUTPUT + k % (3 * N)].name;
        double v = model->trial[k];
        const char *unit = (k % (3 * N)) >= 2 * N ? "rad" : "m";
        item[0] = 0;
        if (!isfinite(v)) {
            shown(a, v);
            snprintf(item, sizeof item, k >= 3 * N ? "d%s/dt = %s %s/s" : "%s = %s %s", name, a, unit);
        } else if (k < 2 * N && fabs(v) > limit_q) {
            snprintf(item, sizeof item, "%s = %.6g m (limit |%s| <= %.6g m)", name, v, name, limit_q);
        } else if (k >= 2 * N && k < 3 * N && fabs(v) > GL_LIMIT_THETA) {
            snprintf(item, sizeof item, "%s = %.6g rad (limit |%s| <= %.6g rad)", name, v, name, GL_LIMIT_THETA);
        }
        if (item[0] && named < 4) {
            if (named) strncat(found, ", ", sizeof found - strlen(found) - 1);
            strncat(found, item, sizeof found - strlen(found) - 1);
            named++;
        } else if (item[0]) {
            named++;
        }
    }
    if (named > 4) {
        snprintf(item, sizeof item, ", and %d more", named - 4);
        strncat(found, item, sizeof found - strlen(found) - 1);
    }
    snprintf(error, NATIVE_MESSAGE_SIZE, "step of %.6g s rejected: %s (after %.6g s of the step: %s; "
             "limits |q_v|, |q_w| <= %.6g m, |q_theta| <= %.6g rad); the state is kept at the last "
             "good point%s", dt, STATUS_TEXT[status], (double)(i < n_sub ? i + 1 : n_sub) * h,
             named ? found : "no coordinate named", limit_q, GL_LIMIT_THETA,
             gl_coupled_cap(u[GL_IN_U], model->M) < GL_MIN_INTERNAL_STEP
                 ? "; the coupled eigenvalues ask for an RK4 step below the 1e-05 s floor "
                   "(aerodynamic coefficients or e_r near sqrt(I/m) too large?)" : "");
}

int native_model_step(NativeModel *model, double *values, double dt, char *error) {
    const double *u = &values[VR_FIRST_INPUT];
    int32_t status = gl_step(model->s, u, dt, model->M, model->work, &values[VR_FIRST_OUTPUT]);
    if (status == GL_STATUS_OK) return 0;
    if (status == GL_STATUS_BAD_INPUT) {
        input_violation(u, model->M, error);
    } else if (status == GL_STATUS_TOO_MANY_SUBSTEPS) {
        double h = gl_internal_step_at(u[GL_IN_U] >= 0.0 ? u[GL_IN_U] : 0.0, model->M);
        char a[64];
        shown(a, dt);
        snprintf(error, NATIVE_MESSAGE_SIZE, "communication step size = %s s: needs more than %d RK4 "
                 "sub-steps of <= %.3g s; use a step of at most %.6g s", a, GL_MAX_SUBSTEPS, h,
                 GL_MAX_SUBSTEPS * h);
    } else {
        divergence_report(model, u, dt, status, error);
    }
    return 1;
}

void native_model_update_outputs(NativeModel *model, double *values) {
    /* inputs out of range (the next step refuses them by name): the outputs stay as they
     * were, finite */
    if (gl_input_ok(&values[VR_FIRST_INPUT], model->M))
        gl_outputs(model->s, &values[VR_FIRST_INPUT], model->M, model->work, &values[VR_FIRST_OUTPUT]);
}

size_t native_model_state_size(const NativeModel *model) { (void)model; return NS; }

void native_model_get_state(const NativeModel *model, double *state) {
    memcpy(state, model->s, sizeof model->s);
}

int native_model_set_state(NativeModel *model, const double *state, char *error) {
    int k;
    for (k = 0; k < NS; k++)
        if (!isfinite(state[k])) {
            snprintf(error, NATIVE_MESSAGE_SIZE, "the model state's entry %d is not finite", k);
            return 1;
        }
    memcpy(model->s, state, sizeof model->s);
    return 0;
}
