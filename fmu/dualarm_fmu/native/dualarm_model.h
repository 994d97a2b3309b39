/* The plant's equations in C: two planar 3R arms holding one object, by a rigid grasp (docs/math.md) or
 * by the authors' point contacts (point_contact.h; fmu/dualarm_plant/point_contact.py), chosen by the
 * parameter grasp.
 *
 * No FMI here (fmi2_functions.c is the FMI plumbing) and no globals: every function works on the
 * structs it is given, and nothing allocates. The functions mirror the float code of the Python
 * reference (fmu/dualarm_plant/arm.py, closed_chain.py, integrator.py, plant.py) operation by
 * operation, so the two agree to round-off (tests/test_native_model.py).
 *
 * Units: m, kg, s, rad, N, N m. Arrays: z = (x, y, theta); joint vectors of 6 are arm 1's joints
 * 1-3, then arm 2's; wrenches of 6 are (fx, fy, m) of arm 1, then arm 2.
 */
#ifndef DUALARM_MODEL_H
#define DUALARM_MODEL_H

#include <stddef.h>

/* The FMU exports only fmi* functions, also when a tool builds sources/ without -fvisibility=hidden: every
 * da_* function is DA_API (hidden from the shared library on ELF and Mach-O; on Windows only what is
 * __declspec(dllexport), the fmi* functions, is exported). A build of the model alone as a library for bindings
 * (dualarm.native_model) defines DA_EXPORT_MODEL to export them. DA_INTERNAL: the same, for the FMU's other
 * shared parts (plant_instance.h), never exported. */
#if defined(DA_EXPORT_MODEL) && defined(_WIN32)
#define DA_API __declspec(dllexport)
#elif defined(DA_EXPORT_MODEL) && defined(__GNUC__)
#define DA_API __attribute__((visibility("default")))
#elif defined(__GNUC__) && !defined(_WIN32)
#define DA_API __attribute__((visibility("hidden")))
#else
#define DA_API
#endif
#if defined(__GNUC__) && !defined(_WIN32)
#define DA_INTERNAL __attribute__((visibility("hidden")))
#else
#define DA_INTERNAL
#endif

/* -ffast-math assumes no NaN or infinity: the checks that refuse them (isfinite) would be compiled out. */
#ifdef __FAST_MATH__
#error "compile DualArmPlant without -ffast-math: its NaN and overflow checks need IEEE arithmetic"
#endif

/* Offsets into the parameter vector, in the order of dualarm_plant.flat.PARAMETERS (a test checks). */
enum {
    DA_P_LINK_LENGTHS = 0,     /* [arm][link], 6 */
    DA_P_LINK_MASSES = 6,
    DA_P_LINK_COM = 12,
    DA_P_LINK_INERTIAS = 18,
    DA_P_BASES = 24,           /* [arm][x, y], 4 */
    DA_P_ELBOWS = 28,          /* [arm], 2 */
    DA_P_GRASP_POINTS = 30,    /* [arm][x, y], 4 */
    DA_P_HAND_ANGLES = 34,     /* [arm], 2 */
    DA_P_OBJECT_MASS = 36,
    DA_P_OBJECT_INERTIA = 37,
    DA_P_OBJECT_SIZE = 38,     /* 2, drawing only */
    DA_P_GRAVITY = 40,
    DA_P_Z0 = 41,              /* 3 */
    DA_P_DZ0 = 44,             /* 3 */
    DA_P_INTEGRATOR_STEP = 47,
    DA_P_MAX_CONDITION = 48,
    DA_P_GRASP = 49,           /* 0 rigid, 1 point contact */
    DA_P_POINT_CONTACT_E = 50, /* sign of E(3,4) L/2: -1 corrected, +1 as printed */
    DA_P_POINT_CONTACT_Y2 = 51, /* 0: Y2 with cos(theta); 1: with sin(theta), as printed */
    DA_P_Q0 = 52,              /* 6, initial joint angles (point contact only) */
    DA_N_PARAMETERS = 58
};

enum { DA_N_INPUTS = 12, DA_N_OUTPUTS = 31 };

