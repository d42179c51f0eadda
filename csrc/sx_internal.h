/* sx_internal.h -- the private tables of operations of each block kind, and
 * the declarations shared between the core's translation units.
 * Not installed; not part of the API.
 *
 * Adding a block kind (docs/extending.md): a value in its public enum and
 * its params struct (satexp.h), one file sx_<kind>_<name>.c that defines its
 * ops table, and one case in the lookup of sx_blocks.c; on the Python side
 * one module src/satexp/blocks/<kind>_<name>.py.  Nothing else: the signals
 * a block adds are in its ops table (signals, nsignals), and the C driver
 * takes its example parameters from its ops table (example). */
#ifndef SX_INTERNAL_H
#define SX_INTERNAL_H
#include <stddef.h>
#include "satexp.h"

/* -------------------------------------------------------------- signals */
/* One signal column of a run: where its values are, how wide it is, and
 * which pointer of sx_signals receives it.  sx_sim.c has the table every
 * configuration writes, sx_fast.c the fast loop's; a plant or a law adds
 * its own through its ops (signals, nsignals), with no edit elsewhere:
 * sx_sim_run writes whatever the configuration's table lists. */
typedef enum sx_signal_src {
    SX_SRC_SAMPLE = 0, /* offset: doubles into sx_sample */
    SX_SRC_PLANT = 1,  /* offset: index into the plant state x */
    SX_SRC_W = 2,      /* the NN weights W [nw] */
    SX_SRC_WF = 3      /* the NN_F weights W_F [nwf] */
} sx_signal_src;

typedef enum sx_signal_width {
    SX_WIDTH_FIXED = 0, /* n */
    SX_WIDTH_NJ = 1,    /* one per joint */
    SX_WIDTH_NY = 2,    /* [q, q'] = 2 nj */
    SX_WIDTH_NW = 3,    /* (L+1) nj */
    SX_WIDTH_NWF = 4,   /* LF+1 */
    SX_WIDTH_NX = 5     /* the plant's states nx */
} sx_signal_width;

typedef struct sx_signal_desc {
    const char *name;
    sx_signal_src src;
    int offset;
    sx_signal_width rule;
    int n;      /* the width of SX_WIDTH_FIXED */
    int column; /* byte offset of its column pointer in sx_signals (SX_COLUMN, SX_EXTRA) */
} sx_signal_desc;

#define SX_AT(field) ((int)(offsetof(sx_sample, field) / sizeof(double)))
#define SX_COLUMN(field) ((int)offsetof(sx_signals, field))
#define SX_EXTRA(i) ((int)(offsetof(sx_signals, extra) + (size_t)(i) * sizeof(double *)))

/* ---------------------------------------------------------------- plant */
/* A plant:  x' = f(t, x, u) with x [nx], u [nu].  x[0..2nj) = [q, q'] are
 * the tracked states; a fast subsystem (nfast > 0) follows them. */
typedef struct sx_plant_ops {
    const char *name;
    int nj, nx, nu, nfast;
    const char *const *labels; /* [nx] state names */
    int (*check)(const sx_params *p);
    void (*init)(const sx_params *p, double *x); /* initial state [nx] */
    int (*rhs)(const sx_params *p, double t, const double *x, const double *u, double *xdot);
    /* torque tau [nj] that makes [q, q', q''] = ref at t, with the known disturbance */
    int (*inverse)(const sx_params *p, double t, const double *ref, double *tau);
    /* model for the Brunovsky law: q'' = f(x) + g tau (SISO); NULL if none */
    void (*affine)(const sx_params *p, const double *x, double *f, double *g);
    /* model for the Lagrange law (4.5): fhat = M(q) a + C(q, q') b, the
     * plant M q'' + C q' = tau (+ terms the law leaves to the NN); NULL if none */
    void (*lagrange)(const sx_params *p, const double *x, const double *a, const double *b, double *fhat);
    /* plants with a fast subsystem (nfast > 0), NULL otherwise: what the
     * composite controller measures, Sec. 6.2: from the plant state x and the
     * quasi-steady state zeta_bar [2], the fast state zeta [4] = [zeta1, zeta2]
     * and the flexible modes q_f [2], q_f' [2] */
    void (*fast)(const sx_params *p, const double *x, const double *zeta_bar, double *zeta, double *qf,
                 double *qf_dot);
    /* the plant input channel of the fast torque: nj = its own input (the
     * reduced model); < nj = shared with that joint's slow torque through one
     * actuator, tau = sat(u_bar + u_F) (sx_fast.c) */
    int fast_in;
    /* signals the plant adds (its states beyond [q, q'], SX_SRC_PLANT, columns SX_EXTRA(0..)) */
    const sx_signal_desc *signals;
    int nsignals;
    /* example parameters (csrc/tests/sx_driver.c): the plant's struct, x0, and a
     * controller, actuator limits and NN sizes that run it */
    void (*example)(sx_params *p);
} sx_plant_ops;

