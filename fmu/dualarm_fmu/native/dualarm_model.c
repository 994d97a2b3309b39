/* The plant's equations in C (see dualarm_model.h). Each function names the Python function it mirrors;
 * expressions keep the Python's order of operations, so that results agree to round-off. */
#include "dualarm_model.h"

#include <math.h>
#include <stdio.h>

/* ------------------------------------------------------------------------------------------- checks */

const char *da_parameter_rule(int index, double v) {
    if (!isfinite(v)) return "a finite number";
    if ((index >= DA_P_LINK_LENGTHS && index < DA_P_LINK_COM) || index == DA_P_OBJECT_MASS ||
        index == DA_P_OBJECT_INERTIA || index == DA_P_INTEGRATOR_STEP) {
        if (!(v > 0.0)) return "a positive number";
    } else if ((index >= DA_P_LINK_COM && index < DA_P_BASES) ||
               (index >= DA_P_OBJECT_SIZE && index <= DA_P_GRAVITY)) {
        if (!(v >= 0.0)) return "a number >= 0";
    } else if (index >= DA_P_ELBOWS && index < DA_P_GRASP_POINTS) {
        if (v != 1.0 && v != -1.0) return "+1 or -1";
    } else if (index == DA_P_MAX_CONDITION) {
        if (!(v > 1.0)) return "a number > 1";
    } else if (index == DA_P_GRASP) {
        if (v != 0.0 && v != 1.0) return "0 (rigid) or 1 (point_contact)";
    } else if (index == DA_P_POINT_CONTACT_E) {
        if (v != -1.0 && v != 1.0) return "-1 (corrected) or 1 (printed)";
    } else if (index == DA_P_POINT_CONTACT_Y2) {
        if (v != 0.0 && v != 1.0) return "0 (corrected) or 1 (printed)";
    }
    return NULL;
}

DaStatus da_check_parameters(const double p[DA_N_PARAMETERS], char *message, size_t size) {
    for (int i = 0; i < DA_N_PARAMETERS; i++) {
        const char *expected = da_parameter_rule(i, p[i]);
        if (expected) {
            snprintf(message, size, "parameter %d (in dualarm_plant.flat.PARAMETERS order): expected %s, got %.17g",
                     i, expected, p[i]);
            return DA_BAD_ARGUMENT;
        }
    }
    return DA_OK;
}

/* ------------------------------------------------------------------------------------------- arms */

/* arm.ArmConstants */
static void arm_init(DaArm *k, const double p[DA_N_PARAMETERS], int a) {
    const double *l = p + DA_P_LINK_LENGTHS + 3 * a, *m = p + DA_P_LINK_MASSES + 3 * a;
    const double *lc = p + DA_P_LINK_COM + 3 * a, *inertia = p + DA_P_LINK_INERTIAS + 3 * a;
    const double outboard[3] = {m[1] + m[2], m[2], 0.0};
    double c[3][3] = {{0.0}}, grav[3];
    for (int j = 0; j < 3; j++) {
        c[j][j] = m[j] * (lc[j] * lc[j]) + inertia[j] + (l[j] * l[j]) * outboard[j];
        for (int i = j + 1; i < 3; i++) c[j][i] = l[j] * (m[i] * lc[i] + l[i] * outboard[i]);
        grav[j] = p[DA_P_GRAVITY] * (m[j] * lc[j] + l[j] * outboard[j]);
    }
    k->l1 = l[0]; k->l2 = l[1]; k->l3 = l[2];
    k->base_x = p[DA_P_BASES + 2 * a]; k->base_y = p[DA_P_BASES + 2 * a + 1];
    k->elbow = p[DA_P_ELBOWS + a];
    k->c11 = c[0][0]; k->c12 = c[0][1]; k->c13 = c[0][2];
    k->c22 = c[1][1]; k->c23 = c[1][2]; k->c33 = c[2][2];
    k->g1 = grav[0]; k->g2 = grav[1]; k->g3 = grav[2];
    k->two_l1l2 = 2.0 * l[0] * l[1];
    k->l1sq_plus_l2sq = l[0] * l[0] + l[1] * l[1];
    k->r_x = p[DA_P_GRASP_POINTS + 2 * a]; k->r_y = p[DA_P_GRASP_POINTS + 2 * a + 1];
    k->alpha = p[DA_P_HAND_ANGLES + a];
    k->c_alpha = cos(k->alpha); k->s_alpha = sin(k->alpha);
}

