/* Dormand-Prince 5(4) with dense output; coefficients as in Hairer, Norsett & Wanner
 * (Solving ODEs I, Table 5.2) and the continuous extension used by scipy's RK45. */
#include <math.h>
#include "solver.h"

/* Element i of stage s of st (n states). */
#define K(s, i) st->k[(s) * n + (i)]

static const double C[7] = {0.0, 1.0 / 5, 3.0 / 10, 4.0 / 5, 8.0 / 9, 1.0, 1.0};
static const double A[6][5] = {
    {0, 0, 0, 0, 0},
    {1.0 / 5, 0, 0, 0, 0},
    {3.0 / 40, 9.0 / 40, 0, 0, 0},
    {44.0 / 45, -56.0 / 15, 32.0 / 9, 0, 0},
    {19372.0 / 6561, -25360.0 / 2187, 64448.0 / 6561, -212.0 / 729, 0},
    {9017.0 / 3168, -355.0 / 33, 46732.0 / 5247, 49.0 / 176, -5103.0 / 18656},
};
static const double B[6] = {35.0 / 384, 0, 500.0 / 1113, 125.0 / 192, -2187.0 / 6784, 11.0 / 84};
/* b5 - b4 over the 7 stages */
static const double E[7] = {-71.0 / 57600, 0, 71.0 / 16695, -71.0 / 1920, 17253.0 / 339200,
                            -22.0 / 525, 1.0 / 40};
/* dense output: y(t + theta h) = y + h * sum_i K_i * sum_j P[i][j] theta^(j+1) */
static const double P[7][4] = {
    {1, -8048581381.0 / 2820520608, 8663915743.0 / 2820520608, -12715105075.0 / 11282082432},
    {0, 0, 0, 0},
    {0, 131558114200.0 / 32700410799, -68118460800.0 / 10900136933,
     87487479700.0 / 32700410799},
    {0, -1754552775.0 / 470086768, 14199869525.0 / 1410260304, -10690763975.0 / 1880347072},
    {0, 127303824393.0 / 49829197408, -318862633887.0 / 49829197408,
     701980252875.0 / 199316789632},
    {0, -282668133.0 / 205662961, 2019193451.0 / 616988883, -1453857185.0 / 822651844},
    {0, 40617522.0 / 29380423, -110615467.0 / 29380423, 69997945.0 / 29380423},
};

void dp5_step(RhsFn f, void *ctx, int n, double t, double h, const double x[],
              double xnew[], double err[], Dp5Stages *st)
{
    double *y = st->y;
    int s, j, i;
    f(ctx, t, x, &K(0, 0));
    for (s = 1; s < 6; s++) {
        for (i = 0; i < n; i++) {
            double acc = 0.0;
            for (j = 0; j < s; j++) acc += A[s][j] * K(j, i);
            y[i] = x[i] + h * acc;
        }
        f(ctx, t + C[s] * h, y, &K(s, 0));
    }
    for (i = 0; i < n; i++) {
        double acc = 0.0;
        for (j = 0; j < 6; j++) acc += B[j] * K(j, i);
        xnew[i] = x[i] + h * acc;
    }
    f(ctx, t + h, xnew, &K(6, 0));
    for (i = 0; i < n; i++) {
        double acc = 0.0;
        for (j = 0; j < 7; j++) acc += E[j] * K(j, i);
        err[i] = h * acc;
    }
}

void dp5_dense(int n, double h, const double x[], const Dp5Stages *st, double theta,
               double out[])
{
    double q[7];
    int i, j;
    for (j = 0; j < 7; j++) {
        q[j] = theta * (P[j][0] + theta * (P[j][1] + theta * (P[j][2] + theta * P[j][3])));
    }
    for (i = 0; i < n; i++) {
        double acc = 0.0;
        for (j = 0; j < 7; j++) acc += K(j, i) * q[j];
        out[i] = x[i] + h * acc;
    }
}

double dp5_error_norm(int n, const double x[], const double xnew[], const double err[],
                      double rtol, double atol)
{
    double sum = 0.0;
    int i;
    if (n == 0) return 0.0;
    for (i = 0; i < n; i++) {
        double sc = atol + rtol * fmax(fabs(x[i]), fabs(xnew[i]));
        double e = err[i] / sc;
        sum += e * e;
    }
    return sqrt(sum / n);
}

double dp5_step_factor(double err_norm, int after_rejection)
{
    double fac = err_norm > 0 ? 0.9 * pow(err_norm, -0.2) : 5.0;
    fac = fmin(5.0, fmax(0.2, fac));
    if (after_rejection && err_norm <= 1.0) fac = fmin(fac, 1.0);
    return fac;
}
