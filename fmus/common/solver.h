/*
 * Dormand-Prince 5(4) embedded Runge-Kutta pair with its 4th-order continuous
 * extension (dense output), for the Co-Simulation step of the core.
 */
#ifndef SOLVER_H
#define SOLVER_H

typedef void (*RhsFn)(void *ctx, double t, const double x[], double dx[]);

/* Stage derivatives of one step of n states: stage s (0..6) at k + s n (one block: the
 * stages are read at a fixed stride), stage 6 f(t + h, xnew) (first-same-as-last); y the
 * scratch of the stages (n doubles).  Given by the caller (the core: its instance's work
 * space). */
typedef struct {
    double *k;
    double *y;
} Dp5Stages;

/*
 * One step from (t, x) of size h: xnew is the 5th-order solution, err the
 * difference to the embedded 4th-order solution.  Uses n states.
 */
void dp5_step(RhsFn f, void *ctx, int n, double t, double h, const double x[],
              double xnew[], double err[], Dp5Stages *st);

/* Dense output at t + theta*h (0 <= theta <= 1) of the step described by x, h, st. */
void dp5_dense(int n, double h, const double x[], const Dp5Stages *st, double theta,
               double out[]);

/* Step-size factor after a step with error norm err_norm (<= 1: accepted):
 * 0.9 err_norm^(-1/5), within [0.2, 5]; at most 1 right after a rejected step (no growth
 * on the step that follows a rejection: Hairer, Norsett & Wanner I, II.4). */
double dp5_step_factor(double err_norm, int after_rejection);

/* Weighted RMS norm of err with atol + rtol*max(|x|, |xnew|). */
double dp5_error_norm(int n, const double x[], const double xnew[], const double err[],
                      double rtol, double atol);

#endif