void da_chain_init(DaChain *chain, const double p[DA_N_PARAMETERS]) {
    arm_init(&chain->arm[0], p, 0);
    arm_init(&chain->arm[1], p, 1);
    chain->m_o = p[DA_P_OBJECT_MASS];
    chain->I_o = p[DA_P_OBJECT_INERTIA];
    chain->weight = p[DA_P_OBJECT_MASS] * p[DA_P_GRAVITY];
    chain->grasp = p[DA_P_GRASP] == 1.0 ? DA_GRASP_POINT_CONTACT : DA_GRASP_RIGID;
    chain->sigma = p[DA_P_POINT_CONTACT_E];
    chain->half_length = 0.5 * p[DA_P_OBJECT_SIZE];
    chain->y2_printed = p[DA_P_POINT_CONTACT_Y2] == 1.0;
}

/* arm.inverse_kinematics_arm; fills c1..s2, cos_q2, sin_q2, q1, q2 of t. Returns 0 if out of reach. */
static int inverse_kinematics(const DaArm *k, double x_E, double y_E, double c3, double s3, DaArmTerms *t,
                              double *wrist_distance) {
    double wx = x_E - k->l3 * c3 - k->base_x;
    double wy = y_E - k->l3 * s3 - k->base_y;
    double w2 = wx * wx + wy * wy;
    double cos_q2 = (w2 - k->l1sq_plus_l2sq) / k->two_l1l2;
    *wrist_distance = sqrt(w2);
    if (!(-1.0 <= cos_q2 && cos_q2 <= 1.0)) return 0;
    double sin_q2 = k->elbow * sqrt(1.0 - cos_q2 * cos_q2);
    double k1 = k->l1 + k->l2 * cos_q2;
    double k2 = k->l2 * sin_q2;
    t->c1 = (wx * k1 + wy * k2) / w2;
    t->s1 = (wy * k1 - wx * k2) / w2;
    t->c2 = t->c1 * cos_q2 - t->s1 * sin_q2;
    t->s2 = t->s1 * cos_q2 + t->c1 * sin_q2;
    t->cos_q2 = cos_q2;
    t->sin_q2 = sin_q2;
    t->q1 = atan2(wy, wx) - atan2(k2, k1);
    t->q2 = k->elbow * acos(cos_q2);
    return 1;
}

/* closed_chain._adot_phi_arm: (Aphi_dot y)_1, _2 for Aphi y = [v1, v2, y_theta]. */
static void adot_phi(const DaArm *k, const DaArmTerms *t, double omega, double v1, double v2, double y_theta,
                     double *d1, double *d2) {
    double w3 = omega * y_theta;
    double u_x = k->l1 * t->dphi1 * v1 * t->c1 + k->l2 * t->dphi2 * v2 * t->c2 + w3 * (k->l3 * t->c3 - t->lever_x);
    double u_y = k->l1 * t->dphi1 * v1 * t->s1 + k->l2 * t->dphi2 * v2 * t->s2 + w3 * (k->l3 * t->s3 - t->lever_y);
    *d1 = t->j00 * u_x + t->j01 * u_y;
    *d2 = t->j10 * u_x + t->j11 * u_y;
}

/* closed_chain._phi_torques: Mphi a + Cphi r + Gphi at the actual rates (dphi1, dphi2, omega). */
static void phi_torques(const DaArm *k, const DaArmTerms *t, double a1, double a2, double a3, double r1, double r2,
                        double r3, double omega, double out[3]) {
    out[0] = k->c11 * a1 + t->m12 * a2 + t->m13 * a3 + t->k12 * t->dphi2 * r2 + t->k13 * omega * r3 + t->G1;
    out[1] = t->m12 * a1 + k->c22 * a2 + t->m23 * a3 - t->k12 * t->dphi1 * r1 + t->k23 * omega * r3 + t->G2;
    out[2] = t->m13 * a1 + t->m23 * a2 + k->c33 * a3 - t->k13 * t->dphi1 * r1 - t->k23 * t->dphi2 * r2 + t->G3;
}

/* ------------------------------------------------------------------------------------------- chain */

