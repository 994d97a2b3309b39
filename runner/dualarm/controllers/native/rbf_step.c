/* One control step of an adaptive Gaussian RBF network (dualarm.controllers.rbf, the numpy code it mirrors):
 * features phi(x) (N), output y = W^T phi (m), weight update W += g phi u^T, and ||W||_F.
 *
 * The features follow the numpy code operation by operation (the factored evaluation of shared, equally
 * spaced centres, or the exponent as moments(x) . basis, floored and exponentiated, optionally normalised);
 * only exp (libm here, numpy's there) and the order of the sums (four partial sums here, BLAS there) differ,
 * so the two agree to round-off. No allocation, no globals: every buffer belongs to the caller. */
#include <math.h>

#if defined(_WIN32)
#define DA_RBF_API __declspec(dllexport)
#else
#define DA_RBF_API __attribute__((visibility("default")))
#endif

/* Bits of da_rbf_step's mode. */
enum {
    DA_RBF_FEATURES = 1,        /* evaluate phi(x) into phi (else phi holds the features to use) */
    DA_RBF_ADAPT = 2,           /* update the weights with u */
    DA_RBF_ADAPT_FIRST = 4,     /* update before the output (else after) */
    DA_RBF_NORMALISED_GAIN = 8  /* the update's gain is gain / (phi . phi) */
};

/* A network's hidden layer (mirrored by dualarm.controllers.rbf_native._Layer). */
typedef struct {
    int n, N, m, R;             /* input dimension, nodes, outputs, rows of basis */
    int shared;                 /* moments [sum x, x.x, n] (else [x_1..x_n, sum x_i^2 / b_i^2, 1]) */
    int factored;               /* shared centres on the diagonal: the factored evaluation first */
    int normalised;             /* phi / sum(phi) */
    int M, P;                   /* the factored evaluation's (P, M) block, P M >= N */
    double c0, d, inv_b2, k2;   /* first centre, spacing, 1 / b^2, -n d^2 / (2 b^2) */
    double j_max, j2_max;       /* N - 1, (N - 1)^2 */
    double bound, min_exponent; /* FACTORED_EXPONENT_BOUND, MIN_EXPONENT */
    const double *basis;        /* (R, N), row-major */
    const double *inv_sq;       /* (n,): 1 / b_i^2 (per coordinate) */
    const double *scale;        /* (M + P,): [q, p M] */
    const double *quadratic;    /* (N,): exp(k2 j^2) */
    double *moments;            /* (R,) scratch */
    double *exponents;          /* (M + P,) scratch */
} da_rbf;

static double dot(const double *a, const double *b, int n)
{
    double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
    int i = 0;
    for (; i + 4 <= n; i += 4) {
        s0 += a[i] * b[i];
        s1 += a[i + 1] * b[i + 1];
        s2 += a[i + 2] * b[i + 2];
        s3 += a[i + 3] * b[i + 3];
    }
    for (; i < n; i++)
        s0 += a[i] * b[i];
    return (s0 + s1) + (s2 + s3);
}

/* The factored features of shared, equally spaced centres; 0 (phi untouched) past the bound. */
static int factored(const da_rbf *r, double total, double square, double *phi)
{
    const double n = (double)r->n, c0 = r->c0;
    const double k0 = -(square - 2.0 * c0 * total + n * c0 * c0) * (0.5 * r->inv_b2);
    const double k1 = r->d * (total - n * c0) * r->inv_b2;
    double *e = r->exponents;
    int p, q;
    if (fabs(k0) + fabs(k1) * r->j_max - r->k2 * r->j2_max > r->bound)
        return 0;
    for (q = 0; q < r->M; q++)
        e[q] = exp(k1 * r->scale[q] + k0);
    for (p = 0; p < r->P; p++)
        e[r->M + p] = exp(k1 * r->scale[r->M + p]);
    for (p = 0; p < r->P; p++) {
        const int row = p * r->M;
        for (q = 0; q < r->M && row + q < r->N; q++)
            phi[row + q] = (e[r->M + p] * e[q]) * r->quadratic[row + q];
    }
    return 1;
}

/* phi = exp(max(moments . basis, min_exponent)), the exponent of every node from the moments. */
static void exponentiate(const da_rbf *r, double *phi)
{
    int j, k;
    for (j = 0; j < r->N; j++)
        phi[j] = 0.0;
    for (k = 0; k < r->R; k++) {
        const double *row = r->basis + (long)k * r->N;
        const double mk = r->moments[k];
        for (j = 0; j < r->N; j++)
            phi[j] += mk * row[j];
    }
    for (j = 0; j < r->N; j++)
        phi[j] = exp(phi[j] < r->min_exponent ? r->min_exponent : phi[j]);
}

