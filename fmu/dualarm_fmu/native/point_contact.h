/* The authors' point-contact grasp in C (fmu/dualarm_plant/point_contact.py, whose float code this mirrors
 * operation by operation; the equations are in its docstring).
 *
 * Included by dualarm_model.h after DaStatus, DaArm and DaChain (it uses them): include that header, not
 * this one. The state is [z, dz, q] (12): the joint angles are integrated from qdot = A zdot.
 */
#ifndef DUALARM_POINT_CONTACT_H
#define DUALARM_POINT_CONTACT_H

/* Torque-independent terms of one arm at a point-contact state (point_contact.ContactArm). */
typedef struct {
    double c1, s1, c2, s2, c3, s3, sin_q2;    /* absolute link angles' cosines and sines; sin q2 */
    double J[6];                              /* position Jacobian (2x3), row by row, m/rad */
    double Y;                                 /* tangential offset Y_i, m */
    double JB[3], B[3];                       /* J_i^T n (m) and JB / |JB|^2 (rad/m) */
    double v;                                 /* a_i zdot, m/s */
    double dq[3];                             /* qdot_i = B_i v, rad/s */
    double beta, dY;                          /* JBdot_i B_i (1/s), the controller's Ydot_i (m/s) */
    double JT[3];                             /* J_i^T t, m */
    double H[9], C[9], G[3];                  /* arm dynamics in joint coordinates at (q_i, qdot_i) */
    double HB[3];                             /* H_i B_i */
} DaPcArm;

typedef struct {
    double z[3], dz[3], q[6];
    DaPcArm arm[2];
    double E[12];                             /* grasp matrix (3x4), row by row */
    double Ep[12];                            /* E^+ (4x3) */
    double P[18];                             /* BT E^+ (6x3) */
    double Hp[18];                            /* Hp (6x3) */
    double b[6];                              /* Cp zdot + Gp with Ydot_i dropped (the plant's), N m */
} DaPcState;

/* All torque-independent terms at z, dz and q (point_contact.PointContactChain.evaluate). DA_SINGULAR if
 * an arm's Jacobian has no normal component, E E^T is not positive definite or Hp is rank deficient. */
DA_API DaStatus da_pc_evaluate(const DaChain *chain, const double z[3], const double dz[3], const double q[6],
                               DaPcState *out, char *message, size_t size);

/* The plant's object acceleration: lstsq(Hp, tau_net - b) (PointContactChain.zddot). */
DA_API DaStatus da_pc_zddot(const DaPcState *state, const double tau_net[6], double zddot[3], char *message,
                            size_t size);

/* Products the controllers need (PointContactChain.joint_rates, reference_torques, contact_torques). */
DA_API void da_pc_joint_rates(const DaPcState *state, const double y[3], double out[6]);
DA_API void da_pc_reference_torques(const DaPcState *state, const double dz_r[3], const double ddz_r[3],
                                    double out[6]);
DA_API void da_pc_contact_torques(const DaPcState *state, const double F_z[3], double out[6]);

/* Wrenches of the hands on the object (6), from f_c = E^+ (M_0 zddot + G_0) (PointContactChain.wrench_floats). */
DA_API void da_pc_wrenches(const DaChain *chain, const DaPcState *state, const double zddot[3], double F[6]);

/* Worst Frobenius-norm condition number of the arms' 3x3 Jacobians at q (infinite at sin q2 = 0). */
DA_API double da_pc_condition(const DaChain *chain, const DaPcState *state);

/* n RK4 steps of dt of x = [z, dz, q] (12) with tau_net held (Plant._advance_contact); *state is x's
 * evaluation on entry and on success. On failure x and *state are left as they were. */
DA_API DaStatus da_pc_advance(const DaChain *chain, const double tau_net[6], double x[12], DaPcState *state, double dt,
                       long n, char *message, size_t size);

#endif
