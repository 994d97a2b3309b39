/* The authors' point-contact grasp in C (see point_contact.h). Each function names the Python it mirrors
 * (fmu/dualarm_plant/point_contact.py, arm.py); expressions keep the Python's order of operations. */
#include "dualarm_model.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

/* Relative size of a diagonal entry of Hp's R below which Hp is rank deficient (point_contact.RANK_TOLERANCE). */
#define DA_RANK_TOLERANCE (6.0 * 2.220446049250313e-16)

/* arm.t_congruence: T^T X T for a 3x3 X, row by row. */
static void t_congruence(const double x[9], double out[9]) {
    double u10 = x[3] + x[6], u11 = x[4] + x[7], u12 = x[5] + x[8];
    double u00 = x[0] + u10, u01 = x[1] + u11, u02 = x[2] + u12;
    double s01 = u01 + u02, s11 = u11 + u12, s21 = x[7] + x[8];
    out[0] = u00 + s01; out[1] = s01; out[2] = u02;
    out[3] = u10 + s11; out[4] = s11; out[5] = u12;
    out[6] = x[6] + s21; out[7] = s21; out[8] = x[8];
}

/* point_contact._norm_inf: largest absolute row sum of a 3x3 matrix */
static double norm_inf(const double M[9]) {
    double worst = 0.0;
    for (int i = 0; i < 3; i++) {
        double row = fabs(M[3 * i]) + fabs(M[3 * i + 1]) + fabs(M[3 * i + 2]);
        if (row > worst) worst = row;
    }
    return worst;
}

/* point_contact._mat3_vec */
static void mat3_vec(const double M[9], double v0, double v1, double v2, double out[3]) {
    out[0] = M[0] * v0 + M[1] * v1 + M[2] * v2;
    out[1] = M[3] * v0 + M[4] * v1 + M[5] * v2;
    out[2] = M[6] * v0 + M[7] * v1 + M[8] * v2;
}

