/*
 * satexp.h -- the one public header of the satexp simulation core.
 *
 * A clean C99 port of the simulator of W. Gao, "Intelligent Control of
 * Nonlinear Systems with Actuator Saturation Using Neural Networks" (2005),
 * Appendix A, generalised to every plant of the dissertation and composed
 * of blocks (Figs. 3.1, 4.1, 6.2):
 *
 *   reference row -> tracking law (3.9)/(4.7) -> NN compensator (3.11)/(4.10)
 *   -> actuator (1.1),(1.2) -> plant;  fast loop (6.30) where the plant has
 *   a fast subsystem (the flexible link, Ch. 6).
 *
 * Each block kind is one value of a public enum (sx_plant_kind, sx_law_kind,
 * sx_actuator_kind, sx_sensor_kind) with its parameters in a plain struct; the library looks
 * up a private table of operations for it.  No callbacks cross this API.
 *
 * One sample is the S-function stages of Ch. 5 (Table 5.1):
 *   sx_sim_output()  = mdlOutputs:     every control from the current state,
 *                                      held (zero-order hold); idempotent;
 *   sx_sim_advance() = mdlDerivatives: one RK4 step of every continuous state
 *                                      (plant, controller, NN weights), then
 *                                      the actuator's state is committed.
 *
 * Rules of the library:
 *   - no globals, no static mutable state;
 *   - no malloc anywhere: the caller owns every buffer (the sx_sim struct,
 *     the work buffer of sx_sizes.work_len doubles, the first-layer weights
 *     and every signal column);
 *   - every function that can fail returns an sx_status; sx_strerror() turns
 *     a code into a message;
 *   - every public symbol starts with sx_ / SX_.
 *
 * Matrix storage is row-major throughout.  V is [n_in x L] so that the
 * hidden pre-activation is V^T x + v0 (2.6); W is [(L+1) x n_out], row 0
 * multiplying the bias entry sigma_0 = 1 (Ch. 2, Definition 3).
 *
 * Buffer lengths ("no malloc" contract), all from sx_sim_sizes():
 *   work        work_len doubles   (sx_sim_init)
 *   V, v0       [nn_in x L], [L]
 *   VF, vF0     [nnf_in x LF], [LF] (only where nnf_in > 0)
 *   W0, WF0     [nw], [nwf]         (sx_sim_reset; NULL = zero)
 *   ref row     [nref] = [y_d (nj), y_d' (nj), y_d'' (nj)]
 *   columns     see sx_signals
 * The work buffer also holds the sensor's state (nsens doubles, band-limited noise).
 */
#ifndef SATEXP_H
#define SATEXP_H

