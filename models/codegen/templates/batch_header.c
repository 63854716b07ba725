
/* robot-ocp batch loops: N samples; element e of input i of sample k at
   in[i][k*in_stride[i] + e*in_step[i]], of output j at out[j][k*out_stride[j] + e*out_step[j]].
   With n_threads > 1 the samples are cut into chunks that the calling thread and
   n_threads - 1 POSIX threads claim one at a time (an atomic counter), each thread with
   its own work arrays. The caller waits only for chunks that another thread has claimed,
   so a thread that the system is slow to start costs nothing; every sample is computed
   by the same code, so the result does not depend on the thread count. */
#include <stdlib.h>
#include <string.h>
#if !defined(_WIN32) || defined(__MINGW32__)
#include <pthread.h>
#include <sched.h>
#define ROCP_THREADS 1
#endif
#define ROCP_MAX_THREADS 64
#define ROCP_MIN_CHUNK 64
#define ROCP_REDO 3 /* a vector body's "evaluate these samples on the scalar code" */
#define ROCP_NONFINITE 4 /* some output entry is NaN or inf: reported, not an error */
{vector_type}
typedef struct {
  const casadi_real* const* in;
  const long long* in_stride;
  const long long* in_step;
  casadi_real* const* out;
  const long long* out_stride;
  const long long* out_step;
  long long N, chunk, n_chunks;
  long long next, done; /* atomic */
  int flag, refs;       /* atomic */
} rocp_job;

static int rocp_claim(rocp_job* job, long long* k0, long long* k1) {
  long long c = __atomic_fetch_add(&job->next, 1, __ATOMIC_ACQ_REL);
  if (c >= job->n_chunks) return 0;
  *k0 = c * job->chunk;
  *k1 = *k0 + job->chunk < job->N ? *k0 + job->chunk : job->N;
  return 1;
}

static void rocp_done(rocp_job* job, int flag) {
  if (flag) __atomic_fetch_or(&job->flag, flag, __ATOMIC_RELAXED);
  __atomic_fetch_add(&job->done, 1, __ATOMIC_RELEASE);
}

/* ROCP_NONFINITE if an entry of outputs 0 .. n_out-1 of samples k0 .. k1-1 is NaN or inf
   (exponent bits all ones: adding one to the exponent field then carries into the sign
   bit). Integer operations only, run on each chunk while it is still in cache. */
static int rocp_scan(const rocp_job* job, const long long* out_size, int n_out, long long k0,
                     long long k1) {
  const unsigned long long exp_mask = 0x7ff0000000000000ULL, exp_one = 0x0010000000000000ULL;
  unsigned long long acc = 0, b;
  long long e, k;
  int i;
  for (i = 0; i < n_out; ++i) {
    const long long st = job->out_stride[i], sp = job->out_step[i];
    for (e = 0; e < out_size[i]; ++e) {
      const casadi_real* y = job->out[i] + e * sp;
      if (st == 1) {
        for (k = k0; k < k1; ++k) {
          memcpy(&b, y + k, sizeof b);
          acc |= (b & exp_mask) + exp_one;
        }
      } else {
        for (k = k0; k < k1; ++k) {
          memcpy(&b, y + k * st, sizeof b);
          acc |= (b & exp_mask) + exp_one;
        }
      }
    }
  }
  return (acc >> 63) ? ROCP_NONFINITE : 0;
}

static void rocp_release(rocp_job* job) {
  if (__atomic_sub_fetch(&job->refs, 1, __ATOMIC_ACQ_REL) == 0) free(job);
}

static int rocp_parallel(void* (*work)(void*), void* (*thread)(void*),
    const casadi_real* const* in, const long long* in_stride, const long long* in_step,
    casadi_real* const* out, const long long* out_stride, const long long* out_step,
    long long N, int n_threads) {
  int t, flag;
  rocp_job* job;
  if (N <= 0) return 0;
  job = (rocp_job*) malloc(sizeof(rocp_job));
  if (!job) return 2;
  if (n_threads > ROCP_MAX_THREADS) n_threads = ROCP_MAX_THREADS;
  if (n_threads < 1) n_threads = 1;
#ifndef ROCP_THREADS
  n_threads = 1;
#endif
  job->in = in;
  job->in_stride = in_stride;
  job->in_step = in_step;
  job->out = out;
  job->out_stride = out_stride;
  job->out_step = out_step;
  job->N = N;
  job->chunk = N / (8 * (long long) n_threads); /* serial too: each chunk scanned in cache */
  if (job->chunk < ROCP_MIN_CHUNK) job->chunk = ROCP_MIN_CHUNK;
  job->n_chunks = (N + job->chunk - 1) / job->chunk;
  job->next = job->done = 0;
  job->flag = 0;
  job->refs = 1;
#ifdef ROCP_THREADS
  if (job->n_chunks > 1) {
    pthread_attr_t attr;
    pthread_t th;
    pthread_attr_init(&attr);
    pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
    for (t = 1; t < n_threads; ++t) {
      __atomic_add_fetch(&job->refs, 1, __ATOMIC_ACQ_REL);
      if (pthread_create(&th, &attr, thread, job) != 0) rocp_release(job);
    }
    pthread_attr_destroy(&attr);
  }
#else
  (void) thread;
#endif
  work(job);
  while (__atomic_load_n(&job->done, __ATOMIC_ACQUIRE) < job->n_chunks) {
#ifdef ROCP_THREADS
    sched_yield();
#endif
  }
  flag = __atomic_load_n(&job->flag, __ATOMIC_ACQUIRE);
  rocp_release(job);
  return flag;
}
