/* MuJoCo's closed loop in C, the peer of fbl_pin's compiled loop (bench_compiled_loop.py).
 *
 * Computed torque at every sample, tau = mj_inverse(q, v, ddq_d + kv (dq_d - v) + kp (q_d - q))
 * on a second MjData, held as qfrc_applied over one mj_step of the model's own integrator
 * (RK4, set by fbl_pin's MuJoCoPlant). All in C against the mujoco wheel's libmujoco.
 *
 * usage: mujoco_loop_driver model.mjb input.bin output.bin
 * input.bin (float64 unless noted): int64 samples, int64 nv, int64 repeats; q0, v0 (nv each);
 *   kp, kv (nv each); reference rows (samples + 1) x [q_d, dq_d, ddq_d] (3 nv each).
 * output.bin: q history (samples + 1) x nv of the last repeat.
 * stdout: the shortest wall time of one run over the repeats [s]. */
#include <mujoco/mujoco.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static void read_all(FILE* f, void* buffer, size_t bytes) {
  if (fread(buffer, 1, bytes, f) != bytes) {
    fprintf(stderr, "short input file\n");
    exit(2);
  }
}

int main(int argc, char** argv) {
  char error[1000] = "";
  mjModel* m;
  mjData *plant, *control;
  FILE* f;
  int64_t header[3];
  long samples, n, repeats, k, i, r;
  double *x0, *kp, *kv, *ref, *history, best = 1e300;
  if (argc != 4) {
    fprintf(stderr, "usage: %s model.mjb input.bin output.bin\n", argv[0]);
    return 2;
  }
  m = mj_loadModel(argv[1], NULL);
  if (!m) {
    fprintf(stderr, "cannot load %s: %s\n", argv[1], error);
    return 2;
  }
  f = fopen(argv[2], "rb");
  if (!f) return 2;
  read_all(f, header, sizeof header);
  samples = (long)header[0], n = (long)header[1], repeats = (long)header[2];
  if (n != m->nv || n != m->nq) {
    fprintf(stderr, "model has nq %d nv %d; input %ld\n", m->nq, m->nv, n);
    return 2;
  }
  x0 = malloc(sizeof(double) * 2 * n);
  kp = malloc(sizeof(double) * n);
  kv = malloc(sizeof(double) * n);
  ref = malloc(sizeof(double) * 3 * n * (samples + 1));
  history = malloc(sizeof(double) * n * (samples + 1));
  read_all(f, x0, sizeof(double) * 2 * n);
  read_all(f, kp, sizeof(double) * n);
  read_all(f, kv, sizeof(double) * n);
  read_all(f, ref, sizeof(double) * 3 * n * (samples + 1));
  fclose(f);
  plant = mj_makeData(m);
  control = mj_makeData(m);
  for (r = 0; r < repeats; ++r) {
    double start, elapsed;
    mj_resetData(m, plant);
    memcpy(plant->qpos, x0, sizeof(double) * n);
    memcpy(plant->qvel, x0 + n, sizeof(double) * n);
    start = now();
    for (k = 0;; ++k) {
      const double* row = ref + 3 * n * k;
      memcpy(history + n * k, plant->qpos, sizeof(double) * n);
      if (k == samples) break;
      for (i = 0; i < n; ++i) {
        control->qpos[i] = plant->qpos[i];
        control->qvel[i] = plant->qvel[i];
        control->qacc[i] = row[2 * n + i] + kv[i] * (row[n + i] - plant->qvel[i]) +
                           kp[i] * (row[i] - plant->qpos[i]);
      }
      mj_inverse(m, control);
      memcpy(plant->qfrc_applied, control->qfrc_inverse, sizeof(double) * n);
      mj_step(m, plant);
    }
    elapsed = now() - start;
    if (elapsed < best) best = elapsed;
  }
  f = fopen(argv[3], "wb");
  if (!f) return 2;
  fwrite(history, sizeof(double), n * (samples + 1), f);
  fclose(f);
  printf("%.9g\n", best);
  mj_deleteData(plant);
  mj_deleteData(control);
  mj_deleteModel(m);
  free(x0), free(kp), free(kv), free(ref), free(history);
  return 0;
}