/* The plant's state: [z, dz] (6) for the rigid grasp, [z, dz, q] (12) for the point contact (its joint
 * angles are integrated states; a Model Exchange interface must declare 12 continuous states for it). */
enum { DA_GRASP_RIGID = 0, DA_GRASP_POINT_CONTACT = 1, DA_MAX_STATES = 12 };

/* Result codes; the message buffer says more. */
typedef enum {
    DA_OK = 0,
    DA_UNREACHABLE = 1,   /* an arm cannot reach its hand pose */
    DA_SINGULAR = 2,      /* an arm Jacobian singular or too ill-conditioned, or M not positive definite */
    DA_NONFINITE = 3,     /* NaN or infinite input or state */
    DA_BAD_ARGUMENT = 4   /* bad step size or parameter */
} DaStatus;

#define DA_MESSAGE_SIZE 512

/* Most RK4 substeps one step may take (a larger h / integrator_step is refused, not run for hours). */
#define DA_MAX_SUBSTEPS 1e7

/* Constants of one arm and its grasp (arm.ArmConstants plus the grasp point and hand angle). */
typedef struct {
    double l1, l2, l3, base_x, base_y, elbow;
    double c11, c12, c13, c22, c23, c33;     /* mass coefficients c_jk, kg m^2 */
    double g1, g2, g3;                       /* gravity coefficients g_j, N m */
    double two_l1l2, l1sq_plus_l2sq;
    double r_x, r_y, c_alpha, s_alpha, alpha; /* grasp point (object frame, m), hand angle (rad) */
} DaArm;

typedef struct {
    DaArm arm[2];
    double m_o, I_o, weight;                  /* object mass kg, inertia kg m^2, m_o g N */
    int grasp;                                /* DA_GRASP_RIGID or DA_GRASP_POINT_CONTACT */
    double sigma, half_length;                /* point contact: sign of E(3,4), L/2 (m) */
    int y2_printed;                           /* point contact: Y2 with sin(theta) (the authors' code) */
} DaChain;

/* Torque-independent terms of one arm at a chain state (closed_chain.ArmTerms). */
typedef struct {
    double c1, s1, c2, s2, c3, s3;            /* cos, sin of the absolute link angles */
    double cos_q2, sin_q2, q1, q2, q3;        /* joint angles, rad */
    double lever_x, lever_y;                  /* R(theta) r_i, m */
    double j00, j01, j02, j10, j11, j12;      /* rows 1-2 of Jphi^-1 (= rows 1-2 of Aphi but a02, a12) */
    double a02, a12;                          /* third column of rows 1-2 of Aphi = Jphi^-1 W */
    double dphi1, dphi2;                      /* absolute link rates, rad/s (dphi3 = omega) */
    double ddphi1, ddphi2;                    /* Aphi_dot zdot, rad/s^2 */
    double m12, m13, m23, k12, k13, k23;      /* Mphi off-diagonal, kappa, kg m^2 */
    double G1, G2, G3;                        /* Gphi, N m */
    double b1, b2, b3;                        /* bphi = Mphi Aphi_dot zdot + Cphi phidot + Gphi, N m */
} DaArmTerms;

typedef struct {
    double z[3], dz[3];
    DaArmTerms arm[2];
    double M[6];                              /* closed-chain mass matrix M00 M01 M02 M11 M12 M22 */
    double Ab[3];                             /* A^T b + g_z, N and N m */
} DaChainState;

#include "point_contact.h"

/* The stepping plant (plant.Plant). */
typedef struct {
    DaChain chain;
    double z0[3], dz0[3], q0[6];
    double max_step, max_condition;
    double t, z[3], dz[3], q[6], tau[6], tau_d[6];   /* q: the point contact's joint angles */
    DaChainState state;                              /* rigid grasp */
    DaPcState pc;                                    /* point contact */
    double condition;
} DaPlant;

/* What parameter `index` should be if `value` breaks its rule (e.g. "a positive number"), else NULL. */
DA_API const char *da_parameter_rule(int index, double value);

/* Check a parameter vector (finite; lengths, masses, object inertia and integrator step > 0; centres of
 * mass, link inertias, object size and gravity >= 0; elbows +1 or -1; max_condition > 1). */
DA_API DaStatus da_check_parameters(const double p[DA_N_PARAMETERS], char *message, size_t size);