#ifdef __cplusplus
extern "C" {
#endif

#define SX_VERSION "0.2.0"

#define SX_MAX_J 2 /* joints / tracked outputs */
#define SX_MAX_U 3 /* actuator channels (plant inputs) */
#define SX_MAX_X 8 /* plant states */
#define SX_NF 4    /* fast states zeta = [zeta1 (2), zeta2 (2)] (6.7) */
#define SX_MAX_EXTRA 8    /* signals a plant may add (sx_signals.extra) */
#define SX_MAX_SIGNALS 64 /* signals of one configuration */

/* ---------------------------------------------------------------- status */
typedef enum sx_status {
    SX_OK = 0,
    SX_E_NULL = 1,     /* a required pointer is NULL */
    SX_E_PARAM = 2,    /* a parameter is out of its domain */
    SX_E_SIZE = 3,     /* a buffer or dimension does not match */
    SX_E_PLANT = 4,    /* unknown plant kind */
    SX_E_LAW = 5,      /* tracking law unknown, or not available for this plant */
    SX_E_DIVERGED = 6, /* a state became NaN/Inf or left the bound */
    SX_E_STATE = 7,    /* call out of order (advance before output) */
    SX_E_ACTUATOR = 8, /* unknown actuator kind */
    SX_E_SENSOR = 9    /* unknown sensor kind */
} sx_status;

/* Message for a status code; never NULL, static storage. */
const char *sx_strerror(int status);

/* ------------------------------------------------------------- linalg */
/* Small dense operations, row-major, no allocation. */
void sx_mat_vec(const double *A, int m, int n, const double *x, double *y);  /* y = A x,   A [m x n] */
void sx_mat_tvec(const double *A, int m, int n, const double *x, double *y); /* y = A^T x, A [m x n] */
void sx_mat_mul(const double *A, int m, int n, const double *B, int p, double *C); /* C[m x p] = A[m x n] B[n x p] */
void sx_mat_sub(const double *A, const double *B, int m, int n, double *C);   /* C = A - B */
double sx_vec_dot(const double *a, const double *b, int n);
double sx_vec_norm(const double *a, int n); /* Euclidean; Frobenius of a flattened matrix (2.2) */
/* Solve A x = b for a symmetric positive definite A [n x n] (a mass matrix)
 * by Cholesky, A = L L^T.  A is overwritten by L (lower triangle), b by x.
 * SX_E_PARAM when A is not positive definite. */
int sx_chol_solve(int n, double *A, double *b);

/* ---------------------------------------------------------------- RK4 */
/* Right-hand side in the CVODE style: xdot = f(t, x); returns a status. */
typedef int (*sx_rhs)(double t, const double *x, double *xdot, void *user_data);

/* One classical 4th-order Runge-Kutta step of size h on x[n], in place.
 * work: caller-owned, length 3*n doubles.  No malloc. */
int sx_rk4_step(sx_rhs f, double t, double h, int n, double *x, double *work, void *user_data);

/* ------------------------------------------------------------ 2-layer NN */
/* sigma = [1, s(V^T x + v0)] with the logistic s, (2.6) and Definition 3.
 * V [n_in x L], v0 [L], x [n_in], sigma [L+1]. */
void sx_nn_sigma(const double *V, const double *v0, int n_in, int L, const double *x, double *sigma);
/* y = W^T sigma, W [(L+1) x m], (2.6)/(3.13). */
void sx_nn_output(const double *W, int L, int m, const double *sigma, double *y);
/* Tuning law in the common form of (3.18), (4.15)/(6.23) and (6.35):
 *   Wdot = sigma a^T - c W,
 * a [m] the held learning signal, c >= 0 the held e-modification factor. */
void sx_nn_wdot(const double *W, int L, int m, const double *sigma, const double *a, double c, double *Wdot);
/* One classical RK4 step of size h of that law, in place.  With sigma, a, c
 * held over the step the law is linear with constant coefficients, and RK4
 * reduces exactly to  W += h P(ch) (sigma a^T - c W),
 *   P(z) = 1 - z/2 + z^2/6 - z^3/24,
 * which is what is computed (about 10x fewer operations than four stages). */
void sx_nn_rk4(double *W, int L, int m, const double *sigma, const double *a, double c, double h);

/* ------------------------------------------------------------ block kinds */
typedef enum sx_plant_kind {
    SX_PLANT_PENDULUM = 1, /* pendulum-type Brunovsky system (3.30), Ch. 3 */
    SX_PLANT_TWOLINK = 2,  /* planar two-link arm with disturbance (4.1), (4.25), (4.27), Ch. 4 */
    SX_PLANT_FLEXIBLE = 3, /* flexible link, slow (6.6) + fast (6.7) subsystems, Appendix A, Ch. 6 */
    SX_PLANT_FLEXIBLE_ARM = 4 /* flexible link, the coupled arm M q'' + D q' + K q = B tau (6.45), Ch. 6 */
} sx_plant_kind;

typedef enum sx_law_kind {
    SX_LAW_BRUNOVSKY = 1, /* (3.3)-(3.5),(3.9),(3.11),(3.17),(3.18); e = x - xd; needs the plant's affine model */
    SX_LAW_LAGRANGE = 2,  /* (4.2),(4.3),(4.7),(4.10),(4.14),(4.15); e = qd - q; needs its Lagrangian model */
    SX_LAW_PID = 3        /* the PD law above (Brunovsky where the plant has it, else Lagrange) plus an
                           * integral term u_i = Ki int(y_d - y) with an anti-windup scheme of Sec. 1.2 */
} sx_law_kind;

/* Anti-windup schemes of Sec. 1.2 for the PID law (controller.antiwindup);
 * u_p = the PD part, u_i = the integrator, sat_c / dz_c = the controller's
 * model of the limits [u_min, u_max] and its dead zone (docs/fidelity.md). */
typedef enum sx_antiwindup_kind {
    SX_AW_NONE = 0,             /* plain integrator: windup */
    SX_AW_VLPI = 1,             /* variable-limit PI (Safaric): u_i clamped to u_max - u_p / u_min - u_p */
    SX_AW_CONDITIONAL = 2,      /* integration stops while saturated and e, u of the same sign */
    SX_AW_LIMITED = 3,          /* limited integrator, Fig. 1.3: u_i' = Ki e - Kdz dz_c(u_i) */
    SX_AW_TRACKING_A = 4,       /* Fig. 1.4a: u = sat_c(v), u_i' = Ki e + (sat_c(v) - v)/T_t */
    SX_AW_TRACKING_B = 5,       /* Fig. 1.4b: u = v unrestricted, u_i' = Ki e - dz_c(v)/T_t */
    SX_AW_MODIFIED_TRACKING = 6, /* Fig. 1.5: the PD part limited inside the feedback */
    SX_AW_VLPI_ZERO = 7         /* VLPI, second reading (docs/fidelity.md 5.1): the clamp never pushes u_i past 0 */
} sx_antiwindup_kind;

typedef enum sx_actuator_kind {
    SX_ACT_SATURATION = 1,   /* (1.1): limits tau_min < tau_max, slope m */
    SX_ACT_DEADZONE = 2,     /* dead zone (Sec. 3.4, 7.2; Tao and Kokotovic form), then clipped to the limits */
    SX_ACT_BACKLASH = 3,     /* (1.1) then backlash (play) of total width `backlash`; state: its output */
    SX_ACT_RATE_LIMIT = 4,   /* (1.1) then a slew limit |tau'| <= rate; state: last output and its time */
    SX_ACT_LOCK_IN_PLACE = 5 /* (1.1) until t_fail, then stuck at the last output (Sec. 7.2, Tao et al.) */
} sx_actuator_kind;

/* The sensor (measurement-noise) block on the measured state y = x + n_k
 * (our extension, issue 15 item 4; the dissertation has none, docs/fidelity.md).
 * The controller side (tracking law, NN input, fast loop) reads y; the plant
 * integrates the true x; the signal x stays the true state. */
typedef enum sx_sensor_kind {
    SX_SENSOR_NONE = 0,       /* y = x (the text): no operation at all, bit-identical to no sensor */
    SX_SENSOR_WHITE = 1,      /* n_k = sigma g(seed, k, i): zero-mean Gaussian white noise per component */
    SX_SENSOR_BANDLIMITED = 2 /* first-order low-pass filtered white noise (AR(1)):
                               * n_{k+1} = a n_k + sqrt(1 - a^2) sigma g(seed, k+1, i), a = exp(-2 pi fc dt),
                               * n_0 = sigma g(seed, 0, i) (stationary, standard deviation sigma) */
} sx_sensor_kind;

typedef enum sx_fast_err_kind {

    SX_FASTERR_ZETA = 0,      /* learning signal of (6.35): zeta (the text) */
    SX_FASTERR_ZETA_TILDE = 1 /* zeta_tilde = zeta - zeta_hat (Appendix A) */
} sx_fast_err_kind;

typedef enum sx_fast_estimator_kind {
    SX_FASTEST_STABLE = 0,  /* zeta_hat' = (A_S zeta_hat + B_F (u_F + NN_F + K_F zeta))/eps:
                               error zeta_tilde' = A_S zeta_tilde + B_F (delta_F - NN_F), from (6.31)-(6.32) */
    SX_FASTEST_APPENDIX = 1 /* zeta_hat' = (A_S zeta_hat + B_F (u_F + NN_F))/eps (Appendix A flexibleFE_dyn) */
} sx_fast_estimator_kind;

/* --------------------------------------------------------------- params */
/* One struct per block; sx_params nests them.  The Python mirror
 * (satexp.core.params) has the same names, and the binding fills this
 * struct by walking its fields. */

typedef struct sx_pendulum_params { /* (3.30): x2' = -a x1^3 - b x2 + g tau */
    double a, b, g;
} sx_pendulum_params;

typedef struct sx_twolink_params {  /* Sec. 4.4 (4.25), point masses at the link ends */
    double m1, m2, l1, l2;
    double td_amp[2], td_omega;     /* (4.27): tau_d = [amp0 sin(omega t), amp1 cos(omega t)] */
} sx_twolink_params;

typedef struct sx_flexible_params { /* Ch. 6, Appendix A's reduced model */
    double d, g;         /* slow subsystem (flexibleR_dyn): q_r'' = -d q_r' + g tau */
    double eps;          /* (6.46) */
    double AF[16];       /* A_F [4x4] of (6.7)/(6.8) */
    double BF[4];        /* B_F [4] */
    double KffT_inv[4];  /* Ktilde_ff^{-1} [2x2] */
    double Hff_inv[4];   /* Hbar_ff^{-1} [2x2] */
    double Vfr[2];       /* Vbar_fr1 [2] (Appendix A VfrI_bar) */
    double Bf[2];        /* Bbar_f1 [2] */
    double zeta0[SX_NF]; /* initial fast state (Appendix A xF) */
} sx_flexible_params;

typedef struct sx_flexible_arm_params { /* Ch. 6, the coupled arm (6.45), q = [q_r, q_f1, q_f2] */
    double M[9], D[9], K[9]; /* M q'' + D q' + K q = B tau, [3x3] row-major (6.45) */
    double B[3];             /* input vector (6.45) */
    double qf0[2], qf_dot0[2]; /* initial flexible modes q_f, q_f' */
} sx_flexible_arm_params;

typedef struct sx_actuator_params {
    sx_actuator_kind kind;
    double tau_max; /* upper limit, (1.1) */
    double tau_min; /* lower limit, (1.1); tau_min < tau_max, asymmetric allowed */
    double slope;   /* m of (1.1), > 0 */
    /* dead zone: tau = m_r (u - b_r) for u >= b_r, m_l (u - b_l) for u <= b_l, 0 between; b_l <= b_r */
    double dz_right, dz_left;             /* breakpoints b_r, b_l */
    double dz_slope_right, dz_slope_left; /* slopes m_r, m_l > 0 (replace m) */
    double backlash; /* total width 2c >= 0 of the backlash after (1.1) */
    double rate;     /* slew limit > 0 [N m/s] after (1.1) */
    double t_fail;   /* lock-in-place failure time t_f [s] */
} sx_actuator_params;

typedef struct sx_sensor_params { /* the sensor block (sx_sensor_kind) */
    sx_sensor_kind kind;
    double sigma_q;    /* standard deviation of the noise on each joint's q [rad], >= 0 */
    double sigma_qdot; /* on each q' [rad/s], >= 0 */
    double sigma_fast; /* on each state beyond [q, q'] (the flexible modes / fast states), >= 0 */
    double fc;         /* corner frequency [Hz] of the band-limited noise, 0 < fc < 1/(2 dt) */
    long long seed;    /* the noise stream: g(seed, k, i) is a pure function of (seed, k, i) */
} sx_sensor_params;

typedef struct sx_controller_params { /* the tracking law */
    sx_law_kind law;
    double Kv[SX_MAX_J];  /* Kv (diag) */
    double lam[SX_MAX_J]; /* Lambda diag (4.3); Brunovsky: K = [lam[0], 1] (3.4) */
    int fhat;             /* 1: the plant's model as estimate fhat (3.9)/(4.5); 0: fhat = 0 */
    int robust;           /* robust term (3.17)/(4.14)/(6.22) on/off */
    double fM, tauM;      /* its bounds */
    int open_loop;        /* u = the plant's inverse dynamics along the reference, no feedback */
    /* PID law only (SX_LAW_PID): */
    sx_antiwindup_kind antiwindup; /* scheme of Sec. 1.2 */
    double Ki[SX_MAX_J];  /* integral gain per joint: u_i' = Ki (y_d - y) + anti-windup term */
    double Tt;            /* tracking time constant T_t > 0 (limited, tracking_*, modified_tracking) */
    double u_min, u_max;  /* the controller's model of the command range, u_min < u_max */
    double Kdz;           /* dead-zone gain of the limited integrator (Fig. 1.3), "sufficiently high", > 0 */
} sx_controller_params;

typedef struct sx_nn_params {
    int on;       /* feed the NN output forward and tune W; 0 = PD-only case */
    int emod;     /* e-modification term on/off */
    int n_hidden; /* L, hidden layer size >= 1 */
    double S;     /* learning rate S (3.18)/(4.15)/(6.23), Gamma (6.35) */
    double k;     /* e-modification gain k (3.18)/(4.15)/(6.23), h (6.35) */
} sx_nn_params;

typedef struct sx_fast_params { /* fast loop (6.30), plants with a fast subsystem only */
    int on;                 /* apply -K_F zeta - NN_F - v_F (6.30); 0: u_F = 0 */
    double KF[SX_NF];       /* K_F of (6.30) */
    int robust;             /* robust term (6.34) on/off */
    double epsM;            /* its bound */
    sx_fast_err_kind err;   /* learning signal of (6.35) */
    double zeta_hat0[SX_NF];/* initial estimator state (Appendix A xFE) */
    double uF0;             /* u_F of the sample before t = 0 (NN_F input, Appendix A) */
    sx_fast_estimator_kind estimator; /* estimator of zeta (zeta_hat) */
} sx_fast_params;

typedef struct sx_params {
    sx_plant_kind plant;
    double dt;             /* sampling interval = RK4 step, Sec. 3.5 / Appendix A time_step */
    double bound;          /* divergence bound on |plant state|; <= 0 disables */
    double x0[2 * SX_MAX_J]; /* initial [q, q'] */
    sx_pendulum_params pendulum;
    sx_twolink_params twolink;
    sx_flexible_params flexible; /* the reduced model; the fast loop's model on every flexible plant */
    sx_flexible_arm_params flexible_arm;
    sx_actuator_params actuator;
    sx_controller_params controller;
    sx_nn_params nn;       /* NN (Ch. 3/4) or NN_R (Ch. 6) */
    sx_fast_params fast;
    sx_nn_params nnf;      /* NN_F (Ch. 6) */
    sx_sensor_params sensor; /* measurement noise on the controller's side (zero: none) */
} sx_params;

/* Sizes and state layout of one configuration (filled by sx_sim_sizes).
 * Continuous state: [plant (nx) | controller (nxc) | W (nw) | WF (nwf)],
 * controller = [fast estimator (4 or 0) | law states (nlaw)];
 * RK4 integrates the first nrk = nx + nxc entries, the weights are advanced
 * by sx_nn_rk4.  The actuator's state (nact doubles) is discrete: it lives
 * in the work buffer and changes only in sx_sim_advance. */
typedef struct sx_sizes {
    int nj;      /* joints / tracked outputs */
    int ny;      /* tracked states [q, q'] = 2*nj: width of x, xd, e */
    int nx;      /* plant states */
    int nu;      /* plant inputs = actuator channels */
    int nfast;   /* fast states (zeta), 0 if the plant has no fast subsystem */
    int nxc;     /* controller states (the fast loop's estimator zeta_hat) */
    int nact;    /* actuator state doubles (all channels) */
    int nn_in;   /* NN input size = 2*ny */
    int nnf_in;  /* NN_F input size = 9, or 0 */
    int nw;      /* (L+1)*nj */
    int nwf;     /* (LF+1), or 0 */
    int off_c;   /* offsets into the continuous state */
    int off_W;
    int off_WF;
    int nrk;     /* entries integrated by RK4 = off_W */
    int nstate;  /* continuous state length */
    int nref;    /* reference row: [yd, yd', yd''] = 3*nj */
    int work_len;/* doubles the caller must provide to sx_sim_init */
    int nlaw;    /* the law's continuous states (PID: nj integrators), part of nxc */
    int off_law; /* their offset: controller part = [fast estimator | law states] */
    int nsens;   /* sensor state doubles (band-limited: nx, its noise n_k), in the work buffer */
} sx_sizes;

int sx_params_check(const sx_params *p);
int sx_sim_sizes(const sx_params *p, sx_sizes *s);
/* Name of plant state i of this configuration (e.g. "q_r_dot"), or NULL. */
const char *sx_state_label(const sx_params *p, int i);
/* Inverse dynamics: the torque tau [nj] that makes the plant follow the
 * reference row ref = [q_d, q_d', q_d''] at time t, with the known
 * disturbance (the feasibility signal tau_needed; the open-loop command). */
int sx_inverse_dynamics(const sx_params *p, double t, const double *ref, double *tau);

/* The actuator block on its own (one channel), for tests and real-time use.
 * Its state (sx_actuator_nstate doubles, 0 for pure saturation) is changed
 * only by sx_actuator_commit; sx_actuator_output is a pure function of the
 * state, the time and the command u (1.1). */
int sx_actuator_nstate(const sx_actuator_params *a);
int sx_actuator_reset(const sx_actuator_params *a, double *state);
int sx_actuator_output(const sx_actuator_params *a, const double *state, double t, double u, double *tau);
int sx_actuator_commit(const sx_actuator_params *a, double *state, double t, double u, double tau);

/* The sensor's standard normal draw g(seed, k, i) for sample k, component i:
 * a counter-based generator (splitmix64 finaliser of seed, k, i -> two 53-bit
 * uniforms in (0, 1) -> Box-Muller, sqrt(-2 log u1) cos(2 pi u2)); the same
 * numbers in any process (sx_sensor.c).  The noise of a sample is a pure
 * function of (seed, k, i), so sx_sim_output stays idempotent. */
double sx_sensor_gauss(long long seed, long k, int i);

/* The two-link arm's model (Sec. 4.4, point masses at the link ends):
 *   M11 = (m1+m2) l1^2 + m2 l2^2 + 2 m2 l1 l2 cos q2
 *   M12 = M21 = m2 l2^2 + m2 l1 l2 cos q2,   M22 = m2 l2^2
 *   Vm  = m2 l1 l2 sin q2 [[-q2', -(q1'+q2')], [q1', 0]]
 * so that M' - 2Vm is skew-symmetric (Property 3).  q [2], qd [2], out [2x2]. */
void sx_twolink_M(const sx_twolink_params *p, const double *q, double *M);
void sx_twolink_Vm(const sx_twolink_params *p, const double *q, const double *qd, double *Vm);

/* Every signal of one sample. */
typedef struct sx_sample {
    double t;
    double x[2 * SX_MAX_J], xd[2 * SX_MAX_J], e[2 * SX_MAX_J];
    double r[SX_MAX_J], w[SX_MAX_J], v[SX_MAX_J], u[SX_MAX_J];
    double tau[SX_MAX_J], delta[SX_MAX_J], nn_out[SX_MAX_J], tau_needed[SX_MAX_J];
    double nn_wnorm;
    double zeta[SX_NF], zeta_hat[SX_NF], zeta_tilde[SX_NF];
    double xi_bar[2], qf[2], qf_dot[2];
    double w_F, v_F, u_F, tau_F, delta_F, nnf_out, nnf_wnorm;
    double tip; /* tip position (reflected tip, Sec. 6.2): q_r for pinned-pinned modes */
    double u_i[SX_MAX_J]; /* PID integrator output u_i (law states, nlaw > 0) */
    double y[SX_MAX_X];   /* the measured state y = x + n_k [nx] (a sensor kind other than none) */
} sx_sample;

/* Caller-provided signal columns, row-major [n_samples x width]; any may be
 * NULL to skip it.  Widths: ny for x, xd, e; nj for r..nn_out, tau_needed;
 * 1 for the scalars; nw for nn_W; 4 for zeta*; 2 for xi_bar, qf, qf_dot;
 * nwf for nnf_W; 1 for tip (the fast signals only where nfast > 0). */
typedef struct sx_signals {
    double *t;
    double *x, *xd, *e;
    double *r, *w, *v, *u, *tau, *delta, *nn_out, *tau_needed, *nn_wnorm, *nn_W;
    double *zeta, *zeta_hat, *zeta_tilde, *xi_bar, *qf, *qf_dot;
    double *w_F, *v_F, *u_F, *tau_F, *delta_F, *nnf_out, *nnf_wnorm, *nnf_W;
    double *tip;
    double *u_i; /* [nj], only where nlaw > 0 */
    double *extra[SX_MAX_EXTRA]; /* the signals the plant adds, in the order of sx_signal_table */
    double *y;   /* [nx], only with a sensor kind other than none */
} sx_signals;

/* The signals a configuration writes, in order: name, width, and the byte
 * offset of its column pointer in sx_signals (a column is [n_samples x width]).
 * Fills out[0..*n) (at most max entries; SX_E_SIZE if more are needed). */
typedef struct sx_signal_info {
    const char *name;
    int width;
    int column;
} sx_signal_info;
int sx_signal_table(const sx_params *p, sx_signal_info *out, int max, int *n);

/* The instance.  Caller allocates it; fields are private. */
typedef struct sx_sim {
    sx_params p;
    sx_sizes z;
    const void *plant_ops, *law_ops, *act_ops, *sens_ops; /* private tables */
    const double *V, *v0, *VF, *vF0; /* caller-owned first layers */
    double *state;  /* [nstate] */
    double *rkw;    /* [3*nrk] */
    double *sigma;  /* [L+1]  */
    double *sigmaF; /* [LF+1] */
    double *act;    /* [nact] actuator state */
    double *sens;   /* [nsens] sensor state (band-limited noise) */
    double AS[16];  /* A_S = A_F - B_F K_F (6.32) */
    double KH[4];   /* Ktilde_ff^{-1} Hbar_ff^{-1}, for zeta_bar */
    double wnorm0, wfnorm0; /* ||W0||_F, ||WF0||_F */
    long k;         /* sample index; t = k*dt */
    double uF_prev;
    int held;       /* output computed for sample k */
    /* held inputs of the right-hand side (zero-order hold over one step) */
    double h_u[SX_MAX_U];   /* actuator outputs = plant inputs */
    double h_cmd[SX_MAX_U]; /* commands into the actuator (for its commit) */
    double h_uest, h_a[SX_MAX_J], h_c, h_aF, h_cF;
    double h_law[4 * SX_MAX_J]; /* the law's held inputs (its rhs and commit) */
    sx_sample cur;
} sx_sim;

/* mdlInitializeSizes + mdlInitializeConditions.
 * work: work_len doubles.  V [nn_in x L], v0 [L]; VF [nnf_in x LF], vF0 [LF]
 * (only where nnf_in > 0, else may be NULL).  The pointers must outlive sim.
 * Calls sx_sim_reset(sim, NULL, NULL). */
int sx_sim_init(sx_sim *sim, const sx_params *p, double *work, int work_len,
                const double *V, const double *v0, const double *VF, const double *vF0);
/* Back to t = 0 with the initial conditions of the params; W0 [nw] and
 * WF0 [nwf] are the initial second-layer weights (NULL = zero, Sec. 3.4). */
int sx_sim_reset(sx_sim *sim, const double *W0, const double *WF0);
/* mdlOutputs: controls of the current sample from the current state and
 * the reference row; held until advance.  Changes no state: calling it
 * twice gives the same sample.  out may be NULL; sx_sim_sample() returns
 * the same values. */
int sx_sim_output(sx_sim *sim, const double *ref, sx_sample *out);
/* mdlDerivatives + integration: one RK4 step of dt, then the actuator's
 * state is committed; SX_E_DIVERGED if a state becomes non-finite or leaves
 * the bound. */
int sx_sim_advance(sx_sim *sim);
/* output + advance. */
int sx_sim_step(sx_sim *sim, const double *ref, sx_sample *out);
/* Real-time use: overwrite the plant state with a measurement x[nx]. */
int sx_sim_set_plant_state(sx_sim *sim, const double *x);
const sx_sample *sx_sim_sample(const sx_sim *sim);
const double *sx_sim_state(const sx_sim *sim);     /* continuous state [nstate] */
const double *sx_sim_weights(const sx_sim *sim);   /* current W  [nw]  */
const double *sx_sim_weights_F(const sx_sim *sim); /* current WF [nwf] or NULL */

/* Whole run: n_samples samples at t = k*dt, k = 0..n_samples-1, advancing
 * between them.  ref [n_samples x nref].  Writes every non-NULL column of sig
 * and the count of samples written to *n_done (also on divergence, where the
 * samples computed before it are kept). */
int sx_sim_run(sx_sim *sim, long n_samples, const double *ref, const sx_signals *sig, long *n_done);

#ifdef __cplusplus
}
#endif
#endif /* SATEXP_H */