/* One arm's terms (the loop body of PointContactChain.evaluate). */
static DaStatus arm_terms(const DaChain *chain, int a, const double z[3], const double dz[3], const double *q,
                          double c, double s, DaPcArm *t, char *message, size_t size) {
    const DaArm *k = &chain->arm[a];
    const double x = z[0], y = z[1], dx = dz[0], dy = dz[1], omega = dz[2];
    const double q1 = q[0], q2 = q[1], q3 = q[2];
    double phi2 = q1 + q2;
    double phi3 = phi2 + q3;
    double c1 = cos(q1), s1 = sin(q1), c2 = cos(phi2), s2 = sin(phi2), c3 = cos(phi3), s3 = sin(phi3);
    double cos_q2 = cos(q2), sin_q2 = sin(q2);
    double x_t = k->base_x + k->l1 * c1 + k->l2 * c2 + k->l3 * c3;
    double y_t = k->base_y + k->l1 * s1 + k->l2 * s2 + k->l3 * s3;
    /* arm.jacobian_matrix, first two rows */
    double x3 = -k->l3 * s3, y3 = k->l3 * c3;
    double x2 = x3 - k->l2 * s2, y2 = y3 + k->l2 * c2;
    const double J[6] = {x2 - k->l1 * s1, x2, x3, y2 + k->l1 * c1, y2, y3};
    double Y = (x - x_t) * s - (y - y_t) * ((a == 1 && chain->y2_printed) ? s : c);
    double jb0 = c * J[0] + s * J[3], jb1 = c * J[1] + s * J[4], jb2 = c * J[2] + s * J[5];
    double nb = jb0 * jb0 + jb1 * jb1 + jb2 * jb2;
    if (!(nb > 0.0)) {
        snprintf(message, size, "arm %d's Jacobian has no component along the contact normal at z = [%.17g, "
                 "%.17g, %.17g]", a + 1, z[0], z[1], z[2]);
        return DA_SINGULAR;
    }
    double B0 = jb0 / nb, B1 = jb1 / nb, B2 = jb2 / nb;
    double v = c * dx + s * dy - Y * omega;
    double d1 = B0 * v, d2 = B1 * v, d3 = B2 * v;
    double dphi1 = d1, dphi2 = d1 + d2;
    double dphi3 = dphi2 + d3;
    double w1 = k->l1 * dphi1, w2 = k->l2 * dphi2, w3 = k->l3 * dphi3;
    double ex3 = -w3 * c3;
    double ex2 = ex3 - w2 * c2;
    double ex1 = ex2 - w1 * c1;
    double ey3 = -w3 * s3;
    double ey2 = ey3 - w2 * s2;
    double ey1 = ey2 - w1 * s1;
    double g0 = omega * (c * J[3] - s * J[0]) + (c * ex1 + s * ey1);
    double g1 = omega * (c * J[4] - s * J[1]) + (c * ex2 + s * ey2);
    double g2 = omega * (c * J[5] - s * J[2]) + (c * ex3 + s * ey3);
    double beta = g0 * B0 + g1 * B1 + g2 * B2;
    double vx = J[0] * d1 + J[1] * d2 + J[2] * d3;
    double vy = J[3] * d1 + J[4] * d2 + J[5] * d3;
    double half = a == 0 ? chain->half_length : -chain->half_length;
    double dY = (s * dx - c * dy + half * omega) - (s * vx - c * vy);
    /* arm.dynamics_phi_arm, mass_matrix, coriolis_matrix, gravity_torques */
    double m12 = k->c12 * cos_q2, m13 = k->c13 * (c1 * c3 + s1 * s3), m23 = k->c23 * (c2 * c3 + s2 * s3);
    double k12 = -k->c12 * sin_q2, k13 = k->c13 * (s1 * c3 - c1 * s3), k23 = k->c23 * (s2 * c3 - c2 * s3);
    double G1 = k->g1 * c1, G2 = k->g2 * c2, G3 = k->g3 * c3;
    const double Mphi[9] = {k->c11, m12, m13, m12, k->c22, m23, m13, m23, k->c33};
    const double Cphi[9] = {0.0, k12 * dphi2, k13 * dphi3, -k12 * dphi1, 0.0, k23 * dphi3,
                            -k13 * dphi1, -k23 * dphi2, 0.0};
    t->c1 = c1; t->s1 = s1; t->c2 = c2; t->s2 = s2; t->c3 = c3; t->s3 = s3; t->sin_q2 = sin_q2;
    memcpy(t->J, J, sizeof t->J);
    t->Y = Y;
    t->JB[0] = jb0; t->JB[1] = jb1; t->JB[2] = jb2;
    t->B[0] = B0; t->B[1] = B1; t->B[2] = B2;
    t->v = v;
    t->dq[0] = d1; t->dq[1] = d2; t->dq[2] = d3;
    t->beta = beta;
    t->dY = dY;
    t->JT[0] = s * J[0] - c * J[3]; t->JT[1] = s * J[1] - c * J[4]; t->JT[2] = s * J[2] - c * J[5];
    t_congruence(Mphi, t->H);
    t_congruence(Cphi, t->C);
    t->G[0] = G1 + G2 + G3; t->G[1] = G2 + G3; t->G[2] = G3;
    mat3_vec(t->H, B0, B1, B2, t->HB);
    return DA_OK;
}

