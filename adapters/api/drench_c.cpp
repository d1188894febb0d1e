// The C ABI over drench::Participant: exceptions become return codes and drench_last_error().
#include <cstddef>
#include <cstring>
#include <string>

#include "drench/drench.h"
#include "drench/participant.hpp"

struct drench_participant {
  drench::Participant cpp;
};

namespace {
thread_local std::string last_error;

int fail(const std::exception& e, int code) {
  last_error = e.what();
  return code;
}

template <class F>
int guarded(F f) {
  try {
    f();
    return DRENCH_OK;
  } catch (const drench::Error& e) {
    return fail(e, e.peer().empty() ? DRENCH_ERROR : DRENCH_PEER_FAILED);
  } catch (const std::exception& e) {
    return fail(e, DRENCH_ERROR);
  }
}
}  // namespace

extern "C" {

drench_participant* drench_connect(const char* name, const char* uri) {
  drench_participant* p = nullptr;
  if (!name) {
    last_error = "drench_connect: name is NULL";
    return nullptr;
  }
  guarded([&] { p = new drench_participant{drench::Participant(name, uri ? uri : "")}; });
  return p;
}

int drench_declare(drench_participant* p, int role, uint64_t points, const double* inv_mass,
                   const int32_t* triangles, uint64_t n_triangles) {
  return drench_declare_repeating(p, role, points, inv_mass, triangles, n_triangles, 0);
}

int drench_declare_repeating(drench_participant* p, int role, uint64_t points, const double* inv_mass,
                             const int32_t* triangles, uint64_t n_triangles, int repeats) {
  if (!p || (!inv_mass && points) || (!triangles && n_triangles)) {
    last_error = "drench_declare: NULL argument";
    return DRENCH_ERROR;
  }
  if (role != DRENCH_FLUID && role != DRENCH_CLOTH && role != DRENCH_KINEMATIC) {
    last_error = "drench_declare: role " + std::to_string(role) + " is not DRENCH_FLUID|CLOTH|KINEMATIC";
    return DRENCH_ERROR;
  }
  const auto r = role == DRENCH_FLUID ? drench::Role::fluid
                 : role == DRENCH_CLOTH ? drench::Role::cloth
                                        : drench::Role::kinematic;
  return guarded([&] {
    p->cpp.declare(r, points, {inv_mass, points},
                   {reinterpret_cast<const std::array<int32_t, 3>*>(triangles), n_triangles}, repeats != 0);
  });
}

uint64_t drench_windows(const drench_participant* p) { return p ? p->cpp.windows() : 0; }
double drench_dt(const drench_participant* p) { return p ? p->cpp.dt() : 0.0; }

int drench_next_window(drench_participant* p, drench_window* w) {
  if (!p || !w) {
    last_error = "drench_next_window: NULL argument";
    return DRENCH_ERROR;
  }
  bool finished = false;
  const int rc = guarded([&] {
    const auto next = p->cpp.next_window();
    if (!next) {
      finished = true;
      return;
    }
    *w = drench_window{next->index, next->t, next->dt, next->iteration};
  });
  return rc == DRENCH_OK && finished ? DRENCH_FINISHED : rc;
}

int drench_state(drench_participant* p, uint64_t n, double** x0, double** x1, double** inv_mass) {
  if (!p || !x0 || !x1 || !inv_mass) {
    last_error = "drench_state: NULL argument";
    return DRENCH_ERROR;
  }
  return guarded([&] {
    const drench::State s = p->cpp.state(n);
    *x0 = s.x0.data();
    *x1 = s.x1.data();
    *inv_mass = s.inv_mass.data();
  });
}

int drench_advance(drench_participant* p, const drench_correction** c, uint64_t* count) {
  if (!p || !c || !count) {
    last_error = "drench_advance: NULL argument";
    return DRENCH_ERROR;
  }
  static_assert(sizeof(drench_correction) == sizeof(drench::CorrectionRecord));
  static_assert(offsetof(drench_correction, value) == offsetof(drench::CorrectionRecord, value));
  return guarded([&] {
    const auto got = p->cpp.advance();
    *c = reinterpret_cast<const drench_correction*>(got.data());
    *count = got.size();
  });
}

int drench_advance_apply(drench_participant* p, double* x, double* v, uint64_t* touched) {
  if (!p || !x || !v) {
    last_error = "drench_advance_apply: NULL argument";
    return DRENCH_ERROR;
  }
  return guarded([&] {
    // The caller's arrays hold the window's n points; the participant knows n from drench_state.
    const size_t n = p->cpp.state_size();
    const size_t k = p->cpp.advance({x, 3 * n}, {v, 3 * n});
    if (touched) *touched = k;
  });
}

int drench_mass_changes(const drench_participant* p, const drench_mass_change** changes, uint64_t* count) {
  if (!p || !changes || !count) {
    last_error = "drench_mass_changes: NULL argument";
    return DRENCH_ERROR;
  }
  static_assert(sizeof(drench_mass_change) == sizeof(drench::MassChange));
  static_assert(offsetof(drench_mass_change, mass) == offsetof(drench::MassChange, mass));
  const auto got = p->cpp.mass_changes();
  *changes = reinterpret_cast<const drench_mass_change*>(got.data());
  *count = got.size();
  return DRENCH_OK;
}

int drench_emitted(const drench_participant* p, const drench_emission** emissions, uint64_t* count) {
  if (!p || !emissions || !count) {
    last_error = "drench_emitted: NULL argument";
    return DRENCH_ERROR;
  }
  static_assert(sizeof(drench_emission) == sizeof(drench::Emission));
  static_assert(offsetof(drench_emission, velocity) == offsetof(drench::Emission, velocity));
  static_assert(offsetof(drench_emission, mass) == offsetof(drench::Emission, mass));
  const auto got = p->cpp.emitted();
  *emissions = reinterpret_cast<const drench_emission*>(got.data());
  *count = got.size();
  return DRENCH_OK;
}

int drench_boundary_samples(const drench_participant* p, const double** samples, uint64_t* count) {
  if (!p || !samples || !count) {
    last_error = "drench_boundary_samples: NULL argument";
    return DRENCH_ERROR;
  }
  const auto got = p->cpp.boundary_samples();
  *samples = got.data();
  *count = got.size() / 6;
  return DRENCH_OK;
}

int drench_reactions(drench_participant* p, uint64_t m, double** reactions) {
  if (!p || !reactions) {
    last_error = "drench_reactions: NULL argument";
    return DRENCH_ERROR;
  }
  return guarded([&] { *reactions = p->cpp.reactions(m).data(); });
}

void drench_finalize(drench_participant* p) {
  if (!p) return;
  guarded([&] { p->cpp.finalize(); });
  delete p;
}

const char* drench_last_error(void) { return last_error.c_str(); }

const char* drench_version(void) { return DRENCH_VERSION_STRING; }

}  // extern "C"