/* closed_chain.ClosedChain.evaluate */
DaStatus da_chain_evaluate(const DaChain *chain, const double z[3], const double dz[3], DaChainState *out,
                           char *message, size_t size) {
    const double x = z[0], y = z[1], theta = z[2], dx = dz[0], dy = dz[1], omega = dz[2];
    const double c = cos(theta), s = sin(theta);
    double m00 = chain->m_o, m11 = chain->m_o, m22 = chain->I_o, m01 = 0.0, m02 = 0.0, m12 = 0.0;
    double Ab0 = 0.0, Ab1 = chain->weight, Ab2 = 0.0;
    for (int a = 0; a < 2; a++) {
        const DaArm *k = &chain->arm[a];
        DaArmTerms *t = &out->arm[a];
        double lx = c * k->r_x - s * k->r_y, ly = s * k->r_x + c * k->r_y;
        double c3 = c * k->c_alpha - s * k->s_alpha, s3 = s * k->c_alpha + c * k->s_alpha;
        double wrist;
        if (!inverse_kinematics(k, x + lx, y + ly, c3, s3, t, &wrist)) {
            snprintf(message, size, "arm %d: hand pose [%.17g, %.17g, %.17g] out of reach (wrist at distance "
                     "%.4g m from the base) at z = [%.17g, %.17g, %.17g]",
                     a + 1, x + lx, y + ly, theta + k->alpha, wrist, x, y, theta);
            return DA_UNREACHABLE;
        }
        if (t->sin_q2 == 0.0) {
            snprintf(message, size, "arm %d elbow fully stretched or folded at z = [%.17g, %.17g, %.17g]",
                     a + 1, x, y, theta);
            return DA_SINGULAR;
        }
        t->c3 = c3; t->s3 = s3;
        t->lever_x = lx; t->lever_y = ly;
        t->q3 = theta + k->alpha - t->q1 - t->q2;
        /* arm.jacobian_inverse_phi_arm */
        double d1 = 1.0 / (k->l1 * t->sin_q2), d2 = -1.0 / (k->l2 * t->sin_q2);
        double j00 = t->c2 * d1, j01 = t->s2 * d1, j10 = t->c1 * d2, j11 = t->s1 * d2;
        double j02 = k->l3 * (j00 * s3 - j01 * c3), j12 = k->l3 * (j10 * s3 - j11 * c3);
        t->j00 = j00; t->j01 = j01; t->j02 = j02; t->j10 = j10; t->j11 = j11; t->j12 = j12;
        /* Aphi = Jphi^-1 W_i, W_i's third column is [-(R r)_y, (R r)_x, 1]. */
        double a02 = j02 - ly * j00 + lx * j01, a12 = j12 - ly * j10 + lx * j11;
        t->a02 = a02; t->a12 = a12;
        t->dphi1 = j00 * dx + j01 * dy + a02 * omega;
        t->dphi2 = j10 * dx + j11 * dy + a12 * omega;
        adot_phi(k, t, omega, t->dphi1, t->dphi2, omega, &t->ddphi1, &t->ddphi2);
        /* arm.dynamics_phi_arm */
        t->m12 = k->c12 * t->cos_q2;
        t->m13 = k->c13 * (t->c1 * c3 + t->s1 * s3);
        t->m23 = k->c23 * (t->c2 * c3 + t->s2 * s3);
        t->k12 = -k->c12 * t->sin_q2;
        t->k13 = k->c13 * (t->s1 * c3 - t->c1 * s3);
        t->k23 = k->c23 * (t->s2 * c3 - t->c2 * s3);
        t->G1 = k->g1 * t->c1; t->G2 = k->g2 * t->c2; t->G3 = k->g3 * c3;
        /* bphi = Mphi Aphi_dot zdot + Cphi phidot + Gphi (Aphi_dot zdot's third entry is 0) */
        double b[3];
        phi_torques(k, t, t->ddphi1, t->ddphi2, 0.0, t->dphi1, t->dphi2, omega, omega, b);
        t->b1 = b[0]; t->b2 = b[1]; t->b3 = b[2];
        /* X = Mphi Aphi (rows 1-2 and X22), then M += Aphi^T X. */
        double X00 = k->c11 * j00 + t->m12 * j10, X01 = k->c11 * j01 + t->m12 * j11;
        double X02 = k->c11 * a02 + t->m12 * a12 + t->m13;
        double X10 = t->m12 * j00 + k->c22 * j10, X11 = t->m12 * j01 + k->c22 * j11;
        double X12 = t->m12 * a02 + k->c22 * a12 + t->m23;
        double X22 = t->m13 * a02 + t->m23 * a12 + k->c33;
        m00 += j00 * X00 + j10 * X10;
        m01 += j00 * X01 + j10 * X11;
        m02 += j00 * X02 + j10 * X12;
        m11 += j01 * X01 + j11 * X11;
        m12 += j01 * X02 + j11 * X12;
        m22 += a02 * X02 + a12 * X12 + X22;
        Ab0 += j00 * b[0] + j10 * b[1];
        Ab1 += j01 * b[0] + j11 * b[1];
        Ab2 += a02 * b[0] + a12 * b[1] + b[2];
    }
    for (int i = 0; i < 3; i++) { out->z[i] = z[i]; out->dz[i] = dz[i]; }
    out->M[0] = m00; out->M[1] = m01; out->M[2] = m02; out->M[3] = m11; out->M[4] = m12; out->M[5] = m22;
    out->Ab[0] = Ab0; out->Ab[1] = Ab1; out->Ab[2] = Ab2;
    return DA_OK;
}