/* point_contact.PointContactChain.evaluate */
DaStatus da_pc_evaluate(const DaChain *chain, const double z[3], const double dz[3], const double q[6],
                        DaPcState *out, char *message, size_t size) {
    const double theta = z[2], dx = dz[0], dy = dz[1], omega = dz[2];
    const double c = cos(theta), s = sin(theta);
    const double L2 = chain->half_length;
    DaStatus status;
    for (int a = 0; a < 2; a++)
        if ((status = arm_terms(chain, a, z, dz, q + 3 * a, c, s, &out->arm[a], message, size)) != DA_OK) return status;
    const DaPcArm *t1 = &out->arm[0], *t2 = &out->arm[1];
    const double E[12] = {c, s, -c, s,
                          s, -c, -s, -c,
                          -t1->Y, L2, t2->Y, chain->sigma * L2};
    double EEt[9], W[9], col[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            double acc = 0.0;
            for (int m = 0; m < 4; m++) acc += E[4 * i + m] * E[4 * j + m];
            EEt[3 * i + j] = acc;
        }
    const double EEt_upper[6] = {EEt[0], EEt[1], EEt[2], EEt[4], EEt[5], EEt[8]};
    for (int j = 0; j < 3; j++) {
        status = da_solve_spd3(EEt_upper, (double)(j == 0), (double)(j == 1), (double)(j == 2), col,
                               "point-contact E E^T", message, size);
        if (status != DA_OK) return status;
        W[j] = col[0]; W[3 + j] = col[1]; W[6 + j] = col[2];
    }
    double condition = norm_inf(EEt) * norm_inf(W);
    if (!(condition * DA_RANK_TOLERANCE < 1.0)) {
        snprintf(message, size, "point-contact E E^T singular (condition number %.3g) at z = [%.17g, %.17g, %.17g]",
                 condition, z[0], z[1], z[2]);
        return DA_SINGULAR;
    }
    for (int r = 0; r < 4; r++)
        for (int j = 0; j < 3; j++)
            out->Ep[3 * r + j] = E[r] * W[j] + E[4 + r] * W[3 + j] + E[8 + r] * W[6 + j];
    const double *Ep = out->Ep;
    for (int j = 0; j < 3; j++)
        for (int k = 0; k < 3; k++) {
            out->P[3 * j + k] = t1->JB[j] * Ep[k] + t1->JT[j] * Ep[3 + k];
            out->P[9 + 3 * j + k] = -t2->JB[j] * Ep[6 + k] + t2->JT[j] * Ep[9 + k];
        }
    const double M0[3] = {chain->m_o, chain->m_o, chain->I_o};
    double da0 = omega * (c * dy - s * dx);
    for (int a = 0; a < 2; a++) {
        const DaPcArm *t = &out->arm[a];
        const double av[3] = {c, s, -t->Y};
        double Cq[3];
        mat3_vec(t->C, t->dq[0], t->dq[1], t->dq[2], Cq);
        double u = da0 - t->beta * t->v;
        for (int j = 0; j < 3; j++) {
            int row = 3 * a + j;
            for (int k = 0; k < 3; k++) out->Hp[3 * row + k] = t->HB[j] * av[k] + out->P[3 * row + k] * M0[k];
            out->b[row] = Cq[j] + t->HB[j] * u + t->G[j] + out->P[3 * row + 1] * chain->weight;
        }
    }
    memcpy(out->E, E, sizeof out->E);
    for (int i = 0; i < 3; i++) { out->z[i] = z[i]; out->dz[i] = dz[i]; }
    for (int i = 0; i < 6; i++) out->q[i] = q[i];
    return DA_OK;
}

