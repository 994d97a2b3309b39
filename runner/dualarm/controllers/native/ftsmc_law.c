/* The FTSMC law of dualarm.controllers.ftsmc (FTSMC._sliding and FTSMC._torques, the Python it mirrors) in
 * two calls a control step, on the nominal model of the plant's C (dualarm_model.c, point_contact.c):
 *
 *   da_ftsmc_sliding: the model's terms at the measurement, then per object coordinate
 *       e = z_d - z, de = dz_d - dz, dz_r = dz_d + gamma e + beta sig^a(e) (eq. 6), ddz_r its derivative
 *       (or the authors' form), s_0 = dz - dz_r, and s = A s_0;
 *   da_ftsmc_torques: tau = J_B^T E^+ (F_z^d - K3 sat(s_0)) + (f_0 + Dhat - K1 s - K2 sat(s)) (eq. 21),
 *       with f_0 = H_0 qddot_r + C_0 qdot_r + G_0.
 *
 * Between the two the controller (Python) computes its estimates Dhat and F_z^d. Each operation is the
 * Python's, in its order (no fused multiply-add: -ffp-contract=off), so the two agree bit for bit
 * (tests/test_ftsmc_native.py). No allocation, no globals: every buffer belongs to the caller. */
#include <math.h>

#include "dualarm_model.h"
#include "point_contact.h"

#if defined(_WIN32)
#define DA_LAW_API __declspec(dllexport)
#else
#define DA_LAW_API __attribute__((visibility("default")))
#endif

/* Gains of one controller (mirrored by dualarm.controllers.ftsmc_native._Gains). */
typedef struct {
    double gamma[3], beta[3];   /* eq. 6's diagonal gains */
    double a;                   /* the exponent m/n >= 1 */
    double K1[6], K2[6], K3[3]; /* eq. 21's gains, s in row-major (arm, joint) order */
    double inv_width;           /* 1 / boundary_layer, of sat(s) */
    double inv_width_0;         /* 1 / boundary_layer_0, of sat(s_0) */
    int authors;                /* ddz_r as the authors' code has it */
    int point_contact;          /* the nominal model is the point contact's (DaPcState), else the rigid grasp's */
} da_ftsmc_gains;

/* Offsets into the sliding signals (21 doubles), as ftsmc_native's E ... S. */
enum { DA_E = 0, DA_DE = 3, DA_DZ_R = 6, DA_DDZ_R = 9, DA_S_0 = 12, DA_S = 15 };

/* sizeof(da_ftsmc_gains), for the caller to check its mirror of the struct. */
DA_LAW_API int da_ftsmc_gains_size(void) {
    return (int)sizeof(da_ftsmc_gains);
}

/* ftsmc.sat: clip(x / width, -1, 1), NaN kept (as numpy's minimum and maximum keep it). */
static double sat(double x, double inv_width) {
    const double v = x * inv_width;
    if (v < -1.0) return -1.0;
    if (v > 1.0) return 1.0;
    return v;
}

/* measured[21] = z, dz, q (6), z_d, dz_d, ddz_d; state: the model's terms (written), a buffer of the chain's
 * kind (dualarm.native_model.NativeChain.new_state);
 * signals[21] = e, de, dz_r, ddz_r, s_0, s (6). Returns the model's status (nonzero: an unreachable or
 * singular pose, with the reason in message; the signals are then not written). */
DA_LAW_API int da_ftsmc_sliding(const DaChain *chain, const da_ftsmc_gains *g, const double measured[21],
                                void *state, double signals[21], char *message, size_t size) {
    const double *z = measured, *dz = measured + 3, *q = measured + 6;
    const double *z_d = measured + 12, *dz_d = measured + 15, *ddz_d = measured + 18;
    const DaStatus status = g->point_contact ? da_pc_evaluate(chain, z, dz, q, (DaPcState *)state, message, size)
                                             : da_chain_evaluate(chain, z, dz, (DaChainState *)state, message, size);
    if (status != DA_OK) return (int)status;
    double *e = signals + DA_E, *de = signals + DA_DE, *dz_r = signals + DA_DZ_R, *ddz_r = signals + DA_DDZ_R;
    double *s_0 = signals + DA_S_0;
    const double a = g->a;
    for (int i = 0; i < 3; i++) {
        e[i] = z_d[i] - z[i];
        de[i] = dz_d[i] - dz[i];
        const double magnitude = fabs(e[i]);
        dz_r[i] = dz_d[i] + g->gamma[i] * e[i] + g->beta[i] * (pow(magnitude, a - 1.0) * e[i]);
        if (g->authors)
            ddz_r[i] = ddz_d[i] + g->gamma[i] * de[i] + (a * g->beta[i]) * ((a - 1.0) * magnitude);
        else
            ddz_r[i] = ddz_d[i] + g->gamma[i] * de[i] + (a * g->beta[i]) * pow(magnitude, a - 1.0) * de[i];
        s_0[i] = dz[i] - dz_r[i];
    }
    if (g->point_contact)
        da_pc_joint_rates((const DaPcState *)state, s_0, signals + DA_S);
    else
        da_chain_joint_rates((const DaChainState *)state, s_0, signals + DA_S);
    return DA_OK;
}

/* tau[6] from the state and signals of da_ftsmc_sliding and the controller's estimates: wrench[3] = F_z^d,
 * Dhat[6] (zeros for FTSMC). */
DA_LAW_API void da_ftsmc_torques(const DaChain *chain, const da_ftsmc_gains *g, const void *state,
                                 const double signals[21], const double wrench[3], const double Dhat[6],
                                 double tau[6]) {
    const double *dz_r = signals + DA_DZ_R, *ddz_r = signals + DA_DDZ_R, *s_0 = signals + DA_S_0;
    const double *s = signals + DA_S;
    double F[3], contact[6], reference[6];
    for (int i = 0; i < 3; i++) F[i] = wrench[i] - g->K3[i] * sat(s_0[i], g->inv_width_0);
    if (g->point_contact) {
        da_pc_contact_torques((const DaPcState *)state, F, contact);
        da_pc_reference_torques((const DaPcState *)state, dz_r, ddz_r, reference);
    } else {
        da_chain_contact_torques(chain, (const DaChainState *)state, F, contact);
        da_chain_reference_torques(chain, (const DaChainState *)state, dz_r, ddz_r, reference);
    }
    for (int i = 0; i < 6; i++)
        tau[i] = contact[i] + (reference[i] + Dhat[i] - g->K1[i] * s[i] - g->K2[i] * sat(s[i], g->inv_width));
}