/* closed_chain._solve_spd3: M x = r by closed-form Cholesky, M given by its upper triangle. */
DaStatus da_solve_spd3(const double M[6], double r0, double r1, double r2, double x[3], const char *what,
                       char *message, size_t size) {
    const double m00 = M[0], m01 = M[1], m02 = M[2], m11 = M[3], m12 = M[4], m22 = M[5];
    if (!(m00 > 0.0)) {
        snprintf(message, size, "%s not positive definite (M00 = %.17g)", what, m00);
        return DA_SINGULAR;
    }
    double l00 = sqrt(m00);
    double l10 = m01 / l00, l20 = m02 / l00;
    double d1 = m11 - l10 * l10;
    if (!(d1 > 0.0)) {
        snprintf(message, size, "%s not positive definite (pivot 2 = %.17g)", what, d1);
        return DA_SINGULAR;
    }
    double l11 = sqrt(d1);
    double l21 = (m12 - l20 * l10) / l11;
    double d2 = m22 - l20 * l20 - l21 * l21;
    if (!(d2 > 0.0)) {
        snprintf(message, size, "%s not positive definite (pivot 3 = %.17g)", what, d2);
        return DA_SINGULAR;
    }
    double l22 = sqrt(d2);
    double y0 = r0 / l00;
    double y1 = (r1 - l10 * y0) / l11;
    double y2 = (r2 - l20 * y0 - l21 * y1) / l22;
    x[2] = y2 / l22;
    x[1] = (y1 - l21 * x[2]) / l11;
    x[0] = (y0 - l10 * x[1] - l20 * x[2]) / l00;
    return DA_OK;
}

/* closed_chain.ClosedChain.zddot: M zddot = sum_i Aphi_i^T T^-T tau_i - (A^T b + g_z) */
DaStatus da_chain_zddot(const DaChainState *state, const double tau_net[6], double zddot[3], char *message,
                        size_t size) {
    double r0 = -state->Ab[0], r1 = -state->Ab[1], r2 = -state->Ab[2];
    for (int a = 0; a < 2; a++) {
        const DaArmTerms *t = &state->arm[a];
        double t1 = tau_net[3 * a], t2 = tau_net[3 * a + 1], t3 = tau_net[3 * a + 2];
        double f1 = t1 - t2, f2 = t2 - t3;
        r0 += t->j00 * f1 + t->j10 * f2;
        r1 += t->j01 * f1 + t->j11 * f2;
        r2 += t->a02 * f1 + t->a12 * f2 + t3;
    }
    return da_solve_spd3(state->M, r0, r1, r2, zddot, "closed-chain mass matrix", message, size);
}

/* closed_chain.ClosedChain.wrench_floats: F_i = Jphi_i^-T (T^-T tau_i - bphi_i - Mphi_i Aphi_i zddot) */
void da_chain_wrenches(const DaChain *chain, const DaChainState *state, const double zddot[3],
                       const double tau_net[6], double F[6]) {
    const double zx = zddot[0], zy = zddot[1], zt = zddot[2];
    for (int a = 0; a < 2; a++) {
        const DaArm *k = &chain->arm[a];
        const DaArmTerms *t = &state->arm[a];
        double t1 = tau_net[3 * a], t2 = tau_net[3 * a + 1], t3 = tau_net[3 * a + 2];
        double p1 = t->j00 * zx + t->j01 * zy + t->a02 * zt;   /* Aphi zddot */
        double p2 = t->j10 * zx + t->j11 * zy + t->a12 * zt;
        double f1 = t1 - t2 - t->b1 - (k->c11 * p1 + t->m12 * p2 + t->m13 * zt);
        double f2 = t2 - t3 - t->b2 - (t->m12 * p1 + k->c22 * p2 + t->m23 * zt);
        double f3 = t3 - t->b3 - (t->m13 * p1 + t->m23 * p2 + k->c33 * zt);
        F[3 * a] = t->j00 * f1 + t->j10 * f2;
        F[3 * a + 1] = t->j01 * f1 + t->j11 * f2;
        F[3 * a + 2] = t->j02 * f1 + t->j12 * f2 + f3;
    }
}