/* point_contact.least_squares: argmin |Hp x - r| by Householder QR. */
static DaStatus least_squares(const double Hp[18], const double r_in[6], double x[3], char *message, size_t size) {
    double a[6][3], r[6], diag[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < 6; i++) {
        for (int j = 0; j < 3; j++) a[i][j] = Hp[3 * i + j];
        r[i] = r_in[i];
    }
    for (int k = 0; k < 3; k++) {
        double norm2 = 0.0;
        for (int i = k; i < 6; i++) norm2 += a[i][k] * a[i][k];
        double norm = sqrt(norm2);
        double alpha = a[k][k] >= 0.0 ? -norm : norm;
        diag[k] = alpha;
        if (alpha == 0.0 || !(fabs(alpha) > DA_RANK_TOLERANCE * fabs(diag[0]))) {
            snprintf(message, size, "point-contact Hp rank deficient (|R[%d,%d]| = %.17g)", k, k, fabs(alpha));
            return DA_SINGULAR;
        }
        a[k][k] -= alpha;
        double vv = norm2 - alpha * a[k][k] - alpha * alpha;
        vv = vv + vv;
        for (int j = k + 1; j < 3; j++) {
            double dot = 0.0;
            for (int i = k; i < 6; i++) dot += a[i][k] * a[i][j];
            double f = (dot + dot) / vv;
            for (int i = k; i < 6; i++) a[i][j] -= f * a[i][k];
        }
        double dot = 0.0;
        for (int i = k; i < 6; i++) dot += a[i][k] * r[i];
        double f = (dot + dot) / vv;
        for (int i = k; i < 6; i++) r[i] -= f * a[i][k];
    }
    x[2] = r[2] / diag[2];
    x[1] = (r[1] - a[1][2] * x[2]) / diag[1];
    x[0] = (r[0] - a[0][1] * x[1] - a[0][2] * x[2]) / diag[0];
    return DA_OK;
}

/* point_contact.PointContactChain.zddot */
DaStatus da_pc_zddot(const DaPcState *state, const double tau_net[6], double zddot[3], char *message, size_t size) {
    double r[6];
    for (int i = 0; i < 6; i++) r[i] = tau_net[i] - state->b[i];
    return least_squares(state->Hp, r, zddot, message, size);
}

/* point_contact.PointContactChain.joint_rates_floats */
void da_pc_joint_rates(const DaPcState *state, const double y[3], double out[6]) {
    const double c = cos(state->z[2]), s = sin(state->z[2]);
    for (int a = 0; a < 2; a++) {
        const DaPcArm *t = &state->arm[a];
        double v = c * y[0] + s * y[1] - t->Y * y[2];
        for (int j = 0; j < 3; j++) out[3 * a + j] = t->B[j] * v;
    }
}

/* point_contact.PointContactChain.reference_torques */
void da_pc_reference_torques(const DaPcState *state, const double dz_r[3], const double ddz_r[3], double out[6]) {
    const double c = cos(state->z[2]), s = sin(state->z[2]), omega = state->dz[2];
    for (int a = 0; a < 2; a++) {
        const DaPcArm *t = &state->arm[a];
        double ar = c * dz_r[0] + s * dz_r[1] - t->Y * dz_r[2];
        double aa = c * ddz_r[0] + s * ddz_r[1] - t->Y * ddz_r[2];
        double da = omega * (c * dz_r[1] - s * dz_r[0]) - t->dY * dz_r[2];
        double u = aa + da - t->beta * ar;
        double CB[3];
        mat3_vec(t->C, t->B[0], t->B[1], t->B[2], CB);
        for (int j = 0; j < 3; j++) out[3 * a + j] = t->HB[j] * u + CB[j] * ar + t->G[j];
    }
}

/* point_contact.PointContactChain.contact_torques: BT E^+ F_z */
void da_pc_contact_torques(const DaPcState *state, const double F_z[3], double out[6]) {
    const double *P = state->P;
    for (int i = 0; i < 6; i++) out[i] = P[3 * i] * F_z[0] + P[3 * i + 1] * F_z[1] + P[3 * i + 2] * F_z[2];
}

/* point_contact.PointContactChain.wrench_floats */
void da_pc_wrenches(const DaChain *chain, const DaPcState *state, const double zddot[3], double F[6]) {
    const double Fz[3] = {chain->m_o * zddot[0], chain->m_o * zddot[1] + chain->weight, chain->I_o * zddot[2]};
    const double *Ep = state->Ep;
    double f[4];
    for (int r = 0; r < 4; r++) f[r] = Ep[3 * r] * Fz[0] + Ep[3 * r + 1] * Fz[1] + Ep[3 * r + 2] * Fz[2];
    const double c = cos(state->z[2]), s = sin(state->z[2]);
    F[0] = f[0] * c + f[1] * s; F[1] = f[0] * s - f[1] * c; F[2] = 0.0;
    F[3] = -f[2] * c + f[3] * s; F[4] = -f[2] * s - f[3] * c; F[5] = 0.0;
}

