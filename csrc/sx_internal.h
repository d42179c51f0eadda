/* sx_internal.h -- declarations shared between the core's translation units.
 * Not installed; not part of the API. */
#ifndef SX_INTERNAL_H
#define SX_INTERNAL_H
#include "satexp.h"

/* pendulum (3.30) */
double sx_pendulum_f(const sx_params *p, const double *x);
void sx_pendulum_rhs(const sx_params *p, const double *x, const double *tau, double *xdot);

/* two-link arm (4.1), (4.25), (4.27) */
void sx_twolink_disturbance(const sx_params *p, double t, double *td);
int sx_twolink_rhs(const sx_params *p, double t, const double *x, const double *tau, double *xdot);

/* flexible link (Appendix A; Sec. 6.2) */
double sx_flex_slow_f(const sx_params *p, const double *x);
void sx_flex_slow_rhs(const sx_params *p, const double *x, const double *tau, double *xdot);
void sx_flex_fast_rhs(const sx_params *p, const double *A, const double *zeta, double input, double *zdot);
void sx_flex_xi_bar(const sx_params *p, const double *KH, double qr_dot, double tau, double *xi);

/* controllers (sx_control.c): the output stage of one sample */
void sx_ctrl_brunovsky(sx_sim *sim, const double *ref);
void sx_ctrl_lagrange(sx_sim *sim, const double *ref);
void sx_ctrl_fast(sx_sim *sim);

/* offsets into the continuous state */
#define SX_OFF_Z(s) ((s)->z.nx)
#define SX_OFF_ZH(s) ((s)->z.nx + ((s)->z.nnf_in ? 4 : 0))
#define SX_OFF_W(s) ((s)->z.nx + ((s)->z.nnf_in ? 8 : 0))
#define SX_OFF_WF(s) (SX_OFF_W(s) + (s)->z.nw)

static inline double sx_sign(double v) { return (v > 0.0) - (v < 0.0); }

#endif