/* closed_chain.condition_product, with arm.jacobian_matrix and arm.jacobian_inverse_matrix */
double da_condition_product(const DaArm *k, double c1, double s1, double c2, double s2, double c3, double s3,
                            double j00, double j01, double j02, double j10, double j11, double j12) {
    double x3 = -k->l3 * s3, y3 = k->l3 * c3;
    double x2 = x3 - k->l2 * s2, y2 = y3 + k->l2 * c2;
    double J0 = x2 - k->l1 * s1, J3 = y2 + k->l1 * c1;
    double i3 = j10 - j00, i4 = j11 - j01, i5 = j12 - j02;
    double i6 = -j10, i7 = -j11, i8 = 1.0 - j12;
    return (J0 * J0 + x2 * x2 + x3 * x3 + J3 * J3 + y2 * y2 + y3 * y3 + 3.0) *
           (j00 * j00 + j01 * j01 + j02 * j02 + i3 * i3 + i4 * i4 + i5 * i5 + i6 * i6 + i7 * i7 + i8 * i8);
}

/* closed_chain.ClosedChain.condition */
double da_chain_condition(const DaChain *chain, const DaChainState *state) {
    double worst = 0.0;
    for (int a = 0; a < 2; a++) {
        const DaArmTerms *t = &state->arm[a];
        double product = da_condition_product(&chain->arm[a], t->c1, t->s1, t->c2, t->s2, t->c3, t->s3, t->j00,
                                              t->j01, t->j02, t->j10, t->j11, t->j12);
        if (product > worst) worst = product;
    }
    return sqrt(worst);
}

/* closed_chain.ClosedChain.joint_rates: A y = T^-1 (Aphi y) per arm */
void da_chain_joint_rates(const DaChainState *state, const double y[3], double out[6]) {
    for (int a = 0; a < 2; a++) {
        const DaArmTerms *t = &state->arm[a];
        double p1 = t->j00 * y[0] + t->j01 * y[1] + t->a02 * y[2];
        double p2 = t->j10 * y[0] + t->j11 * y[1] + t->a12 * y[2];
        out[3 * a] = p1;
        out[3 * a + 1] = p2 - p1;
        out[3 * a + 2] = y[2] - p2;
    }
}

/* closed_chain.ClosedChain.reference_torques: f = T^T (Mphi phiddot_r + Cphi phidot_r + Gphi) */
void da_chain_reference_torques(const DaChain *chain, const DaChainState *state, const double dz_r[3],
                                const double ddz_r[3], double out[6]) {
    const double omega = state->dz[2];
    for (int a = 0; a < 2; a++) {
        const DaArm *k = &chain->arm[a];
        const DaArmTerms *t = &state->arm[a];
        double r1 = t->j00 * dz_r[0] + t->j01 * dz_r[1] + t->a02 * dz_r[2];     /* phidot_r */
        double r2 = t->j10 * dz_r[0] + t->j11 * dz_r[1] + t->a12 * dz_r[2];
        double d1, d2, f[3];
        adot_phi(k, t, omega, r1, r2, dz_r[2], &d1, &d2);
        double u1 = t->j00 * ddz_r[0] + t->j01 * ddz_r[1] + t->a02 * ddz_r[2];
        double u2 = t->j10 * ddz_r[0] + t->j11 * ddz_r[1] + t->a12 * ddz_r[2];
        phi_torques(k, t, u1 + d1, u2 + d2, ddz_r[2], r1, r2, dz_r[2], omega, f);
        out[3 * a] = f[0] + f[1] + f[2];
        out[3 * a + 1] = f[1] + f[2];
        out[3 * a + 2] = f[2];
    }
}

