/* MuJoCo's mj_forward timed in a C loop (no Python binding). Input: the compiled model as MJB (written by
   benchmarks/native.py after flexspace.io.export.exact_inertia, so the exact paper inertias) and a text
   file "qpos (nq) qvel (nv) qfrc_applied (nv)". Prints "us <best of 5 per call>" and "qacc <values>". */
#include <mujoco/mujoco.h>

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char** argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: mj_forward MODEL.mjb STATE.txt N\n");
    return 2;
  }
  char err[1000] = "";
  mjModel* m = mj_loadModel(argv[1], NULL);
  if (!m) {
    fprintf(stderr, "%s: cannot load\n", argv[1]);
    return 2;
  }
  mjData* d = mj_makeData(m);
  FILE* f = fopen(argv[2], "r");
  int ok = f != NULL;
  for (int k = 0; ok && k < m->nq; ++k) ok = fscanf(f, "%lf", &d->qpos[k]) == 1;
  for (int k = 0; ok && k < m->nv; ++k) ok = fscanf(f, "%lf", &d->qvel[k]) == 1;
  for (int k = 0; ok && k < m->nv; ++k) ok = fscanf(f, "%lf", &d->qfrc_applied[k]) == 1;
  if (f) fclose(f);
  if (!ok) {
    fprintf(stderr, "%s: truncated state %s\n", argv[2], err);
    return 2;
  }
  long n = atol(argv[3]);
  mj_forward(m, d);
  double best = 1e300;
  for (int rep = 0; rep < 5; ++rep) {
    double t0 = now();
    for (long k = 0; k < n; ++k) mj_forward(m, d);
    double t = (now() - t0) / n;
    if (t < best) best = t;
  }
  printf("us %.6f\nqacc", best * 1e6);
  for (int k = 0; k < m->nv; ++k) printf(" %.17g", d->qacc[k]);
  printf("\n");
  mj_deleteData(d);
  mj_deleteModel(m);
  return 0;
}
