/* mj_step_bench.c -- bare mj_step in C, the reference of bench/mujoco_loop.py: for each of
 * n_starts saved states (qpos, qvel, ctrl: states the closed loop walked through, the
 * motors at the torque it applied), a block of `steps` MuJoCo steps from that state (the
 * solver's warm start cleared, ctrl held). The mean number of contacts per step comes back
 * in *contacts. */
#include <mujoco/mujoco.h>
#include <string.h>

void rabbit_bench_mj_steps(const mjModel* m, mjData* d, const double* qpos0,
                           const double* qvel0, const double* ctrl0, long n_starts,
                           long steps, double* contacts) {
  long seen = 0;
  for (long b = 0; b < n_starts; b++) {
    memcpy(d->qpos, qpos0 + b * m->nq, sizeof(double) * m->nq);
    memcpy(d->qvel, qvel0 + b * m->nv, sizeof(double) * m->nv);
    memcpy(d->ctrl, ctrl0 + b * m->nu, sizeof(double) * m->nu);
    memset(d->qacc_warmstart, 0, sizeof(double) * m->nv);
    for (long i = 0; i < steps; i++) {
      mj_step(m, d);
      seen += d->ncon;
    }
  }
  *contacts = n_starts * steps ? (double)seen / (double)(n_starts * steps) : 0.0;
}