/* closed_chain.ClosedChain.contact_torques: J_B^T E^+ F_z */
void da_chain_contact_torques(const DaChain *chain, const DaChainState *state, const double F_z[3], double out[6]) {
    const DaArmTerms *t1 = &state->arm[0], *t2 = &state->arm[1];
    double m22 = 2.0 + t1->lever_x * t1->lever_x + t1->lever_y * t1->lever_y + t2->lever_x * t2->lever_x +
                 t2->lever_y * t2->lever_y;
    const double M[6] = {2.0, 0.0, -(t1->lever_y + t2->lever_y), 2.0, t1->lever_x + t2->lever_x, m22};
    double yv[3];
    char unused[1];
    da_solve_spd3(M, F_z[0], F_z[1], F_z[2], yv, "E E^T", unused, 0);   /* E E^T is positive definite */
    for (int a = 0; a < 2; a++) {
        const DaArm *k = &chain->arm[a];
        const DaArmTerms *t = &state->arm[a];
        double fx = yv[0] - t->lever_y * yv[2], fy = yv[1] + t->lever_x * yv[2];
        double u2 = k->l2 * (t->c2 * fy - t->s2 * fx);
        double u3 = k->l3 * (t->c3 * fy - t->s3 * fx) + yv[2];
        double u23 = u2 + u3;
        out[3 * a] = k->l1 * (t->c1 * fy - t->s1 * fx) + u23;
        out[3 * a + 1] = u23;
        out[3 * a + 2] = u3;
    }
}

/* ------------------------------------------------------------------------------------------- plant */

int da_plant_state_size(const DaPlant *plant) { return plant->chain.grasp == DA_GRASP_POINT_CONTACT ? 12 : 6; }

DaStatus da_plant_init(DaPlant *plant, const double p[DA_N_PARAMETERS], char *message, size_t size) {
    DaStatus status = da_check_parameters(p, message, size);
    if (status != DA_OK) return status;
    da_chain_init(&plant->chain, p);
    double x[DA_MAX_STATES];
    for (int i = 0; i < 3; i++) {
        x[i] = plant->z0[i] = p[DA_P_Z0 + i];
        x[3 + i] = plant->dz0[i] = p[DA_P_DZ0 + i];
    }
    for (int i = 0; i < 6; i++) x[6 + i] = plant->q0[i] = p[DA_P_Q0 + i];
    plant->max_step = p[DA_P_INTEGRATOR_STEP];
    plant->max_condition = p[DA_P_MAX_CONDITION];
    const double zero[6] = {0.0};
    return da_plant_set(plant, 0.0, x, zero, zero, message, size);
}

/* plant.Plant._commit with the model's state already evaluated at x (state: a DaChainState for the rigid
 * grasp, a DaPcState for the point contact). */
static DaStatus commit(DaPlant *plant, double t, const double x[], const double tau[6], const double tau_d[6],
                       const void *state, char *message, size_t size) {
    const int contact = plant->chain.grasp == DA_GRASP_POINT_CONTACT;
    double condition = contact ? da_pc_condition(&plant->chain, state) : da_chain_condition(&plant->chain, state);
    if (!(condition <= plant->max_condition)) {
        snprintf(message, size, "arm Jacobian condition number %.3g exceeds %.3g at t = %.6g s, "
                 "z = [%.17g, %.17g, %.17g]", condition, plant->max_condition, t, x[0], x[1], x[2]);
        return DA_SINGULAR;
    }
    plant->t = t;
    for (int i = 0; i < 3; i++) { plant->z[i] = x[i]; plant->dz[i] = x[3 + i]; }
    for (int i = 0; i < 6; i++) { plant->tau[i] = tau[i]; plant->tau_d[i] = tau_d[i]; }
    if (contact) {
        for (int i = 0; i < 6; i++) plant->q[i] = x[6 + i];
        plant->pc = *(const DaPcState *)state;
    } else {
        plant->state = *(const DaChainState *)state;
    }
    plant->condition = condition;
    return DA_OK;
}

DaStatus da_plant_set(DaPlant *plant, double t, const double x[], const double tau[6], const double tau_d[6],
                      char *message, size_t size) {
    DaStatus status;
    if (plant->chain.grasp == DA_GRASP_POINT_CONTACT) {
        DaPcState state;
        status = da_pc_evaluate(&plant->chain, x, x + 3, x + 6, &state, message, size);
        return status == DA_OK ? commit(plant, t, x, tau, tau_d, &state, message, size) : status;
    }
    DaChainState state;
    status = da_chain_evaluate(&plant->chain, x, x + 3, &state, message, size);
    return status == DA_OK ? commit(plant, t, x, tau, tau_d, &state, message, size) : status;
}

