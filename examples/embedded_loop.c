/* embedded_loop.c -- closed-loop walking of RABBIT in C alone (generated library + libm).
 *
 *   python -m rabbit.gait export --gait paper > paper.txt
 *   ./build/embedded_loop paper.txt --steps 10 --target 1.05
 *
 * Starts on the periodic orbit of the gait, walks N steps with the FLBS controller at
 * dt = 1 ms (RK4, 1 substep, eps = 0.1, paper Table 1 gains, u re-initialized at every
 * impact), locates every impact to ~1e-12 s, and once per step moves the torso angle of
 * the gait toward the target speed by a damped, clipped Newton step on the speed map
 * (walker.h). Prints one line per step:
 *
 *   step  t_impact [s]  step_length [m]  speed [m/s] (walked)  F [m/s] (speed map of the
 *   gait walked in that step)  torso [rad] (its torso angle at impact)
 *
 * Options: --steps N (10), --target V [m/s] (the gait's own speed), --damping D (0.5),
 * --max-torso-step R [rad] (0.02), --dt S [s] (0.001). Exit status 0 when all N steps
 * were walked, 1 on a fall, 2 on bad arguments or input.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "walker.h"

static walker robot; /* ~84 KB of work arrays: static, not on the stack */

static int usage(const char* prog) {
  fprintf(stderr,
          "usage: %s GAIT_FILE [--steps N] [--target V] [--damping D]"
          " [--max-torso-step R] [--dt S]\n"
          "  GAIT_FILE: the degree M, then the 4 x (M+1) coefficients row by row\n"
          "  (python -m rabbit.gait export --gait paper > paper.txt)\n",
          prog);
  return 2;
}

static int number(const char* s, double* v) {
  char* end;
  *v = strtod(s, &end);
  return end != s && *end == '\0';
}

int main(int argc, char** argv) {
  walker_config cfg;
  walker_record rec;
  double beta[WALKER_N_BETA], v, target = 0.0;
  long steps = 10, n;
  int M, rc, i;
  FILE* in;
  const char* path = NULL;

  walker_default_config(&cfg, 0.0);
  for (i = 1; i < argc; ++i) {
    if (argv[i][0] != '-' || strcmp(argv[i], "-") == 0) {
      if (path != NULL) return usage(argv[0]);
      path = argv[i];
      continue;
    }
    if (i + 1 >= argc || !number(argv[i + 1], &v)) return usage(argv[0]);
    if (strcmp(argv[i], "--steps") == 0 && v >= 1)
      steps = (long)v;
    else if (strcmp(argv[i], "--target") == 0 && v > 0)
      target = v;
    else if (strcmp(argv[i], "--damping") == 0 && v >= 0 && v <= 1)
      cfg.damping = v;
    else if (strcmp(argv[i], "--max-torso-step") == 0 && v >= 0)
      cfg.max_torso_step = v;
    else if (strcmp(argv[i], "--dt") == 0 && v > 0)
      cfg.dt = v;
    else
      return usage(argv[0]);
    ++i;
  }
  if (path == NULL) return usage(argv[0]);
  in = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
  if (in == NULL) {
    perror(path);
    return 2;
  }
  rc = walker_read_gait(in, &M, beta);
  if (in != stdin) fclose(in);
  if (rc != 0) {
    fprintf(stderr, "%s: not a gait file (M, then 4 x (M+1) numbers)\n", path);
    return 2;
  }
  cfg.target = target;
  rc = walker_init(&robot, &cfg, M, beta);
  if (rc != WALKER_OK) {
    fprintf(stderr, "%s: cannot start (M = %d): %s\n", path, M, walker_strerror(rc));
    return rc == WALKER_ERR_DEGREE || rc == WALKER_ERR_GAIT ? 2 : 1;
  }
  printf("# rabbit embedded loop (model %s): M = %d, dt = %g s, eps = %g, target %.6f m/s,"
         " damping %g, max torso step %g rad\n",
         RABBIT_MODEL_NAME, M, cfg.dt, cfg.eps, robot.cfg.target, cfg.damping,
         cfg.max_torso_step);
  printf("# start on the orbit: F = %.9f m/s, torso %.6f rad, step length %.6f m\n", robot.F,
         robot.beta_c[0], robot.beta_c[1]);
  printf("# step t_impact step_length speed F torso\n");
  for (n = 0; n < steps; ++n) {
    rc = walker_walk_step(&robot, &rec);
    if (rc != WALKER_IMPACT) {
      fprintf(stderr, "fall at t = %.6f s in step %d: %s\n", robot.t, robot.step,
              walker_strerror(rc));
      return 1;
    }
    printf("%d %.17g %.17g %.17g %.17g %.17g\n", rec.index, rec.t_impact, rec.step_length,
           rec.speed, rec.F, rec.torso);
  }
  return 0;
}
