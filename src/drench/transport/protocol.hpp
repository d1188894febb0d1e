#pragma once
// What a participant and the coupling daemon exchange, independent of the transport that carries it.
// One session = one daemon + the participants its scene names. Per window k (lockstep):
//   daemon: announce WindowInfo{k, t, dt}            participant: write x0, x1, w for window k, publish
//   daemon: gather every state, couple, scatter        participant: wait for its corrections, apply them
// Implicit coupling: a participant that declared `repeats` may get its corrections with a repeat request
// (ParticipantLink::repeat() > 0): it restores its state from the window's start, redoes the window with
// the impulses it was sent, publishes again and waits for corrections again, until one comes without.
// The daemon ends the session with `finished` (after the last window) or `aborted` (with a message).
#include <array>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "drench/transport/limits.hpp"

namespace drench::transport {

// 2: corrections carry a kind (mass changes); 3: repeats; 4: declarations carry the library version;
// 5: boundary samples to fluids with their corrections, and the fluids' reactions back with their state
// (coupling.method boundary_particles)
inline constexpr uint32_t kProtocolVersion = 5;

// The drench version a participant's library is (DRENCH_VERSION_* of drench/version.h), packed as
// major << 16 | minor << 8 | patch. The daemon accepts the same major.minor (0.x: a minor version may change
// what the library does, as drenchConfigVersion.cmake's SameMinorVersion says).
uint32_t library_version();
uint32_t pack_version(uint32_t major, uint32_t minor, uint32_t patch);
std::string version_string(uint32_t packed);  // "MAJOR.MINOR.PATCH"

enum class Role : uint32_t { fluid = 1, cloth = 2, kinematic = 3 };
const char* to_string(Role r);
std::optional<Role> parse_role(const std::string& s);  // "fluid" | "cloth" | "kinematic"

// A participant introduces itself once: its name (as the scene names it), its role and, for meshes,
// the triangles (fixed for the session). Point counts and inverse masses travel with every window.
struct Declaration {
  std::string name;
  Role role = Role::fluid;
  uint32_t protocol_version = kProtocolVersion;
  uint32_t library_version = transport::library_version();
  uint64_t points = 0;                     // point count of the first window (may change later)
  bool repeats = false;  // can restore its state from a window's start and redo the window (implicit coupling)
  std::vector<std::array<int32_t, 3>> triangles;  // #T vertex indices; empty for a fluid
};

// The daemon's answer to a declaration.
struct Welcome {
  uint64_t windows = 0;  // windows the session will run
  double t0 = 0;         // time at the start of window 0
  double dt = 0;         // window length
};

struct WindowInfo {
  uint64_t index = 0;
  double t = 0;   // time at the window's start
  double dt = 0;  // window length
  uint32_t iteration = 0;  // 0: the window's first pass; k > 0: its k-th repeat (see ParticipantLink::repeat)
};

// What one correction record says about point `index` of a participant.
enum class CorrectionKind : uint32_t {
  velocity = 0,  // v = the corrected velocity v' (the point ends the window at x0 + dt v')
  mass = 1,      // v[0] = the point's new mass (kg), from wetting; for a fluid, 0 = remove the particle
  emit = 2,      // v = the position of a new fluid particle (a drip from a wet cloth), see below
  impulse = 3,   // v = the impulse (N s) the coupler puts on the point: sent with a repeat request, the input
                 // of the repeated window, and with the window's last corrections (not to be applied then)
};
// One correction as it travels on the wire. A window's list holds at most one record of each kind per
// point. A fluid of n points may get E new particles (E <= kMaxEmitsPerWindow): indices n .. n+E-1, each
// with an emit, a velocity and a mass record.
struct WireCorrection {
  uint32_t index;
  uint32_t kind;  // CorrectionKind
  double v[3];
};
static_assert(sizeof(WireCorrection) == 32);
inline constexpr uint64_t kMaxCorrectionsPerPoint = 2;
inline constexpr uint64_t kMaxEmitsPerWindow = 1024;
// Records a window's list may hold for a participant whose arrays hold `capacity` points.
constexpr uint64_t max_corrections(uint64_t capacity) { return kMaxCorrectionsPerPoint * capacity + 3 * kMaxEmitsPerWindow; }

// The boundary-particle baseline (scene `coupling.method: boundary_particles`): with a fluid's corrections of
// window k the daemon sends the M boundary samples of the meshes at the end of window k (= the start of
// window k+1), kBoundaryValues doubles each (position m, velocity m/s); with its state of window k+1 the fluid
// sends back, for each sample it was sent, the impulse (N s, 3 doubles) it put on the sample during the
// window. Both are empty in scenes of the impulse method and for participants that are not fluids.
inline constexpr uint64_t kBoundaryValues = 6;
inline constexpr uint64_t kMaxBoundarySamples = uint64_t(1) << 17;

// One participant's state for a window, as the daemon reads it. Positions are #N x 3 doubles, row major.
struct StateView {
  uint64_t window = 0;
  std::span<const double> x0;        // 3N
  std::span<const double> x1;        // 3N
  std::span<const double> inv_mass;  // N
  std::span<const double> reactions;  // 3M: a fluid's impulses on the M boundary samples it was sent (or empty)
};

// What a participant writes into (in place on shared memory): 3N, 3N and N doubles.
struct StateBuffers {
  std::span<double> x0, x1, inv_mass;
};

// Why a transport call failed. `peer` names the process at fault ("drench-coupler", a participant name)
// or is empty when the caller itself did something wrong.
struct TransportError : std::runtime_error {
  enum class Kind { refused, peer_died, timeout, aborted, bad_input, system };
  TransportError(Kind k, std::string peer_name, const std::string& what)
      : std::runtime_error(what), kind(k), peer(std::move(peer_name)) {}
  Kind kind;
  std::string peer;
};

using Clock = std::chrono::steady_clock;

// How long to wait for a peer before calling it dead or unresponsive.
struct Deadlines {
  std::chrono::milliseconds join{10'000};     // daemon: wait for every participant; participant: for the daemon
  std::chrono::milliseconds window{30'000};   // one window's answer (a peer that stops answering)
  std::chrono::milliseconds heartbeat{1'000}; // a peer whose heartbeat is older than this is dead
  // When set, blocking calls end with TransportError{aborted} once *cancel becomes non-zero (a signal
  // handler's flag): checked at least every 20 ms while waiting.
  const volatile std::sig_atomic_t* cancel = nullptr;
};

// Checks a declaration against the protocol: name, version, triangle indices in [0, points).
// Returns an empty string when valid, else a message naming the participant and the field.
std::string check_declaration(const Declaration& d);
// Checks one window's state: counts agree, every position finite, inverse masses finite and >= 0,
// and (for meshes) the point count equals the declared one. Empty string when valid.
std::string check_state(const std::string& participant, const Declaration& d, const StateView& s,
                        uint64_t expected_window);
// Names allowed for sessions and participants: 1..47 of [A-Za-z0-9_-] (no path characters).
bool valid_name(const std::string& s);

}  // namespace drench::transport