/* integrator.rk4_step for zddot = a(z, v): new (z, v) into zn, vn; the state evaluated at the stages. */
static DaStatus rk4_step(const DaChain *chain, const double tau_net[6], const double z[3], const double v[3],
                         double h, const double a1[3], double zn[3], double vn[3], DaChainState *work,
                         char *message, size_t size) {
    double hh = 0.5 * h, zs[3], s[3], q[3], u[3], r[3], w[3], tt[3];
    DaStatus status;
    for (int i = 0; i < 3; i++) { s[i] = v[i] + hh * a1[i]; zs[i] = z[i] + hh * v[i]; }           /* v_2 */
    if ((status = da_chain_evaluate(chain, zs, s, work, message, size)) != DA_OK) return status;
    if ((status = da_chain_zddot(work, tau_net, q, message, size)) != DA_OK) return status;
    for (int i = 0; i < 3; i++) { u[i] = v[i] + hh * q[i]; zs[i] = z[i] + hh * s[i]; }           /* v_3 */
    if ((status = da_chain_evaluate(chain, zs, u, work, message, size)) != DA_OK) return status;
    if ((status = da_chain_zddot(work, tau_net, r, message, size)) != DA_OK) return status;
    for (int i = 0; i < 3; i++) { w[i] = v[i] + h * r[i]; zs[i] = z[i] + h * u[i]; }             /* v_4 */
    if ((status = da_chain_evaluate(chain, zs, w, work, message, size)) != DA_OK) return status;
    if ((status = da_chain_zddot(work, tau_net, tt, message, size)) != DA_OK) return status;
    double h6 = h / 6.0;
    for (int i = 0; i < 3; i++) {
        zn[i] = z[i] + h6 * (v[i] + 2.0 * (s[i] + u[i]) + w[i]);
        vn[i] = v[i] + h6 * (a1[i] + 2.0 * (q[i] + r[i]) + tt[i]);
    }
    return DA_OK;
}

/* plant.Plant._advance_rigid: n RK4 steps of dt of x = [z, dz]; *state is x's evaluation on entry and exit. */
static DaStatus advance_rigid(const DaChain *chain, const double net[6], double x[6], DaChainState *state,
                              double dt, long n, char *message, size_t size) {
    double z[3], dz[3], zn[3], dzn[3], a1[3];
    DaChainState work;
    DaStatus status = DA_OK;
    for (int i = 0; i < 3; i++) { z[i] = x[i]; dz[i] = x[3 + i]; }
    for (long k = 0; k < n && status == DA_OK; k++) {
        status = da_chain_zddot(state, net, a1, message, size);
        if (status == DA_OK) status = rk4_step(chain, net, z, dz, dt, a1, zn, dzn, &work, message, size);
        if (status != DA_OK) break;
        for (int i = 0; i < 3; i++) {
            z[i] = zn[i]; dz[i] = dzn[i];
            if (!isfinite(z[i]) || !isfinite(dz[i])) status = DA_NONFINITE;
        }
        if (status != DA_OK) {
            snprintf(message, size, "the state became non-finite");
            break;
        }
        status = da_chain_evaluate(chain, z, dz, state, message, size);
    }
    for (int i = 0; i < 3; i++) { x[i] = z[i]; x[3 + i] = dz[i]; }
    return status;
}