static void features(const da_rbf *r, const double *x, double *phi)
{
    double *mo = r->moments;
    int i, j;
    if (r->shared) {
        double total = 0.0, square = 0.0;
        for (i = 0; i < r->n; i++) {
            total += x[i];
            square += x[i] * x[i];
        }
        if (!(r->factored && factored(r, total, square, phi))) {
            mo[0] = total;
            mo[1] = square;
            mo[2] = (double)r->n;
            exponentiate(r, phi);
        }
    }
    else {
        double weighted = 0.0;
        for (i = 0; i < r->n; i++) {
            mo[i] = x[i];
            weighted += x[i] * x[i] * r->inv_sq[i];
        }
        mo[r->n] = weighted;
        mo[r->n + 1] = 1.0;
        exponentiate(r, phi);
    }
    if (r->normalised) {
        double sum = 0.0;
        for (j = 0; j < r->N; j++)
            sum += phi[j];
        for (j = 0; j < r->N; j++)
            phi[j] /= sum;
    }
}

/* One column of W (N,) in a single pass: the update w += a phi (a = 0: none; w + 0 phi = w exactly, the features
 * being finite), y = phi . w before the update (or, if first, after it), and the return value w . w after it.
 * Four partial sums per reduction, so that the loads, products and sums overlap. */
static double column(int N, const double *phi, double *w, double a, int first, double *y)
{
    double y0 = 0.0, y1 = 0.0, y2 = 0.0, y3 = 0.0, n0 = 0.0, n1 = 0.0, n2 = 0.0, n3 = 0.0;
    int j = 0;
    for (; j + 4 <= N; j += 4) {
        const double w0 = w[j], w1 = w[j + 1], w2 = w[j + 2], w3 = w[j + 3];
        const double v0 = w0 + phi[j] * a, v1 = w1 + phi[j + 1] * a;
        const double v2 = w2 + phi[j + 2] * a, v3 = w3 + phi[j + 3] * a;
        w[j] = v0; w[j + 1] = v1; w[j + 2] = v2; w[j + 3] = v3;
        y0 += phi[j] * (first ? v0 : w0); y1 += phi[j + 1] * (first ? v1 : w1);
        y2 += phi[j + 2] * (first ? v2 : w2); y3 += phi[j + 3] * (first ? v3 : w3);
        n0 += v0 * v0; n1 += v1 * v1; n2 += v2 * v2; n3 += v3 * v3;
    }
    for (; j < N; j++) {
        const double w0 = w[j], v0 = w0 + phi[j] * a;
        w[j] = v0;
        y0 += phi[j] * (first ? v0 : w0);
        n0 += v0 * v0;
    }
    *y = (y0 + y1) + (y2 + y3);
    return (n0 + n1) + (n2 + n3);
}

/* One step: features (mode & DA_RBF_FEATURES) from x (n), the update W += g phi u^T (mode & DA_RBF_ADAPT;
 * g = gain, or gain / (phi . phi) with DA_RBF_NORMALISED_GAIN; as BLAS dger, g u_c is formed once per column)
 * before or after the output y[0..m) = W^T phi, then y[m] = ||W||_F. W is (N, m) column-major (Fortran order),
 * phi (N,). */
DA_RBF_API void da_rbf_step(const da_rbf *r, int mode, const double *x, const double *u, double gain,
                            double *phi, double *W, double *y)
{
    const int update = mode & DA_RBF_ADAPT, first = mode & DA_RBF_ADAPT_FIRST;
    double g = gain, squares = 0.0;
    int c;
    if (mode & DA_RBF_FEATURES)
        features(r, x, phi);
    if (update && (mode & DA_RBF_NORMALISED_GAIN))
        g = gain / dot(phi, phi, r->N);
    for (c = 0; c < r->m; c++)
        squares += column(r->N, phi, W + (long)c * r->N, update ? g * u[c] : 0.0, first, &y[c]);
    y[r->m] = sqrt(squares);
}

/* sizeof(da_rbf), for the caller to check its mirror of the struct. */
DA_RBF_API int da_rbf_struct_size(void)
{
    return (int)sizeof(da_rbf);
}
