/*
 * sx_rt.c -- the satexp controller in a 1 kHz real-time loop (Ch. 5:
 * "suitable for real-time compensator implementation").
 *
 * Every period the loop wakes at an absolute time (clock_nanosleep,
 * TIMER_ABSTIME, CLOCK_MONOTONIC), computes the control of the sample
 * (sx_sim_output = mdlOutputs: tracking law, NN compensator, actuator) and
 * advances the loop one step (sx_sim_advance = mdlDerivatives: RK4 of the
 * plant model, the controller states and the NN tuning law).  It measures
 *
 *   lateness  = wake-up time - scheduled release time,
 *   output    = time from wake-up to the control u (the controller's latency),
 *   step      = time from wake-up to the end of the step (output + advance),
 *   step CPU  = the thread's CPU time over the step (CLOCK_THREAD_CPUTIME_ID,
 *               read just outside the step): a step that is long in wall time
 *               but not in CPU time was interrupted or preempted, not slow,
 *
 * for every step, and counts deadline misses: a step that ends after the
 * next release (release + period).  A miss is "compute" when the step alone
 * is longer than the period, "wake-up" when it is the lateness that pushed
 * the step past the deadline.
 *
 * usage: sx_rt CASEFILE [--seconds S] [--period-us P] [--json FILE]
 *              [--raw FILE] [--dump FILE] [--fifo]
 *   CASEFILE  written by `satexp rt ... --write-case FILE` (or by satexp rt itself)
 *   --raw     int64 per step: lateness, output, step, step CPU [ns] (4 columns)
 *   --dump    the samples: t, x (ny), u (nj), tau (nj) per step, doubles
 *   --fifo    ask for SCHED_FIFO (needs the privilege; reported either way)
 *
 * Built by `make realtime` (build/sx_rt).  C99 + POSIX.1-2008; no allocation
 * inside the loop (every buffer is allocated before it starts).
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <sched.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include "satexp.h"

typedef struct rt_case {
    sx_params p;
    int nref;
    long nrows;
    double *V, *v0, *VF, *vF0, *W0, *WF0, *ref;
} rt_case;

typedef struct rt_stats {
    int64_t p50, p99, p999, max, min;
    double mean;
} rt_stats;

static int64_t ns_of(const struct timespec *t) { return (int64_t)t->tv_sec * 1000000000LL + t->tv_nsec; }

static int64_t now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return ns_of(&t);
}

static int64_t cpu_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return ns_of(&t);
}

static int read_doubles(FILE *f, double **dst, int32_t n)
{
    *dst = NULL;
    if (n <= 0) return 0;
    *dst = (double *)malloc(sizeof(double) * (size_t)n);
    if (!*dst) return -1;
    return fread(*dst, sizeof(double), (size_t)n, f) == (size_t)n ? 0 : -1;
}

/* The case file: "SXCASE01", int32 sizeof(sx_params), int32 nref, int64 nrows,
 * int32 lengths of V, v0, VF, vF0, W0, WF0, then sx_params, the six arrays
 * and the reference rows [nrows x nref], native byte order. */
