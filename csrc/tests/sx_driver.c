/* sx_driver.c -- a C-only exercise of the core, for valgrind and the sanitizers,
 * and an example of the real-time use: a 1 kHz loop calling sx_sim_step.
 *
 * For every plant kind (sx_plant_lookup), with and without the NNs, with the
 * example parameters of its ops table, it runs the whole horizon twice
 * (sample by sample with sx_sim_step, and with sx_sim_run into columns),
 * checks the two agree bit for bit, and exercises the error paths.
 * Exit status 0 when every check holds.  All buffers are on the stack or
 * static-duration locals of main's frame: no malloc, no globals. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sx_internal.h" /* the kinds are found through sx_blocks.c's lookups */

#define MAXN 18001
#define MAXW 128

typedef struct { unsigned long s; } lcg; /* MSVC rand(), Appendix A srand(10000) */
static double lcg_uniform(lcg *g, double lo, double hi)
{
    g->s = (g->s * 214013UL + 2531011UL) & 0xffffffffUL;
    return ((double)((g->s >> 16) & 0x7fff) / 32767.0) * (hi - lo) + lo;
}

/* A plant's example configuration: its ops table's example (its struct, x0, a
 * controller, the actuator limits and NN sizes), with or without the NNs. */
static void defaults(sx_params *p, int plant, int nn_on)
{
    const sx_plant_ops *ops = sx_plant_lookup(plant);
    memset(p, 0, sizeof *p);
    p->plant = (sx_plant_kind)plant;
    p->dt = 1e-3;
    p->actuator.kind = SX_ACT_SATURATION;
    p->nn.emod = 1; p->bound = 1e6;
    p->nnf.n_hidden = 1;
    ops->example(p);
    p->nn.on = nn_on;
    if (ops->nfast) { p->nnf.on = nn_on; p->fast.robust = nn_on; }
}

static void reference(const sx_params *p, int nj, long k, double *ref)
{
    const double t = (double)k * p->dt;
    int j;
    for (j = 0; j < nj; j++) {
        const double ph = j == 1 ? 1.5707963267948966 : 0.0; /* q_d2 = cos t (Sec. 4.4) */
        ref[j] = sin(t + ph);
        ref[nj + j] = cos(t + ph);
        ref[2 * nj + j] = -sin(t + ph);
    }
}

static int check(int cond, const char *what, int plant, int nn)
{
    if (!cond) fprintf(stderr, "FAIL plant %d nn %d: %s\n", plant, nn, what);
    return cond ? 0 : 1;
}

/* One configuration through both paths (sx_sim_step sample by sample, sx_sim_run into columns):
 * they must agree bit for bit, and the run must end ok.  For the blocks of issues 8 and 9. */
static int both_paths(const sx_params *p, long n, double *ref, double *work, const double *V, const double *v0,
                      const double *VF, const double *vF0, double *tau_run, double *tau_step, const char *what)
{
    sx_sim sim;
    sx_sizes z;
    sx_signals sig;
    sx_sample s;
    long k, done = 0;
    int st, i, fails = 0;
    if (sx_sim_sizes(p, &z) != SX_OK || z.work_len > 1024) { fprintf(stderr, "FAIL %s: sizes\n", what); return 1; }
    for (k = 0; k < n; k++) reference(p, z.nj, k, ref + k * z.nref);
    if (sx_sim_init(&sim, p, work, 1024, V, v0, VF, vF0) != SX_OK) { fprintf(stderr, "FAIL %s: init\n", what); return 1; }
    for (k = 0; k < n; k++) {
        st = k + 1 < n ? sx_sim_step(&sim, ref + k * z.nref, &s) : sx_sim_output(&sim, ref + k * z.nref, &s);
        if (st != SX_OK) { fprintf(stderr, "FAIL %s: %s at %ld\n", what, sx_strerror(st), k); return 1; }
        for (i = 0; i < z.nj; i++) tau_step[k * z.nj + i] = s.tau[i];
    }
    memset(&sig, 0, sizeof sig);
    sig.tau = tau_run;
    fails += sx_sim_reset(&sim, NULL, NULL) != SX_OK;
    st = sx_sim_run(&sim, n, ref, &sig, &done);
    fails += st != SX_OK || done != n;
    fails += memcmp(tau_run, tau_step, sizeof(double) * (size_t)(n * z.nj)) != 0;
    if (fails) fprintf(stderr, "FAIL %s: run vs step\n", what);
    else printf("%s: %ld samples, final tau %.6f\n", what, n, tau_run[(n - 1) * z.nj]);
    return fails ? 1 : 0;
}

