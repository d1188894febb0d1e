#pragma once
// drench adapter API: how a solver joins a coupling session. One object per solver process.
//
//   drench::Participant p("cloth", "shm://demo");          // or "dds://0/demo"; "" = $DRENCH_TRANSPORT
//   p.declare(drench::Role::cloth, n, inv_mass, triangles); // blocks until drench-coupler accepts
//   while (auto w = p.next_window()) {                      // w->index, w->t, w->dt
//     auto s = p.state(n);                                  // write x0, x1 (n x 3 doubles), inv_mass (n)
//     ... solver sub-steps from x0 to its candidate x1 ...
//     p.advance(x, v);                                      // blocks; x = x0 + dt v', v = v' where touched
//     for (auto [i, m] : p.mass_changes()) ...              // only in scenes with wetting
//   }
//   p.finalize();
//
// Implicit coupling (scene `coupling.scheme: implicit`): a solver that can redo a window declares so
// (declare(..., repeats = true)). The daemon may then hand it the same window again: next_window() returns
// it with iteration k > 0 (preCICE's "read checkpoint"; iteration 0 is "write checkpoint"): restore the
// state you had at the window's start, redo the window with the last advance()'s impulse records
// (CorrectionKind::impulse, N s per point) as external impulses, publish again. A solver that does not
// declare repeats is coupled in one pass, as in the explicit scheme.
//
// C++17 or later. Arrays go in and out as drench::span (drench/span.hpp): a std::vector, std::array,
// std::span or {pointer, size} converts to it, and under C++20 a std::span takes it.
//
// Errors (a refused declaration, a peer that died or stopped answering, an aborted session) throw
// drench::Error, whose what() names the peer and the reason.
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "drench/export.h"
#include "drench/span.hpp"
#include "drench/version.h"

namespace drench {

enum class Role { fluid, cloth, kinematic };

struct Window {
  uint64_t index;
  double t;   // time at the window's start
  double dt;  // window length
  uint32_t iteration = 0;  // 0: the first pass (keep a checkpoint); k > 0: the k-th repeat (restore it)
  bool writes_checkpoint() const { return iteration == 0; }
  bool reads_checkpoint() const { return iteration > 0; }
};

enum class CorrectionKind : uint32_t {
  velocity = 0,  // value = the corrected velocity v' of point `index`
  mass = 1,      // value[0] = the point's new mass (kg), from wetting; a fluid particle with 0 is removed
  emit = 2,      // value = the position of a new fluid particle (a drip from a wet cloth): see emitted()
  impulse = 3,   // value = the impulse (N s) on point `index`: the input of the window's next repeat
};

// One correction of one point of this participant, as the coupler sends it. A window's list holds at most
// one record of each kind per point; in scenes with wetting, a fluid of n points may also get new
// particles with indices n, n+1, ..., each given by an emit, a velocity and a mass record.
struct CorrectionRecord {
  uint32_t index;
  CorrectionKind kind;
  double value[3];
};

// A mass change taken from the corrections: the new mass of point `index` (kg); for a fluid, 0 means
// that the particle was absorbed completely and must be removed.
struct MassChange {
  uint32_t index;
  double mass;
};

// A new fluid particle (a drip from a wet cloth): position (m), velocity (m/s) and mass (kg).
struct Emission {
  double position[3];
  double velocity[3];
  double mass;
};

// This window's state, in place in the transport's buffers (shared memory: no copy). Positions are
// #n x 3 doubles, row major; inv_mass is #n (0 = pinned or kinematic).
struct State {
  span<double> x0, x1, inv_mass;
};

// The version of the library the program runs with, "MAJOR.MINOR.PATCH" (DRENCH_VERSION_STRING in
// drench/version.h is the one it was compiled against).
DRENCH_API const char* version();

class DRENCH_API Error : public std::runtime_error {
 public:
  Error(const std::string& what, std::string peer) : std::runtime_error(what), peer_(std::move(peer)) {}
  const std::string& peer() const { return peer_; }  // who failed: "drench-coupler", a participant, or ""

 private:
  std::string peer_;
};

class DRENCH_API Participant {
 public:
  // name: as the scene names this participant; uri: "shm://SESSION" or "dds://DOMAIN/SESSION".
  // Deadlines come from DRENCH_JOIN_TIMEOUT_MS, DRENCH_WINDOW_TIMEOUT_MS, DRENCH_HEARTBEAT_MS.
  Participant(std::string name, std::string uri = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  // Declares the role, the first window's point count, inverse masses (#points; copied into every
  // window's state while the count stays the same) and, for meshes, #T x 3 triangles. repeats: this
  // solver can redo a window from its start (see Window::iteration).
  void declare(Role role, size_t points, span<const double> inv_mass,
               span<const std::array<int32_t, 3>> triangles = {}, bool repeats = false);
  uint64_t windows() const;  // windows the session runs
  double dt() const;         // window length

  // Blocks until the next window starts, or returns the current one again with a higher iteration when
  // the daemon asked for a repeat; nullopt when the session is over.
  std::optional<Window> next_window();
  // Buffers for this window's n points (n may change from one window to the next).
  State state(size_t n);
  size_t state_size() const;  // n of the last state() call in this window
  // Publishes the state, blocks until the corrections arrive and returns them (touched points only).
  span<const CorrectionRecord> advance();
  // The same, then applies the velocity records: for each touched point i, x[i] = x0[i] + dt v'[i] and
  // v[i] = v'[i]. x and v are #n x 3 doubles (the caller's arrays); returns the number of touched points.
  // Mass records are left to the caller: see mass_changes().
  size_t advance(span<double> x, span<double> v);
  // After advance: false when the daemon asked for a repeat of this window (next_window() then returns
  // it again with a higher iteration), true when the window is done.
  bool window_complete() const;
  // The last advance's records (valid until the next state() or advance()).
  span<const CorrectionRecord> last_corrections() const;
  // This window's mass records (after advance), in point order; empty without wetting. A solver sets
  // the masses (a cloth: its node masses; a fluid: its particle masses, removing those set to 0) and
  // reports them in the next window's inv_mass.
  span<const MassChange> mass_changes() const;
  // This window's new particles (after advance), for a fluid to add; empty unless the scene drips.
  span<const Emission> emitted() const;

  // The boundary-particle baseline (scene `coupling.method: boundary_particles`), for a fluid only. After
  // advance(): the meshes' boundary samples at this window's end, for the fluid to count in its density and
  // pressure during the next window (Akinci et al. 2012), #m x 6 doubles (position m, velocity m/s); empty in
  // other scenes and before the first window's corrections. Valid until the next advance().
  span<const double> boundary_samples() const;
  // With the next window's state (after state(), before advance()): #m x 3 doubles for the caller to fill
  // with the impulse (N s) the fluid put on each of the m samples boundary_samples() gave during the window;
  // the coupler returns them to the meshes. m must be boundary_samples().size() / 6 of the last advance().
  span<double> reactions(size_t m);
  // Leaves the session (also done by the destructor).
  void finalize();

 private:
  struct DRENCH_LOCAL Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace drench
