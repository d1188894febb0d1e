/* drench adapter API, C ABI: for solvers in C, Fortran (bind(C)) or Python (ctypes). Mirrors
 * drench/participant.hpp. Every call returns DRENCH_OK (0) or a negative code; drench_last_error()
 * then says why (thread-local, valid until the next failing call). */
#ifndef DRENCH_DRENCH_H
#define DRENCH_DRENCH_H
#include <stdint.h>

#include "drench/export.h"
#include "drench/version.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct drench_participant drench_participant;

enum { DRENCH_FLUID = 0, DRENCH_CLOTH = 1, DRENCH_KINEMATIC = 2 };
enum {
  DRENCH_OK = 0,
  DRENCH_FINISHED = 1,        /* drench_next_window: the session is over */
  DRENCH_ERROR = -1,          /* bad argument or refused declaration */
  DRENCH_PEER_FAILED = -2     /* a peer died, stopped answering, or aborted the session */
};

/* iteration: 0 for a window's first pass (keep a checkpoint); k > 0 when the daemon hands a solver that
 * declared repeats the same window again (implicit coupling): restore the checkpoint, redo the window
 * with the last drench_advance's IMPULSE records as external impulses, publish again. */
typedef struct {
  uint64_t index;
  double t, dt;
  uint32_t iteration;
} drench_window;

/* drench_correction.kind */
enum {
  DRENCH_CORRECTION_VELOCITY = 0,
  DRENCH_CORRECTION_MASS = 1,
  DRENCH_CORRECTION_EMIT = 2,
  DRENCH_CORRECTION_IMPULSE = 3 /* value = the impulse (N s) on point `index`, input of the next repeat */
};

/* VELOCITY: value = the corrected velocity of point `index`. MASS (only in scenes with wetting):
 * value[0] = the point's new mass in kg; a fluid particle set to 0 is removed. EMIT (scenes that drip):
 * value = the position of a new fluid particle; a fluid of n points gets new ones at indices n, n+1, ...,
 * each with an EMIT, a VELOCITY and a MASS record. At most one record of each kind per index. */
typedef struct {
  uint32_t index;
  uint32_t kind;
  double value[3];
} drench_correction;

/* A mass change taken from this window's corrections: the new mass of point `index` (kg); a fluid particle
 * set to 0 is removed. Mirrors drench::MassChange. */
typedef struct {
  uint32_t index;
  double mass;
} drench_mass_change;

/* A new fluid particle (a drip from a wet cloth): position (m), velocity (m/s), mass (kg). Mirrors
 * drench::Emission. */
typedef struct {
  double position[3];
  double velocity[3];
  double mass;
} drench_emission;

/* uri: "shm://SESSION" or "dds://DOMAIN/SESSION"; NULL or "" = $DRENCH_TRANSPORT. NULL on failure. */
DRENCH_API drench_participant* drench_connect(const char* name, const char* uri);
/* triangles: n_triangles x 3 vertex indices (NULL for a fluid); inv_mass: points values. */
DRENCH_API int drench_declare(drench_participant* p, int role, uint64_t points, const double* inv_mass,
                              const int32_t* triangles, uint64_t n_triangles);
/* The same, for a solver that can redo a window from its start (repeats != 0; see drench_window). */
DRENCH_API int drench_declare_repeating(drench_participant* p, int role, uint64_t points, const double* inv_mass,
                                        const int32_t* triangles, uint64_t n_triangles, int repeats);
DRENCH_API uint64_t drench_windows(const drench_participant* p);
DRENCH_API double drench_dt(const drench_participant* p);
/* DRENCH_OK and *w filled, or DRENCH_FINISHED, or an error. */
DRENCH_API int drench_next_window(drench_participant* p, drench_window* w);
/* Buffers for this window's n points: x0 and x1 are n x 3 doubles, inv_mass n doubles. */
DRENCH_API int drench_state(drench_participant* p, uint64_t n, double** x0, double** x1, double** inv_mass);
/* Publishes the state and waits for the corrections (valid until the next window). */
DRENCH_API int drench_advance(drench_participant* p, const drench_correction** c, uint64_t* count);
/* The same, then x[i] = x0[i] + dt v'[i] and v[i] = v'[i] for each velocity record (n x 3 arrays);
 * *touched = their number. Mass records are left to the caller (drench_advance's list has them). */
DRENCH_API int drench_advance_apply(drench_participant* p, double* x, double* v, uint64_t* touched);
/* After drench_advance: this window's mass records in point order (empty without wetting), and its new
 * particles for a fluid to add (empty unless the scene drips); valid until the next drench_state or advance. */
DRENCH_API int drench_mass_changes(const drench_participant* p, const drench_mass_change** changes, uint64_t* count);
DRENCH_API int drench_emitted(const drench_participant* p, const drench_emission** emissions, uint64_t* count);
/* The boundary-particle baseline (scene coupling.method "boundary_particles"), a fluid only. After
 * drench_advance: the meshes' boundary samples for the next window, *count samples of 6 doubles (position,
 * velocity), valid until the next advance; none in other scenes. After the next window's drench_state: the
 * buffer of m x 3 doubles (m = that count) to fill with the impulse (N s) the fluid put on each sample.
 * Mirror Participant::boundary_samples / reactions. */
DRENCH_API int drench_boundary_samples(const drench_participant* p, const double** samples, uint64_t* count);
DRENCH_API int drench_reactions(drench_participant* p, uint64_t m, double** reactions);
/* Leaves the session and frees p. */
DRENCH_API void drench_finalize(drench_participant* p);
DRENCH_API const char* drench_last_error(void);
/* The version of the library the program runs with, "MAJOR.MINOR.PATCH" (DRENCH_VERSION_STRING is the
 * version it was compiled against). */
DRENCH_API const char* drench_version(void);

#ifdef __cplusplus
}
#endif
#endif