int main(void)
{
    static double ref[MAXN * 6], tau_run[MAXN * 2], tau_step[MAXN * 2], tcol[MAXN], wn[MAXN];
    double work[1024], V[8 * 40], v0[40], VF[9 * 20], vF0[20];
    int fails = 0, plant, nn, i;
    for (plant = 1; sx_plant_lookup(plant); plant++) {
        for (nn = 0; nn <= 1; nn++) {
            sx_params p;
            sx_sizes z;
            sx_sim sim;
            sx_signals sig;
            sx_sample s;
            lcg g = {10000UL};
            long n, k, done = 0;
            int st;
            defaults(&p, plant, nn);
            n = sx_plant_lookup(plant)->nfast ? 18001 : 20001;
            if (n > MAXN) n = MAXN;
            fails += check(sx_sim_sizes(&p, &z) == SX_OK, "sizes", plant, nn);
            fails += check(z.work_len <= 1024, "work fits", plant, nn);
            for (i = 0; i < z.nn_in * p.nn.n_hidden; i++) V[i] = lcg_uniform(&g, -1, 1);
            for (i = 0; i < p.nn.n_hidden; i++) v0[i] = lcg_uniform(&g, -15, 15);
            for (i = 0; i < 9 * 20; i++) VF[i] = lcg_uniform(&g, -1, 1);
            for (i = 0; i < 20; i++) vF0[i] = lcg_uniform(&g, -15, 15);
            for (k = 0; k < n; k++) reference(&p, z.nj, k, ref + k * z.nref);

            /* real-time style: one sx_sim_step per 1 ms sample */
            fails += check(sx_sim_init(&sim, &p, work, 1024, V, v0, VF, vF0) == SX_OK, "init", plant, nn);
            for (k = 0; k < n; k++) {
                st = k + 1 < n ? sx_sim_step(&sim, ref + k * z.nref, &s)
                               : sx_sim_output(&sim, ref + k * z.nref, &s);
                if (st != SX_OK) { fails += check(0, sx_strerror(st), plant, nn); break; }
                for (i = 0; i < z.nj; i++) tau_step[k * z.nj + i] = s.tau[i];
            }
            /* whole run into columns */
            memset(&sig, 0, sizeof sig);
            sig.tau = tau_run; sig.t = tcol; sig.nn_wnorm = wn;
            fails += check(sx_sim_reset(&sim, NULL, NULL) == SX_OK, "reset", plant, nn);
            st = sx_sim_run(&sim, n, ref, &sig, &done);
            fails += check(st == SX_OK && done == n, "run", plant, nn);
            fails += check(memcmp(tau_run, tau_step, sizeof(double) * (size_t)(n * z.nj)) == 0,
                           "step == run", plant, nn);
            fails += check(fabs(tcol[n - 1] - (double)(n - 1) * p.dt) == 0.0, "time column", plant, nn);
            fails += check(nn ? wn[n - 1] > 0.0 : wn[n - 1] == 0.0, "weights move only with NN", plant, nn);
            printf("plant %d nn %d: %ld samples, final tau %.6f, ||W|| %.6f\n", plant, nn, done,
                   tau_run[(n - 1) * z.nj], wn[n - 1]);
        }
    }
    { /* error paths */
        sx_params p;
        sx_sim sim;
        double small[4];
        defaults(&p, SX_PLANT_PENDULUM, 0);
        fails += check(sx_sim_init(&sim, &p, small, 4, V, v0, NULL, NULL) == SX_E_SIZE, "small work", 0, 0);
        p.dt = -1;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "dt<0", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.actuator.tau_min = 6;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "tau_min>=tau_max", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.nn.n_hidden = 0;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "L=0", 0, 0);
        fails += check(sx_params_check(NULL) == SX_E_NULL, "NULL", 0, 0);
        defaults(&p, SX_PLANT_FLEXIBLE, 0);
        fails += check(sx_sim_init(&sim, &p, work, 1024, V, v0, NULL, NULL) == SX_E_NULL, "flex VF", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.bound = 0.05;
        {
            sx_signals sig;
            long done = 0;
            memset(&sig, 0, sizeof sig);
            sig.tau = tau_run;
            fails += check(sx_sim_init(&sim, &p, work, 1024, V, v0, NULL, NULL) == SX_OK, "init", 0, 0);
            fails += check(sx_sim_run(&sim, 20001, ref, &sig, &done) == SX_E_DIVERGED && done > 1 && done < 20001,
                           "divergence keeps partial samples", 0, 0);
        }
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.controller.law = SX_LAW_LAGRANGE; /* the pendulum has no Lagrangian model */
        fails += check(sx_params_check(&p) == SX_E_LAW, "law needs its model", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.actuator.kind = (sx_actuator_kind)99;
        fails += check(sx_params_check(&p) == SX_E_ACTUATOR, "unknown actuator", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.sensor.kind = (sx_sensor_kind)99;
        fails += check(sx_params_check(&p) == SX_E_SENSOR, "unknown sensor", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.sensor.kind = SX_SENSOR_WHITE;
        p.sensor.sigma_qdot = -1e-3;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "sensor sigma < 0", 0, 0);
        p.sensor.sigma_qdot = NAN;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "sensor sigma NaN", 0, 0);
        defaults(&p, SX_PLANT_PENDULUM, 0);
        p.sensor.kind = SX_SENSOR_BANDLIMITED;
        p.sensor.fc = 0.5 / p.dt; /* at Nyquist */
        fails += check(sx_params_check(&p) == SX_E_PARAM, "sensor fc at Nyquist", 0, 0);
        p.sensor.fc = 0.0;
        fails += check(sx_params_check(&p) == SX_E_PARAM, "sensor fc = 0", 0, 0);
        for (i = 0; i <= 9; i++) fails += check(sx_strerror(i) != NULL && strlen(sx_strerror(i)) > 0, "strerror", 0, 0);
    }
    { /* every actuator kind (its ops table's example fields), every anti-windup scheme of every law
       * with gains of its own (the PID) on the plants without a fast subsystem */
        const long n = 5001;
        char what[64];
        sx_params p;
        int kind, aw, law, pl;
        for (kind = 1; sx_actuator_lookup(kind); kind++) {
            const sx_actuator_ops *a = sx_actuator_lookup(kind);
            defaults(&p, SX_PLANT_PENDULUM, 1);
            p.actuator.kind = (sx_actuator_kind)kind;
            if (a->example) a->example(&p.actuator);
            snprintf(what, sizeof what, "pendulum NN, actuator %s", a->name);
            fails += both_paths(&p, n, ref, work, V, v0, VF, vF0, tau_run, tau_step, what);
        }
        for (law = 1; sx_law_lookup(law); law++) {
            const sx_law_ops *lw = sx_law_lookup(law);
            if (!lw->example) continue;
            for (aw = SX_AW_NONE; aw <= SX_AW_VLPI_ZERO; aw++) { /* SX_AW_VLPI_ZERO: the last scheme */
                for (pl = 1; sx_plant_lookup(pl); pl++) {
                    if (sx_plant_lookup(pl)->nfast) continue;
                    defaults(&p, pl, 0);
                    p.controller.law = (sx_law_kind)law;
                    p.controller.antiwindup = (sx_antiwindup_kind)aw;
                    lw->example(&p);
                    snprintf(what, sizeof what, "plant %s %s, anti-windup %d", sx_plant_lookup(pl)->name, lw->name, aw);
                    fails += both_paths(&p, n, ref, work, V, v0, VF, vF0, tau_run, tau_step, what);
                }
            }
        }
        for (pl = 1; sx_plant_lookup(pl); pl++) {
            if (!sx_plant_lookup(pl)->nfast) continue;
            defaults(&p, pl, 1);
            snprintf(what, sizeof what, "plant %s, both NNs, 5 s", sx_plant_lookup(pl)->name);
            fails += both_paths(&p, n, ref, work, V, v0, VF, vF0, tau_run, tau_step, what);
        }
    }
    { /* every sensor kind (its ops table's example fields) on every plant with its NNs: step == run
       * (the band-limited state is committed in advance), and sx_sim_output is idempotent */
        const long n = 3001;
        char what[64];
        sx_params p;
        sx_sim sim;
        sx_sample a, b;
        int kind, pl;
        for (kind = 0; sx_sensor_lookup(kind); kind++) {
            const sx_sensor_ops *so = sx_sensor_lookup(kind);
            for (pl = 1; sx_plant_lookup(pl); pl++) {
                sx_sizes z;
                long k;
                defaults(&p, pl, 1);
                p.sensor.kind = (sx_sensor_kind)kind;
                if (so->example) so->example(&p.sensor);
                snprintf(what, sizeof what, "plant %s NN, sensor %s", sx_plant_lookup(pl)->name, so->name);
                fails += both_paths(&p, n, ref, work, V, v0, VF, vF0, tau_run, tau_step, what);
                fails += check(sx_sim_sizes(&p, &z) == SX_OK && z.nsens == so->nstate * z.nx, "sensor state", pl, 1);
                fails += check(sx_sim_init(&sim, &p, work, 1024, V, v0, VF, vF0) == SX_OK, "init", pl, 1);
                for (k = 0; k < 50; k++) {
                    fails += check(sx_sim_output(&sim, ref + k * z.nref, &a) == SX_OK, "output", pl, 1);
                    fails += check(sx_sim_output(&sim, ref + k * z.nref, &b) == SX_OK, "output again", pl, 1);
                    fails += check(memcmp(&a, &b, sizeof a) == 0, "sensor: output idempotent", pl, 1);
                    fails += check(sx_sim_advance(&sim) == SX_OK, "advance", pl, 1);
                }
            }
        }
        /* the Gaussian is a pure function of (seed, k, i) */
        fails += check(sx_sensor_gauss(7, 12, 1) == sx_sensor_gauss(7, 12, 1), "gauss pure", 0, 0);
        fails += check(sx_sensor_gauss(7, 12, 1) != sx_sensor_gauss(8, 12, 1), "gauss seed", 0, 0);
    }
    printf("%d failed\n", fails);
    return fails ? 1 : 0;
}
