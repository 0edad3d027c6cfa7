/* The floor of fbl_pin's compiled loop: its plant's RK4 step alone (bench_compiled_loop.py).
 *
 * Compiled with a CasADi-generated Function "step" (q, v, tau, params, h) -> (q_next, v_next),
 * the specialised loop's own step (four forward dynamics and the RK4 arithmetic). It takes
 * `steps` steps from rest under a constant torque, feeding each state into the next step,
 * `repeats` times.
 *
 * usage: plant_step_driver nq steps repeats
 * stdout: the shortest wall time of one step over the repeats [s]; then the final q[0]
 * (printed so that the compiler cannot drop the work). */
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "step.h"

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char** argv) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i, k, r;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real *w, *q, *v, *q_next, *v_next, *tau, *swap, h = 1e-3, best = 1e30;
  long nq, steps, repeats;
  if (argc != 4) {
    fprintf(stderr, "usage: %s nq steps repeats\n", argv[0]);
    return 2;
  }
  nq = strtol(argv[1], NULL, 10);
  steps = strtol(argv[2], NULL, 10);
  repeats = strtol(argv[3], NULL, 10);
  step_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = malloc(sizeof(*arg) * (size_t)sz_arg);
  res = malloc(sizeof(*res) * (size_t)sz_res);
  iw = malloc(sizeof(*iw) * (size_t)(sz_iw + 1));
  w = malloc(sizeof(*w) * (size_t)(sz_w + 1));
  q = calloc((size_t)(5 * nq), sizeof(*q));
  if (!arg || !res || !iw || !w || !q) return 3;
  v = q + nq;
  q_next = v + nq;
  v_next = q_next + nq;
  tau = v_next + nq;
  for (i = 0; i < nq; ++i) tau[i] = 1.0;
  for (r = 0; r < repeats; ++r) {
    double start = now(), elapsed;
    for (i = 0; i < 2 * nq; ++i) q[i] = 0.0;
    for (k = 0; k < steps; ++k) {
      arg[0] = q;
      arg[1] = v;
      arg[2] = tau;
      arg[3] = NULL; /* the specialised step does not read its params */
      arg[4] = &h;
      res[0] = q_next;
      res[1] = v_next;
      if (step(arg, res, iw, w, 0)) return 4;
      swap = q, q = q_next, q_next = swap;
      swap = v, v = v_next, v_next = swap;
    }
    elapsed = (now() - start) / (double)steps;
    if (elapsed < best) best = elapsed;
  }
  printf("%.9e %.17g\n", best, q[0]);
  return 0;
}