/* Chain constants from a checked parameter vector. */
DA_API void da_chain_init(DaChain *chain, const double p[DA_N_PARAMETERS]);

/* All torque-independent terms at pose z and velocity dz. DA_UNREACHABLE or DA_SINGULAR on failure. */
DA_API DaStatus da_chain_evaluate(const DaChain *chain, const double z[3], const double dz[3], DaChainState *out,
                           char *message, size_t size);

/* Object acceleration for joint torques minus disturbances tau_net (6). DA_SINGULAR if M is not PD. */
DA_API DaStatus da_chain_zddot(const DaChainState *state, const double tau_net[6], double zddot[3], char *message,
                        size_t size);

/* Contact wrenches on the object (6) for the acceleration zddot and tau_net. */
DA_API void da_chain_wrenches(const DaChain *chain, const DaChainState *state, const double zddot[3],
                       const double tau_net[6], double F[6]);

/* Worst Frobenius-norm condition number ||J_i||_F ||J_i^-1||_F of the two arms. */
DA_API double da_chain_condition(const DaChain *chain, const DaChainState *state);

/* Products the controllers need (closed_chain.ClosedChain.joint_rates, reference_torques, contact_torques). */
DA_API void da_chain_joint_rates(const DaChainState *state, const double y[3], double out[6]);
DA_API void da_chain_reference_torques(const DaChain *chain, const DaChainState *state, const double dz_r[3],
                                const double ddz_r[3], double out[6]);
DA_API void da_chain_contact_torques(const DaChain *chain, const DaChainState *state, const double F_z[3], double out[6]);

/* M x = r for a symmetric 3x3 M (upper triangle M00 M01 M02 M11 M12 M22) by closed-form Cholesky
 * (closed_chain._solve_spd3); DA_SINGULAR, naming `what`, if M is not positive definite. */
DA_API DaStatus da_solve_spd3(const double M[6], double r0, double r1, double r2, double x[3], const char *what,
                       char *message, size_t size);

/* ||J||_F^2 ||J^-1||_F^2 of one arm at absolute link angles, with the rows j of Jphi^-1
 * (closed_chain.condition_product). */
DA_API double da_condition_product(const DaArm *k, double c1, double s1, double c2, double s2, double c3, double s3,
                            double j00, double j01, double j02, double j10, double j11, double j12);

/* Plant: init from checked parameters and go to the initial state (t = 0, zero torques). */
DA_API DaStatus da_plant_init(DaPlant *plant, const double p[DA_N_PARAMETERS], char *message, size_t size);

/* Entries of the plant's state x: 6 ([z, dz], rigid grasp) or 12 ([z, dz, q], point contact). */
DA_API int da_plant_state_size(const DaPlant *plant);

/* Make (t, x, tau, tau_d) the current state after evaluating and checking it (state kept on failure); x has
 * da_plant_state_size entries. */
DA_API DaStatus da_plant_set(DaPlant *plant, double t, const double x[], const double tau[6],
                      const double tau_d[6], char *message, size_t size);

/* Advance by h seconds with tau and tau_d held (RK4, ceil(h / max_step) equal substeps). On failure the
 * state is unchanged. */
DA_API DaStatus da_plant_step(DaPlant *plant, const double tau[6], const double tau_d[6], double h, char *message,
                       size_t size);

/* The current state: time (s), x (da_plant_state_size entries of DA_MAX_STATES), and the held tau and tau_d
 * (what da_plant_set takes). */
DA_API void da_plant_state(const DaPlant *plant, double *t, double x[DA_MAX_STATES], double tau[6], double tau_d[6]);

/* Outputs at the current time in flat.OUTPUTS order: z, dz, ddz, q, dq, F, Fz, condition. */
DA_API DaStatus da_plant_outputs(const DaPlant *plant, double out[DA_N_OUTPUTS], char *message, size_t size);

/* Sizes of the structs, for bindings that hold them as opaque buffers (dualarm.native_model). */
DA_API size_t da_chain_size(void);
DA_API size_t da_chain_state_size(void);
DA_API size_t da_pc_state_size(void);
DA_API size_t da_plant_size(void);

#endif
