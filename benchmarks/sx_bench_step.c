/* sx_bench_step.c -- the flexible link with both NNs (Sec. 6.6.1 numbers), n samples
 * through sx_sim_run with every signal column, for callgrind's instruction count
 * per sample step (benchmarks/bench_core.py runs it twice, for two n, and
 * divides the difference).  Not part of the library. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "satexp.h"
int main(int argc, char **argv)
{
    long n = argc > 1 ? atol(argv[1]) : 18001, k, done;
    static double work[2048], V[8*10], v0[10], VF[9*20], vF0[20];
    sx_params p; sx_sim sim; sx_signals sig; sx_sizes z;
    static const double AF[16] = {0, 0, 1, 0, 0, 0, 0, 1, -2238.1, 13051, 0, 0, 815.7292, -6860.2, 0, 0};
    static const double BF[4] = {0, 0, 3.249, 14.7183};
    static const double KF[4] = {-0.01085, 0.1223, 0.0047, 0.0474};
    double *ref, *buf; int i;
    unsigned long s = 10000UL;
    memset(&p, 0, sizeof p);
    p.plant = SX_PLANT_FLEXIBLE; p.controller.law = SX_LAW_BRUNOVSKY; p.dt = 1e-3;
    p.actuator.kind = SX_ACT_SATURATION; p.actuator.tau_max = 2.5; p.actuator.tau_min = -2.5; p.actuator.slope = 1;
    p.flexible.d = 0.0091; p.flexible.g = 0.4541; p.flexible.eps = 0.26;
    memcpy(p.flexible.AF, AF, sizeof AF); memcpy(p.flexible.BF, BF, sizeof BF);
    p.flexible.KffT_inv[0] = 1.0511; p.flexible.KffT_inv[3] = 0.0657;
    p.flexible.Hff_inv[0] = 0.001386; p.flexible.Hff_inv[1] = p.flexible.Hff_inv[2] = 0.002637; p.flexible.Hff_inv[3] = 0.007235;
    p.flexible.Vfr[0] = -0.042; p.flexible.Vfr[1] = 0.337; p.flexible.Bf[0] = 3.2497; p.flexible.Bf[1] = 14.7183;
    p.controller.Kv[0] = 12; p.controller.lam[0] = 1; p.controller.lam[1] = 1; p.controller.fhat = 1; p.controller.robust = 1;
    p.nn.on = 1; p.nn.emod = 1; p.nn.n_hidden = 10; p.nn.S = 35; p.nn.k = 0.6; p.bound = 1e6;
    p.fast.on = 1; memcpy(p.fast.KF, KF, sizeof KF); p.fast.robust = 1; p.fast.epsM = 0.01;
    p.nnf.on = 1; p.nnf.emod = 1; p.nnf.n_hidden = 20; p.nnf.S = 0.001; p.nnf.k = 1e-6;
    for (i = 0; i < 4; i++) { p.flexible.zeta0[i] = 0.1; p.fast.zeta_hat0[i] = -0.001; }
    p.fast.uF0 = 1.0;
    for (i = 0; i < 80; i++) { s = (s*214013UL+2531011UL)&0xffffffffUL; V[i] = ((double)((s>>16)&0x7fff)/32767.0)*2-1; }
    for (i = 0; i < 10; i++) { s = (s*214013UL+2531011UL)&0xffffffffUL; v0[i] = ((double)((s>>16)&0x7fff)/32767.0)*40-20; }
    for (i = 0; i < 180; i++) { s = (s*214013UL+2531011UL)&0xffffffffUL; VF[i] = ((double)((s>>16)&0x7fff)/32767.0)*2-1; }
    for (i = 0; i < 20; i++) { s = (s*214013UL+2531011UL)&0xffffffffUL; vF0[i] = ((double)((s>>16)&0x7fff)/32767.0)*31-15; }
    sx_sim_sizes(&p, &z);
    ref = malloc(sizeof(double) * 3 * n);
    for (k = 0; k < n; k++) { double t = k * 1e-3; ref[3*k] = sin(t); ref[3*k+1] = cos(t); ref[3*k+2] = -sin(t); }
    buf = malloc(sizeof(double) * n * 120);
    memset(&sig, 0, sizeof sig);
    { double *b = buf;
#define C(f, w) sig.f = b; b += n * (w);
      C(t,1) C(x,2) C(xd,2) C(e,2) C(r,1) C(w,1) C(v,1) C(u,1) C(tau,1) C(delta,1) C(nn_out,1) C(tau_needed,1) C(nn_wnorm,1) C(nn_W,11)
      C(zeta,4) C(zeta_hat,4) C(zeta_tilde,4) C(xi_bar,2) C(qf,2) C(qf_dot,2) C(w_F,1) C(v_F,1) C(u_F,1) C(tau_F,1) C(delta_F,1) C(nnf_out,1) C(nnf_wnorm,1) C(nnf_W,21)
    }
    sx_sim_init(&sim, &p, work, 2048, V, v0, VF, vF0);
    i = sx_sim_run(&sim, n, ref, &sig, &done);
    printf("st %d done %ld u_F %.17g\n", i, done, sig.u_F[done-1]);
    return 0;
}