static int read_case(const char *path, rt_case *c, char *err, size_t errlen)
{
    FILE *f = fopen(path, "rb");
    char magic[8];
    int32_t sp, nref, n[6];
    int64_t nrows;
    int i, bad = 0;
    double **dst[6];
    memset(c, 0, sizeof *c);
    if (!f) { snprintf(err, errlen, "%s: %s", path, strerror(errno)); return -1; }
    if (fread(magic, 1, 8, f) != 8 || memcmp(magic, "SXCASE01", 8) != 0) bad = 1;
    if (!bad && (fread(&sp, 4, 1, f) != 1 || fread(&nref, 4, 1, f) != 1 || fread(&nrows, 8, 1, f) != 1 ||
                 fread(n, 4, 6, f) != 6)) bad = 1;
    if (!bad && sp != (int32_t)sizeof(sx_params)) {
        snprintf(err, errlen, "%s: written for an sx_params of %d bytes, this build has %d (rebuild both)", path,
                 (int)sp, (int)sizeof(sx_params));
        fclose(f);
        return -1;
    }
    if (!bad && fread(&c->p, sizeof c->p, 1, f) != 1) bad = 1;
    dst[0] = &c->V; dst[1] = &c->v0; dst[2] = &c->VF; dst[3] = &c->vF0; dst[4] = &c->W0; dst[5] = &c->WF0;
    for (i = 0; i < 6 && !bad; i++) bad = read_doubles(f, dst[i], n[i]) != 0;
    if (!bad && (nrows <= 0 || nref <= 0)) bad = 1;
    if (!bad) {
        c->nref = nref;
        c->nrows = (long)nrows;
        bad = read_doubles(f, &c->ref, (int32_t)(nrows * nref)) != 0;
    }
    fclose(f);
    if (bad) { snprintf(err, errlen, "%s: not a satexp case file (SXCASE01), or truncated", path); return -1; }
    return 0;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

/* nearest-rank percentile q of the sorted v[n]: the smallest value with at least q n values <= it */
static int64_t rank_of(const int64_t *v, long n, double q)
{
    long r = (long)(q * (double)n);
    if ((double)r < q * (double)n) r++;
    if (r < 1) r = 1;
    return v[r - 1];
}

/* statistics of v[n] (sorted in place) */
static rt_stats stats_of(int64_t *v, long n)
{
    rt_stats s;
    long i;
    double sum = 0.0;
    memset(&s, 0, sizeof s);
    if (n <= 0) return s;
    for (i = 0; i < n; i++) sum += (double)v[i];
    qsort(v, (size_t)n, sizeof *v, cmp_i64);
    s.p50 = rank_of(v, n, 0.5);
    s.p99 = rank_of(v, n, 0.99);
    s.p999 = rank_of(v, n, 0.999);
    s.min = v[0];
    s.max = v[n - 1];
    s.mean = sum / (double)n;
    return s;
}

static void put_stats(FILE *f, const char *name, const rt_stats *s, int last)
{
    fprintf(f, "  \"%s\": {\"p50\": %lld, \"p99\": %lld, \"p99_9\": %lld, \"max\": %lld, \"min\": %lld, "
               "\"mean\": %.1f}%s\n", name, (long long)s->p50, (long long)s->p99, (long long)s->p999,
            (long long)s->max, (long long)s->min, s->mean, last ? "" : ",");
}

int main(int argc, char **argv)
{
    rt_case c;
    sx_sim sim;
    sx_sizes z;
    double seconds = 10.0, *work = NULL, *dump = NULL;
    long period_ns = 1000000, n, k, done = 0, misses = 0, miss_compute = 0, miss_wake = 0;
    const char *json = NULL, *raw = NULL, *dumpf = NULL, *casefile = NULL;
    int fifo = 0, i, st = SX_OK, locked, fifo_ok = 0, width = 0;
    int64_t *late, *outp, *step, *cpu, *tmp, t_rel, t_wake, t_out, t_done, c0, c1, worst_late = 0;
    struct timespec rel;
    char err[512];
    rt_stats s_late, s_out, s_step, s_cpu;
    FILE *f;

    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--seconds") && i + 1 < argc) seconds = atof(argv[++i]);
        else if (!strcmp(argv[i], "--period-us") && i + 1 < argc) period_ns = 1000L * atol(argv[++i]);
        else if (!strcmp(argv[i], "--json") && i + 1 < argc) json = argv[++i];
        else if (!strcmp(argv[i], "--raw") && i + 1 < argc) raw = argv[++i];
        else if (!strcmp(argv[i], "--dump") && i + 1 < argc) dumpf = argv[++i];
        else if (!strcmp(argv[i], "--fifo")) fifo = 1;
        else if (argv[i][0] != '-' && !casefile) casefile = argv[i];
        else {
            fprintf(stderr, "sx_rt: unknown argument %s\nusage: sx_rt CASEFILE [--seconds S] [--period-us P] "
                            "[--json FILE] [--raw FILE] [--dump FILE] [--fifo]\n", argv[i]);
            return 2;
        }
    }
    if (!casefile) { fprintf(stderr, "sx_rt: usage: sx_rt CASEFILE [--seconds S] ...\n"); return 2; }
    if (!(seconds > 0.0) || period_ns <= 0) { fprintf(stderr, "sx_rt: --seconds and --period-us must be > 0\n"); return 2; }
    if (read_case(casefile, &c, err, sizeof err) != 0) { fprintf(stderr, "sx_rt: %s\n", err); return 2; }
    n = (long)(seconds * 1e9 / (double)period_ns + 0.5);
    if (n > c.nrows) n = c.nrows;
    if ((st = sx_sim_sizes(&c.p, &z)) != SX_OK || z.nref != c.nref) {
        fprintf(stderr, "sx_rt: %s: %s\n", casefile, st != SX_OK ? sx_strerror(st) : "reference width mismatch");
        return 2;
    }
    work = (double *)calloc((size_t)z.work_len, sizeof(double));
    late = (int64_t *)calloc((size_t)n, sizeof(int64_t));
    outp = (int64_t *)calloc((size_t)n, sizeof(int64_t));
    step = (int64_t *)calloc((size_t)n, sizeof(int64_t));
    cpu = (int64_t *)calloc((size_t)n, sizeof(int64_t));
    tmp = (int64_t *)calloc((size_t)n, sizeof(int64_t));
    width = 1 + z.ny + 2 * z.nj;
    if (dumpf) dump = (double *)calloc((size_t)n * (size_t)width, sizeof(double));
    if (!work || !late || !outp || !step || !cpu || !tmp || (dumpf && !dump)) { fprintf(stderr, "sx_rt: out of memory\n"); return 1; }
    st = sx_sim_init(&sim, &c.p, work, z.work_len, c.V, c.v0, c.VF, c.vF0);
    if (st == SX_OK) st = sx_sim_reset(&sim, c.W0, z.nfast ? c.WF0 : NULL);
    if (st != SX_OK) { fprintf(stderr, "sx_rt: sx_sim_init: %s\n", sx_strerror(st)); return 1; }

    locked = mlockall(MCL_CURRENT | MCL_FUTURE) == 0;
    if (fifo) {
        struct sched_param sp;
        memset(&sp, 0, sizeof sp);
        sp.sched_priority = 80;
        fifo_ok = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
        if (!fifo_ok) fprintf(stderr, "sx_rt: SCHED_FIFO refused (%s); running as SCHED_OTHER\n", strerror(errno));
    }
    /* touch every buffer once, so that no page fault lands inside the loop */
    for (k = 0; k < n; k++) late[k] = outp[k] = step[k] = cpu[k] = tmp[k] = 0;
    if (dump) memset(dump, 0, sizeof(double) * (size_t)n * (size_t)width);

    clock_gettime(CLOCK_MONOTONIC, &rel);
    t_rel = ns_of(&rel) + 2 * period_ns;
    for (k = 0; k < n; k++) {
        rel.tv_sec = (time_t)(t_rel / 1000000000LL);
        rel.tv_nsec = (long)(t_rel % 1000000000LL);
        while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &rel, NULL) == EINTR) {
        }
        c0 = cpu_ns();
        t_wake = now_ns();
        st = sx_sim_output(&sim, c.ref + (size_t)k * (size_t)c.nref, NULL);
        t_out = now_ns();
        if (st == SX_OK && k + 1 < n) st = sx_sim_advance(&sim);
        t_done = now_ns();
        c1 = cpu_ns();
        cpu[k] = c1 - c0;
        late[k] = t_wake - t_rel;
        outp[k] = t_out - t_wake;
        step[k] = t_done - t_wake;
        if (late[k] > worst_late) worst_late = late[k];
        if (t_done > t_rel + period_ns) {
            misses++;
            if (step[k] > period_ns) miss_compute++; else miss_wake++;
        }
        if (dump) {
            const sx_sample *s = sx_sim_sample(&sim);
            double *row = dump + (size_t)k * (size_t)width;
            row[0] = s->t;
            for (i = 0; i < z.ny; i++) row[1 + i] = s->x[i];
            for (i = 0; i < z.nj; i++) row[1 + z.ny + i] = s->u[i];
            for (i = 0; i < z.nj; i++) row[1 + z.ny + z.nj + i] = s->tau[i];
        }
        done = k + 1;
        if (st != SX_OK) break;
        t_rel += period_ns;
    }
    if (raw && (f = fopen(raw, "wb")) != NULL) {
        for (k = 0; k < done; k++) {
            int64_t r4[4];
            r4[0] = late[k]; r4[1] = outp[k]; r4[2] = step[k]; r4[3] = cpu[k];
            fwrite(r4, sizeof(int64_t), 4, f);
        }
        fclose(f);
    }
    if (dump && (f = fopen(dumpf, "wb")) != NULL) {
        fwrite(dump, sizeof(double), (size_t)done * (size_t)width, f);
        fclose(f);
    }
    memcpy(tmp, late, sizeof(int64_t) * (size_t)done); s_late = stats_of(tmp, done);
    memcpy(tmp, outp, sizeof(int64_t) * (size_t)done); s_out = stats_of(tmp, done);
    memcpy(tmp, step, sizeof(int64_t) * (size_t)done); s_step = stats_of(tmp, done);
    memcpy(tmp, cpu, sizeof(int64_t) * (size_t)done); s_cpu = stats_of(tmp, done);

    printf("sx_rt: %ld steps of %ld us (%.3f s), %s%s\n", done, period_ns / 1000, (double)done * (double)period_ns * 1e-9,
           fifo_ok ? "SCHED_FIFO" : "SCHED_OTHER", locked ? ", memory locked" : ", memory not locked");
    printf("  step time   p50 %7.2f us  p99 %7.2f us  p99.9 %7.2f us  max %8.2f us\n", s_step.p50 * 1e-3,
           s_step.p99 * 1e-3, s_step.p999 * 1e-3, s_step.max * 1e-3);
    printf("  step CPU    p50 %7.2f us  p99 %7.2f us  p99.9 %7.2f us  max %8.2f us (thread CPU time)\n",
           s_cpu.p50 * 1e-3, s_cpu.p99 * 1e-3, s_cpu.p999 * 1e-3, s_cpu.max * 1e-3);
    printf("  output (u)  p50 %7.2f us  p99 %7.2f us  p99.9 %7.2f us  max %8.2f us\n", s_out.p50 * 1e-3,
           s_out.p99 * 1e-3, s_out.p999 * 1e-3, s_out.max * 1e-3);
    printf("  lateness    p50 %7.2f us  p99 %7.2f us  p99.9 %7.2f us  max %8.2f us (worst wake-up)\n",
           s_late.p50 * 1e-3, s_late.p99 * 1e-3, s_late.p999 * 1e-3, s_late.max * 1e-3);
    printf("  deadline misses (%ld us): %ld  (compute: %ld, wake-up: %ld)%s\n", period_ns / 1000, misses,
           miss_compute, miss_wake, st == SX_OK ? "" : "  [stopped: the loop diverged]");
    if (json && (f = fopen(json, "w")) != NULL) {
        fprintf(f, "{\n  \"format\": \"satexp-rt/1\",\n  \"period_ns\": %ld,\n  \"steps\": %ld,\n", period_ns, done);
        fprintf(f, "  \"seconds\": %.6f,\n  \"status\": \"%s\",\n  \"message\": \"%s\",\n",
                (double)done * (double)period_ns * 1e-9, st == SX_OK ? "ok" : "diverged",
                st == SX_OK ? "" : sx_strerror(st));
        fprintf(f, "  \"scheduler\": \"%s\",\n  \"memory_locked\": %s,\n", fifo_ok ? "SCHED_FIFO" : "SCHED_OTHER",
                locked ? "true" : "false");
        put_stats(f, "step_ns", &s_step, 0);
        put_stats(f, "step_cpu_ns", &s_cpu, 0);
        put_stats(f, "output_ns", &s_out, 0);
        put_stats(f, "lateness_ns", &s_late, 0);
        fprintf(f, "  \"worst_lateness_ns\": %lld,\n  \"deadline_misses\": %ld,\n  \"misses_compute\": %ld,\n"
                   "  \"misses_wakeup\": %ld\n}\n", (long long)worst_late, misses, miss_compute, miss_wake);
        fclose(f);
    }
    free(work); free(late); free(outp); free(step); free(cpu); free(tmp); free(dump);
    free(c.V); free(c.v0); free(c.VF); free(c.vF0); free(c.W0); free(c.WF0); free(c.ref);
    return st == SX_OK ? 0 : 1;
}