/* ------------------------------------------------------------- actuator */
typedef struct sx_actuator_ops {
    const char *name;
    int nstate; /* state doubles per channel */
    int (*check)(const sx_actuator_params *a);
    void (*reset)(const sx_actuator_params *a, double *state);
    double (*output)(const sx_actuator_params *a, const double *state, double t, double u);
    void (*commit)(const sx_actuator_params *a, double *state, double t, double u, double tau); /* NULL: stateless */
    void (*example)(sx_actuator_params *a); /* its own fields, for csrc/tests/sx_driver.c; NULL: none */
} sx_actuator_ops;

/* ------------------------------------------------------------------ law */
/* A tracking law: from [q, q'] and the reference row it fills, in sim->cur,
 * xd, e, r, v, w; the NN input x_NN [nn_in]; and the learning signal of its
 * tuning law, W' = sigma a^T - c W (held in sim->h_a, sim->h_c).
 * A law may have continuous states (nstate > 0): they sit in the controller
 * part of the state at z.off_law, output reads them from sim->state, rhs
 * gives their derivative with the inputs output held (sim->h_law) and is
 * integrated by the same RK4 step as the plant; commit (optional) is a
 * discrete update of them at the start of sx_sim_advance, before that step. */
typedef struct sx_law_ops {
    const char *name;
    int (*check)(const sx_params *p, const sx_plant_ops *plant); /* SX_E_LAW if the plant lacks its model */
    void (*output)(sx_sim *sim, const double *x, const double *ref, double *xnn);
    int (*nstate)(const sx_params *p);                            /* NULL: no states */
    void (*init)(const sx_params *p, double *xc);                  /* initial states [nstate] */
    void (*rhs)(const sx_sim *sim, const double *xc, double *xcdot);
    void (*commit)(sx_sim *sim, double *xc);                       /* NULL: none */
    const sx_signal_desc *signals;                                 /* signals it adds (sx_sample fields) */
    int nsignals;
    void (*example)(sx_params *p);                                 /* its gains, for sx_driver.c; NULL: none */
} sx_law_ops;

/* --------------------------------------------------------------- sensor */
/* A sensor: the noise n_k [nx] of the measured state y = x + n_k that the
 * controller side reads (sx_sim_output).  Its standard deviation per state
 * is sx_sensor_sigma (sigma_q, sigma_qdot, sigma_fast).  output is pure (a
 * function of the state and the sample index k); commit advances the state
 * from sample k to k+1 (the advance stage); NULL when stateless.  A kind with
 * output NULL (none) is no operation: the controller reads x itself. */
typedef struct sx_sensor_ops {
    const char *name;
    int nstate; /* state doubles per plant state */
    int (*check)(const sx_sensor_params *s, double dt);
    void (*reset)(const sx_sensor_params *s, int nj, int nx, double *state);                 /* NULL: none */
    void (*output)(const sx_sensor_params *s, int nj, int nx, const double *state, long k, double *n);
    void (*commit)(const sx_sensor_params *s, int nj, int nx, double dt, double *state, long k1); /* to k1 */
    const sx_signal_desc *signals; /* the signal y it adds */
    int nsignals;
    void (*example)(sx_sensor_params *s); /* its fields for csrc/tests/sx_driver.c; NULL: none */
} sx_sensor_ops;

/* lookups (sx_blocks.c): NULL for an unknown kind */
const sx_sensor_ops *sx_sensor_lookup(int kind);
const sx_plant_ops *sx_plant_lookup(int kind);
const sx_actuator_ops *sx_actuator_lookup(int kind);
const sx_law_ops *sx_law_lookup(int kind);

/* the reduced flexible model shared by both flexible plants (sx_plant_flexible.c):
 * the check of sx_flexible_params and the slow-loop models built from it */
int sx_flexible_check(const sx_params *p);
void sx_flexible_affine(const sx_params *p, const double *x, double *f, double *g);
void sx_flexible_lagrange(const sx_params *p, const double *x, const double *a, const double *b, double *fhat);
void sx_flexible_example(sx_params *p); /* the reduced model and the Ch. 6 gains (sx_driver.c) */

/* the fast loop of plants with a fast subsystem (sx_fast.c), Ch. 6 */
int sx_fast_check(const sx_params *p);
void sx_fast_init(sx_sim *sim);
void sx_fast_output(sx_sim *sim, const double *x);
void sx_fast_rhs(const sx_sim *sim, const double *xc, double *xcdot);
extern const sx_signal_desc sx_fast_signals[];
extern const int sx_fast_nsignals;

/* the NN compensator (sx_nn.c): sigma and output of the held NN */
void sx_comp_output(const sx_nn_params *nn, const double *V, const double *v0, int n_in, int m,
                    const double *W, const double *xnn, double *sigma, double *out);

static inline double sx_sign(double v) { return (v > 0.0) - (v < 0.0); }
static inline const sx_plant_ops *sx_plant_of(const sx_sim *s) { return (const sx_plant_ops *)s->plant_ops; }
static inline const sx_law_ops *sx_law_of(const sx_sim *s) { return (const sx_law_ops *)s->law_ops; }
static inline const sx_sensor_ops *sx_sens_of(const sx_sim *s) { return (const sx_sensor_ops *)s->sens_ops; }
static inline const sx_actuator_ops *sx_act_of(const sx_sim *s) { return (const sx_actuator_ops *)s->act_ops; }

#endif