/* point_contact.PointContactChain.condition, with arm.jacobian_inverse_phi_arm */
double da_pc_condition(const DaChain *chain, const DaPcState *state) {
    double worst = 0.0;
    for (int a = 0; a < 2; a++) {
        const DaArm *k = &chain->arm[a];
        const DaPcArm *t = &state->arm[a];
        if (t->sin_q2 == 0.0) return INFINITY;
        double d1 = 1.0 / (k->l1 * t->sin_q2);
        double d2 = -1.0 / (k->l2 * t->sin_q2);
        double j00 = t->c2 * d1, j01 = t->s2 * d1, j10 = t->c1 * d2, j11 = t->s1 * d2;
        double product = da_condition_product(k, t->c1, t->s1, t->c2, t->s2, t->c3, t->s3, j00, j01,
                                              k->l3 * (j00 * t->s3 - j01 * t->c3), j10, j11,
                                              k->l3 * (j10 * t->s3 - j11 * t->c3));
        if (product > worst) worst = product;
    }
    return sqrt(worst);
}

/* point_contact.PointContactChain.derivative */
static DaStatus derivative(const DaPcState *state, const double tau_net[6], double xdot[12], char *message,
                           size_t size) {
    for (int i = 0; i < 3; i++) xdot[i] = state->dz[i];
    DaStatus status = da_pc_zddot(state, tau_net, xdot + 3, message, size);
    for (int a = 0; a < 2; a++)
        for (int j = 0; j < 3; j++) xdot[6 + 3 * a + j] = state->arm[a].dq[j];
    return status;
}

/* derivative at x (evaluated into *work) */
static DaStatus derivative_at(const DaChain *chain, const double x[12], const double tau_net[6], DaPcState *work,
                              double xdot[12], char *message, size_t size) {
    DaStatus status = da_pc_evaluate(chain, x, x + 3, x + 6, work, message, size);
    return status == DA_OK ? derivative(work, tau_net, xdot, message, size) : status;
}

/* plant.Plant._advance_contact with integrator.rk4_state_step */
DaStatus da_pc_advance(const DaChain *chain, const double tau_net[6], double x_io[12], DaPcState *state, double dt,
                       long n, char *message, size_t size) {
    double x[12], k1[12], k2[12], k3[12], k4[12], stage[12];
    DaPcState current = *state, work;
    DaStatus status;
    const double hh = 0.5 * dt, h6 = dt / 6.0;
    memcpy(x, x_io, sizeof x);
    for (long step = 0; step < n; step++) {
        if ((status = derivative(&current, tau_net, k1, message, size)) != DA_OK) return status;
        for (int i = 0; i < 12; i++) stage[i] = x[i] + hh * k1[i];
        if ((status = derivative_at(chain, stage, tau_net, &work, k2, message, size)) != DA_OK) return status;
        for (int i = 0; i < 12; i++) stage[i] = x[i] + hh * k2[i];
        if ((status = derivative_at(chain, stage, tau_net, &work, k3, message, size)) != DA_OK) return status;
        for (int i = 0; i < 12; i++) stage[i] = x[i] + dt * k3[i];
        if ((status = derivative_at(chain, stage, tau_net, &work, k4, message, size)) != DA_OK) return status;
        int finite = 1;
        for (int i = 0; i < 12; i++) {
            x[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            finite = finite && isfinite(x[i]);
        }
        if (!finite) {
            snprintf(message, size, "the state became non-finite");
            return DA_NONFINITE;
        }
        if ((status = da_pc_evaluate(chain, x, x + 3, x + 6, &current, message, size)) != DA_OK) return status;
    }
    memcpy(x_io, x, sizeof x);
    *state = current;
    return DA_OK;
}