DaStatus da_plant_step(DaPlant *plant, const double tau[6], const double tau_d[6], double h, char *message,
                       size_t size) {
    if (!(h > 0.0 && isfinite(h))) {
        snprintf(message, size, "step size must be a positive finite number of seconds, got %.17g", h);
        return DA_BAD_ARGUMENT;
    }
    double net[6];
    int finite = 1;
    for (int i = 0; i < 6; i++) { net[i] = tau[i] - tau_d[i]; finite = finite && isfinite(net[i]); }
    if (!finite) {
        snprintf(message, size, "non-finite input at t = %.6g s: tau = [%g, %g, %g, %g, %g, %g], "
                 "tau_d = [%g, %g, %g, %g, %g, %g]", plant->t, tau[0], tau[1], tau[2], tau[3], tau[4], tau[5],
                 tau_d[0], tau_d[1], tau_d[2], tau_d[3], tau_d[4], tau_d[5]);
        return DA_NONFINITE;
    }
    double ratio = ceil(h / plant->max_step - 1e-9);
    if (!(ratio <= DA_MAX_SUBSTEPS)) {
        snprintf(message, size, "step h = %.17g s needs more than %g substeps of %.17g s", h, DA_MAX_SUBSTEPS,
                 plant->max_step);
        return DA_BAD_ARGUMENT;
    }
    long n = ratio < 1.0 ? 1 : (long)ratio;
    double dt = h / (double)n;
    double x[DA_MAX_STATES];
    double t;
    double unused_tau[6], unused_tau_d[6];
    da_plant_state(plant, &t, x, unused_tau, unused_tau_d);
    DaStatus status;
    if (plant->chain.grasp == DA_GRASP_POINT_CONTACT) {
        DaPcState state = plant->pc;
        status = da_pc_advance(&plant->chain, net, x, &state, dt, n, message, size);
        if (status == DA_OK) status = commit(plant, plant->t + h, x, tau, tau_d, &state, message, size);
    } else {
        DaChainState state = plant->state;
        status = advance_rigid(&plant->chain, net, x, &state, dt, n, message, size);
        if (status == DA_OK) status = commit(plant, plant->t + h, x, tau, tau_d, &state, message, size);
    }
    if (status != DA_OK) {
        size_t used = 0;
        while (used < size && message[used]) used++;
        if (used + 1 < size)
            snprintf(message + used, size - used, " (in the step from t = %.6g s to %.6g s)", plant->t, plant->t + h);
    }
    return status;
}

void da_plant_state(const DaPlant *plant, double *t, double x[DA_MAX_STATES], double tau[6], double tau_d[6]) {
    *t = plant->t;
    for (int i = 0; i < 3; i++) { x[i] = plant->z[i]; x[3 + i] = plant->dz[i]; }
    for (int i = 0; i < 6; i++) x[6 + i] = plant->chain.grasp == DA_GRASP_POINT_CONTACT ? plant->q[i] : 0.0;
    for (int i = 0; i < 6; i++) { tau[i] = plant->tau[i]; tau_d[i] = plant->tau_d[i]; }
}

/* plant.Plant.output_floats */
DaStatus da_plant_outputs(const DaPlant *plant, double out[DA_N_OUTPUTS], char *message, size_t size) {
    const DaChainState *state = &plant->state;
    const int contact = plant->chain.grasp == DA_GRASP_POINT_CONTACT;
    double net[6], ddz[3];
    for (int i = 0; i < 6; i++) net[i] = plant->tau[i] - plant->tau_d[i];
    DaStatus status = contact ? da_pc_zddot(&plant->pc, net, ddz, message, size)
                              : da_chain_zddot(state, net, ddz, message, size);
    if (status != DA_OK) return status;
    const double omega = plant->dz[2];
    for (int i = 0; i < 3; i++) { out[i] = plant->z[i]; out[3 + i] = plant->dz[i]; out[6 + i] = ddz[i]; }
    if (contact) {
        for (int i = 0; i < 6; i++) { out[9 + i] = plant->q[i]; out[15 + i] = plant->pc.arm[i / 3].dq[i % 3]; }
        da_pc_wrenches(&plant->chain, &plant->pc, ddz, out + 21);
    } else {
        for (int a = 0; a < 2; a++) {
            const DaArmTerms *t = &state->arm[a];
            out[9 + 3 * a] = t->q1;
            out[10 + 3 * a] = t->q2;
            out[11 + 3 * a] = t->q3;
            out[15 + 3 * a] = t->dphi1;                 /* qdot = T^-1 phidot */
            out[16 + 3 * a] = t->dphi2 - t->dphi1;
            out[17 + 3 * a] = omega - t->dphi2;
        }
        da_chain_wrenches(&plant->chain, state, ddz, net, out + 21);
    }
    out[27] = plant->chain.m_o * ddz[0];
    out[28] = plant->chain.m_o * ddz[1] + plant->chain.weight;
    out[29] = plant->chain.I_o * ddz[2];
    out[30] = plant->condition;
    return DA_OK;
}

size_t da_chain_size(void) { return sizeof(DaChain); }
size_t da_chain_state_size(void) { return sizeof(DaChainState); }
size_t da_pc_state_size(void) { return sizeof(DaPcState); }
size_t da_plant_size(void) { return sizeof(DaPlant); }
