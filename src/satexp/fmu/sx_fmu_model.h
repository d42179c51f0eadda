/*
 * sx_fmu_model.h -- what the generated sx_model.c tells the FMI wrapper.
 *
 * `satexp fmu` writes one sx_model.c per FMU: the case's resolved sx_params,
 * its first-layer weights (drawn from the seed at build time), the initial
 * second layers, the reference table (closed loop) and the variable table.
 * The wrapper (sx_fmi2.c) is the same for every FMU; it reaches the core
 * only through the public API of satexp.h.
 */
#ifndef SX_FMU_MODEL_H
#define SX_FMU_MODEL_H

#include "satexp.h"

typedef enum sxm_part {
    SXM_CLOSED_LOOP = 0, /* plant + controller + actuator; the reference inside */
    SXM_CONTROLLER = 1   /* tracking law + NN + the controller's actuator model; plant state measured */
} sxm_part;

typedef enum sxm_kind {
    SXM_OUTPUT = 0, /* a signal of the sample (index: sxm_model.output) */
    SXM_IN_X = 1,   /* measured plant state x[index] (controller) */
    SXM_IN_REF = 2, /* reference row entry ref[index] = [yd, yd', yd''] (controller) */
    SXM_PARAM = 3   /* a parameter (index: sxm_model.param) */
} sxm_kind;

typedef struct sxm_var {
    sxm_kind kind;
    int index;
    const char *name; /* FMI variable name */
    double lo;        /* parameter domain: value > lo (lo_open) or >= lo; -HUGE_VAL: any finite */
    int lo_open;
    double start;     /* inputs: the start value (x0, the first reference row) */
} sxm_var;

typedef struct sxm_model {
    sxm_part part;
    const char *guid;
    const sx_params *params;              /* as resolved by satexp at build time */
    const double *V, *v0, *VF, *vF0;      /* first layers (seeded draw) */
    const double *W0, *WF0;               /* initial second layers */
    const double *ref;                    /* closed loop: reference rows [nrows x nref] */
    long nrows;
    const sxm_var *vars;                  /* value reference = index */
    int nvars;
    double (*output)(const sx_sample *s, const sx_sim *sim, int index);
    double *(*param)(sx_params *p, int index);
} sxm_model;

extern const sxm_model sxm_the_model;

#endif /* SX_FMU_MODEL_H */
