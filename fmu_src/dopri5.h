/*
 * Adaptive Dormand-Prince 5(4) integrator (Hairer, Norsett & Wanner, Solving ODEs I,
 * section II.5) with FSAL, PI step-size control, rejection of non-finite trial steps and
 * Hairer's continuous extension of order 4 (dense output) of each accepted step.
 * Generic over a small state vector; the first n_controlled components take part in
 * error control, the rest (quadratures such as objective integrals) ride along.
 * The struct is plain data, so a copy is a complete snapshot of the integration.
 */
#ifndef QUARTERBIKE_DOPRI5_H
#define QUARTERBIKE_DOPRI5_H

#define DOPRI5_MAX_DIM 8

/* Right-hand side: dydt = f(t, y). */
typedef void (*Dopri5Rhs)(void *context, double t, const double *y, double *dydt);

/* Observer of the solution: called with each accepted point (t, y), after the step. */
typedef void (*Dopri5StepHook)(void *context, double t, const double *y);

/* An accepted step from t to t + h with its continuous extension: component i at
 * t + theta*h (0 <= theta <= 1) is the quartic in theta
 *   r[0][i] + theta*(r[1][i] + (1-theta)*(r[2][i] + theta*(r[3][i] + (1-theta)*r[4][i]))),
 * which equals y_start at 0 and y_end at 1 and has slopes f_start and f_end there. */
typedef struct {
    int n;
    double t, h;
    const double *y_start, *y_end, *f_start, *f_end;
    double r[5][DOPRI5_MAX_DIM];
} Dopri5Step;

/* Observer of the whole step, dense output included: called after each accepted step. */
typedef void (*Dopri5DenseHook)(void *context, const Dopri5Step *step);

/* Component i at t + theta*h. */
double dopri5_step_value(const Dopri5Step *step, int i, double theta);

/* The component's quartic as monomial coefficients c[0] + c[1]*theta + ... + c[4]*theta^4. */
void dopri5_step_polynomial(const Dopri5Step *step, int i, double c[5]);

/* The step-size controller: new h = h * clamp(safety * err^-alpha * previous_err^beta) after
 * an accepted step, h * max(factor_min, safety * err^-reject_exponent) after a rejected one. */
typedef struct {
    double safety, factor_min, factor_max, alpha, beta, reject_exponent;
} Dopri5Control;

/* Hairer's dopri5 constants (beta 0.04): solver version 1. */
extern const Dopri5Control DOPRI5_HAIRER_CONTROL;

/* The scaled error of a trial step of size h from (t, y_start) to y_end, given the error
 * estimate of each component: <= 1 accepts the step. */
typedef double (*Dopri5ErrorNorm)(void *context, double t, double h, const double *error,
                                  const double *y_start, const double *y_end);

typedef struct {
    double rtol, atol;   /* error tolerances, per component: atol + rtol*|y| */
    long max_steps;      /* most steps (accepted + rejected) per dopri5_advance call */
    Dopri5StepHook on_accepted;   /* NULL: none */
    void *hook_context;
    const Dopri5Control *control;  /* NULL: DOPRI5_HAIRER_CONTROL */
    Dopri5DenseHook on_step;       /* NULL: none; else called with each accepted step */
    Dopri5ErrorNorm error_norm;    /* NULL: the RMS over the controlled components of
                                    * error / (atol + rtol * max(|y_start|, |y_end|)) */
} Dopri5Settings;

typedef enum {
    DOPRI5_OK = 0,
    DOPRI5_STEP_TOO_SMALL,   /* step size fell below the floor: the problem is too stiff or singular */
    DOPRI5_TOO_MANY_STEPS    /* max_steps reached before the end time */
} Dopri5Status;

typedef struct {
    int n, n_controlled;
    double t, y[DOPRI5_MAX_DIM];
    double h;                       /* next step size to try; 0 picks one automatically */
    double f0[DOPRI5_MAX_DIM];      /* dydt at (t, y): first stage of the next step (FSAL) */
    int f0_valid;                   /* 0 after the state or the right-hand side changed */
    double previous_error;          /* scaled error of the last accepted step (PI control) */
    long n_accepted, n_rejected;
} Dopri5;

void dopri5_init(Dopri5 *s, int n, int n_controlled, double t0, const double *y0);

/* Forget derived data after the right-hand side changed (e.g. a new input value). */
void dopri5_invalidate(Dopri5 *s);

/* Integrate up to exactly t_end (never past it). On failure s holds the last
 * accepted state and s->t the time reached. */
Dopri5Status dopri5_advance(Dopri5 *s, const Dopri5Settings *settings,
                            Dopri5Rhs rhs, void *context, double t_end);

const char *dopri5_status_message(Dopri5Status status);

#endif
