/* sx_sensor.c -- the sensor block: measurement noise on the measured state
 * y = x + n_k that the controller side reads (our extension, issue 15 item 4;
 * the dissertation has no measurement noise, docs/fidelity.md).
 *
 *   none:         y = x (no operation; the loop is bit-identical to no sensor);
 *   white:        n_k,i = sigma_i g(seed, k, i);
 *   bandlimited:  n_{k+1},i = a n_k,i + sqrt(1 - a^2) (sigma_i g(seed, k+1, i)),
 *                 a = exp(-2 pi fc dt), n_0,i = sigma_i g(seed, 0, i): the
 *                 first-order low-pass (AR(1)) of white noise, stationary with
 *                 standard deviation sigma_i and lag-1 autocorrelation a.
 * sigma_i = sigma_q for i < nj, sigma_qdot for nj <= i < 2 nj, sigma_fast beyond.
 *
 * g is counter-based (no state, no globals): the splitmix64 finaliser of
 * (seed ^ STREAM, k, 2i) and (..., 2i+1) gives two 64-bit words, their top 53
 * bits two uniforms u = (m + 0.5) 2^-53 in (0, 1), and Box-Muller
 * sqrt(-2 log u1) cos(2 pi u2) one standard normal.  The reference engine
 * (satexp.blocks._sensor) does the same integer and IEEE operations. */
#include <math.h>
#include "sx_internal.h"

#define SX_NOISE_STREAM 0x6e6f697365ULL /* "noise": a fixed stream constant mixed into the seed */

static unsigned long long mix64(unsigned long long z)
{
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
}

static double unit(unsigned long long h) /* (0, 1): 53 bits, +1/2, exact */
{
    return ((double)(h >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

double sx_sensor_gauss(long long seed, long k, int i)
{
    const unsigned long long b = mix64(mix64((unsigned long long)seed ^ SX_NOISE_STREAM) ^ (unsigned long long)k);
    const double u1 = unit(mix64(b ^ (2ULL * (unsigned long long)i)));
    const double u2 = unit(mix64(b ^ (2ULL * (unsigned long long)i + 1ULL)));
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

static double sigma_of(const sx_sensor_params *s, int nj, int i)
{
    return i < nj ? s->sigma_q : (i < 2 * nj ? s->sigma_qdot : s->sigma_fast);
}

static int none_check(const sx_sensor_params *s, double dt)
{
    (void)dt;
    if (!isfinite(s->sigma_q) || !isfinite(s->sigma_qdot) || !isfinite(s->sigma_fast) || !isfinite(s->fc))
        return SX_E_PARAM;
    if (!(s->sigma_q >= 0.0) || !(s->sigma_qdot >= 0.0) || !(s->sigma_fast >= 0.0)) return SX_E_PARAM;
    return SX_OK;
}

const sx_sensor_ops sx_sensor_none_ops = {
    "none", 0, none_check, NULL, NULL, NULL, NULL, 0, NULL,
};

/* the signal both noisy kinds add */
static const sx_signal_desc y_signal[] = {
    {"y", SX_SRC_SAMPLE, SX_AT(y), SX_WIDTH_NX, 0, SX_COLUMN(y)},
};

/* ----------------------------------------------------------------- white */
static void white_output(const sx_sensor_params *s, int nj, int nx, const double *state, long k, double *n)
{
    int i;
    (void)state;
    for (i = 0; i < nx; i++) n[i] = sigma_of(s, nj, i) * sx_sensor_gauss(s->seed, k, i);
}

static void noisy_example(sx_sensor_params *s)
{
    s->sigma_q = 1e-3;
    s->sigma_qdot = 1e-2;
    s->sigma_fast = 1e-4;
    s->fc = 20.0;
    s->seed = 7;
}

const sx_sensor_ops sx_sensor_white_ops = {
    "white", 0, none_check, NULL, white_output, NULL, y_signal, 1, noisy_example,
};

/* ----------------------------------------------------------- bandlimited */
static int bl_check(const sx_sensor_params *s, double dt)
{
    int st = none_check(s, dt);
    if (st != SX_OK) return st;
    if (!(s->fc > 0.0) || !(s->fc < 0.5 / dt)) return SX_E_PARAM; /* below Nyquist 1/(2 dt) */
    return SX_OK;
}

static void bl_reset(const sx_sensor_params *s, int nj, int nx, double *state)
{
    white_output(s, nj, nx, state, 0, state); /* n_0: stationary */
}

static void bl_output(const sx_sensor_params *s, int nj, int nx, const double *state, long k, double *n)
{
    int i;
    (void)s;
    (void)nj;
    (void)k;
    for (i = 0; i < nx; i++) n[i] = state[i];
}

static void bl_commit(const sx_sensor_params *s, int nj, int nx, double dt, double *state, long k1)
{
    const double a = exp(-6.283185307179586 * s->fc * dt);
    const double b = sqrt(1.0 - a * a);
    int i;
    for (i = 0; i < nx; i++) state[i] = a * state[i] + b * (sigma_of(s, nj, i) * sx_sensor_gauss(s->seed, k1, i));
}

const sx_sensor_ops sx_sensor_bandlimited_ops = {
    "bandlimited", 1, bl_check, bl_reset, bl_output, bl_commit, y_signal, 1, noisy_example,
};
