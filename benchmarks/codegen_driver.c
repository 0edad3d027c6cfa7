/* Per-call cost of a generated law from a C loop (benchmarks/bench_codegen.py).
 *
 * law_config.h (written by fbl_pin.codegen.write_example) binds fbl_law() to the law.
 * The law runs over STATES precomputed pseudo-random states in turn (so the branch
 * predictor and the caches see a realistic mix); the best of REPEATS timings is printed
 * in nanoseconds per call. A volatile sink keeps the compiler from dropping the calls.
 */
#define _POSIX_C_SOURCE 200112L

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "law_config.h"

#define STATES 64
#define REPEATS 7
#define FBL_NIN (2 * FBL_NQ + 3 * FBL_NY)

static double uniform(unsigned long* seed, double low, double high) {
  *seed = *seed * 6364136223846793005UL + 1442695040888963407UL;
  return low + (high - low) * (double)(*seed >> 11) / 9007199254740992.0;
}

int main(int argc, char** argv) {
  static double states[STATES][FBL_NIN];
  double tau[FBL_NQ];
  volatile double sink = 0.0;
  unsigned long seed = 12345;
  long calls = argc > 1 ? atol(argv[1]) : 200000;
  double best = 1e30;
  int r, i;
  long k;
  for (k = 0; k < STATES; ++k)
    for (i = 0; i < FBL_NIN; ++i) states[k][i] = uniform(&seed, -2.0, 2.0);
  for (k = 0; k < STATES; ++k) states[k][FBL_NQ - 1] = uniform(&seed, 0.3, 2.8);
  for (r = 0; r < REPEATS; ++r) {
    struct timespec start, stop;
    double ns;
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (k = 0; k < calls; ++k) {
      const double* s = states[k % STATES];
      fbl_law(s, s + FBL_NQ, s + 2 * FBL_NQ, s + 2 * FBL_NQ + FBL_NY,
              s + 2 * FBL_NQ + 2 * FBL_NY, tau);
      sink += tau[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    ns = ((double)(stop.tv_sec - start.tv_sec) * 1e9 + (double)(stop.tv_nsec - start.tv_nsec)) /
         (double)calls;
    if (ns < best) best = ns;
  }
  printf("%.2f\n", best);
  return sink == 12345.678; /* never true; uses the sink */
}
