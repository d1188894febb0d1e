/* drench-solverdummy-c NAME [URI]: the smallest mesh participant, in C. A static square plate of two
 * triangles at y = 0 (kinematic: inverse mass 0), 0.2 m wide. It declares that it can repeat a window, so
 * in a scene with coupling.scheme "implicit" the daemon hands it windows again (w.iteration > 0): a solver
 * would restore its checkpoint and redo the window with the IMPULSE records it got; a static plate has
 * nothing to restore and publishes the same state. (The C++ dummy, a fluid, shows the one-pass path.) */
#include <drench/drench.h>
#include <stdio.h>
#include <string.h>

int main(int argc, char** argv) {
  const char* name = argc > 1 ? argv[1] : "plate";
  const char* uri = argc > 2 ? argv[2] : NULL;
  if (strcmp(name, "--version") == 0) {
    printf("drench-solverdummy-c, built with drench " DRENCH_VERSION_STRING ", running libdrench %s\n",
           drench_version());
    return 0;
  }
  const double corners[4][3] = {{-0.1, 0, -0.1}, {0.1, 0, -0.1}, {0.1, 0, 0.1}, {-0.1, 0, 0.1}};
  const int32_t triangles[6] = {0, 2, 1, 0, 3, 2};
  const double inv_mass[4] = {0, 0, 0, 0};
  drench_participant* p = drench_connect(name, uri);
  if (!p || drench_declare_repeating(p, DRENCH_KINEMATIC, 4, inv_mass, triangles, 2, 1) != DRENCH_OK) {
    fprintf(stderr, "%s: %s\n", name, drench_last_error());
    drench_finalize(p);
    return 3;
  }
  drench_window w;
  int rc;
  unsigned long long windows = 0, repeats = 0;
  while ((rc = drench_next_window(p, &w)) == DRENCH_OK) {
    if (w.iteration > 0)
      ++repeats; /* restore the checkpoint here; the impulses are the last drench_advance's records */
    else
      ++windows; /* write the checkpoint here */
    double *x0, *x1, *w_unused;
    if (drench_state(p, 4, &x0, &x1, &w_unused) != DRENCH_OK) break;
    for (int i = 0; i < 4; ++i)
      for (int a = 0; a < 3; ++a) x0[3 * i + a] = x1[3 * i + a] = corners[i][a];
    const drench_correction* c;
    uint64_t count;
    if ((rc = drench_advance(p, &c, &count)) != DRENCH_OK) break; /* a static plate ignores corrections */
  }
  if (rc != DRENCH_FINISHED) {
    fprintf(stderr, "%s: %s\n", name, drench_last_error());
    drench_finalize(p);
    return 3;
  }
  drench_finalize(p);
  printf("%s: done after %llu windows and %llu repeats\n", name, windows, repeats);
  return 0;
}
