#include "drench/participant.hpp"

#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <span>
#include <vector>

#include "drench/transport/link.hpp"

namespace drench {
namespace tr = transport;
namespace {

std::chrono::milliseconds env_ms(const char* var, std::chrono::milliseconds fallback) {
  const char* s = std::getenv(var);
  if (!s || !*s) return fallback;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s, &end, 10);
  // Larger values overflowed the deadline arithmetic (10^13 ms timed out at once).
  if (*end != '\0' || errno == ERANGE || v <= 0 || v > tr::kMaxDeadlineMs)
    throw Error(std::string(var) + "='" + s + "' is not an integer in [1, " +
                    std::to_string(tr::kMaxDeadlineMs) + "] (ms)",
                {});
  return std::chrono::milliseconds(v);
}

Error translate(const tr::TransportError& e) { return Error(e.what(), e.peer); }

}  // namespace

struct Participant::Impl {
  std::string name;
  std::unique_ptr<tr::ParticipantLink> link;
  tr::Welcome welcome;
  std::vector<double> inv_mass;
  bool declared = false, finalized = false, has_state = false;
  Window window{};
  size_t n = 0;
  tr::StateBuffers buffers;
  std::vector<MassChange> mass_changes;
  std::vector<Emission> emitted;
  std::vector<double> boundary;  // the last advance's boundary samples (6 per sample)
  uint32_t repeat = 0;  // the repeat the last corrections asked for
  std::span<const CorrectionRecord> last;  // the last advance's records

  template <class F>
  auto guarded(F f) {
    try {
      return f();
    } catch (const tr::TransportError& e) {
      throw translate(e);
    }
  }
};

Participant::Participant(std::string name, std::string uri) : impl_(std::make_unique<Impl>()) {
  impl_->name = std::move(name);
  if (uri.empty()) {
    const char* env = std::getenv("DRENCH_TRANSPORT");
    if (!env || !*env) throw Error("participant '" + impl_->name + "': no transport URI and DRENCH_TRANSPORT unset", {});
    uri = env;
  }
  tr::Deadlines d;
  d.join = env_ms("DRENCH_JOIN_TIMEOUT_MS", d.join);
  d.window = env_ms("DRENCH_WINDOW_TIMEOUT_MS", d.window);
  d.heartbeat = env_ms("DRENCH_HEARTBEAT_MS", d.heartbeat);
  impl_->link = impl_->guarded([&] { return tr::make_participant_link(uri, d); });
}

Participant::~Participant() {
  try {
    finalize();
  } catch (...) {
  }
}

void Participant::declare(Role role, size_t points, span<const double> inv_mass,
                          span<const std::array<int32_t, 3>> triangles, bool repeats) {
  Impl& m = *impl_;
  if (m.declared) throw Error("participant '" + m.name + "': declare() called twice", {});
  if (inv_mass.size() != points)
    throw Error("participant '" + m.name + "': field 'inv_mass' has " + std::to_string(inv_mass.size()) +
                    " values for " + std::to_string(points) + " points",
                {});
  tr::Declaration d;
  d.name = m.name;
  d.role = role == Role::fluid ? tr::Role::fluid : role == Role::cloth ? tr::Role::cloth : tr::Role::kinematic;
  d.points = points;
  d.repeats = repeats;
  d.triangles.assign(triangles.begin(), triangles.end());
  m.inv_mass.assign(inv_mass.begin(), inv_mass.end());
  m.welcome = m.guarded([&] { return m.link->join(d); });
  m.declared = true;
}

uint64_t Participant::windows() const { return impl_->welcome.windows; }
double Participant::dt() const { return impl_->welcome.dt; }

std::optional<Window> Participant::next_window() {
  Impl& m = *impl_;
  if (!m.declared) throw Error("participant '" + m.name + "': next_window() before declare()", {});
  if (m.repeat > 0) {  // the daemon asked for this window again
    m.window.iteration = m.repeat;
    m.repeat = 0;
  } else {
    auto w = m.guarded([&] { return m.link->next_window(); });
    if (!w) return std::nullopt;
    m.window = Window{w->index, w->t, w->dt, 0};
  }
  m.n = 0;
  m.has_state = false;
  m.buffers = {};
  m.mass_changes.clear();
  m.emitted.clear();
  return m.window;
}

State Participant::state(size_t n) {
  Impl& m = *impl_;
  m.buffers = m.guarded([&] { return m.link->state(n); });
  m.last = {};
  m.n = n;
  m.has_state = true;
  if (n == m.inv_mass.size()) std::memcpy(m.buffers.inv_mass.data(), m.inv_mass.data(), n * sizeof(double));
  return State{m.buffers.x0, m.buffers.x1, m.buffers.inv_mass};
}

size_t Participant::state_size() const { return impl_->n; }

span<const CorrectionRecord> Participant::advance() {
  Impl& m = *impl_;
  if (!m.has_state) throw Error("participant '" + m.name + "': advance() before state() in window " + std::to_string(m.window.index), {});
  m.has_state = false;
  auto c = m.guarded([&] {
    m.link->publish();
    return m.link->corrections();
  });
  m.repeat = m.link->repeat();
  const std::span<const double> b = m.link->boundary();
  m.boundary.assign(b.begin(), b.end());  // the link's copy goes with the next window
  static_assert(sizeof(CorrectionRecord) == sizeof(tr::WireCorrection));
  static_assert(offsetof(CorrectionRecord, kind) == offsetof(tr::WireCorrection, kind));
  static_assert(offsetof(CorrectionRecord, value) == offsetof(tr::WireCorrection, v));
  const std::span<const CorrectionRecord> got{reinterpret_cast<const CorrectionRecord*>(c.data()), c.size()};
  m.last = got;
  // Every record is checked before anything is applied: a bad one names the coupler.
  auto fail = [&](const std::string& why) {
    return Error("participant '" + m.name + "': drench-coupler sent a correction " + why, "drench-coupler");
  };
  m.mass_changes.clear();
  size_t emits = 0;
  for (const CorrectionRecord& k : got) emits += k.kind == CorrectionKind::emit;
  m.emitted.assign(emits, Emission{});
  std::vector<int> parts(emits, 0);  // per new particle: bits emit, velocity, mass
  for (const CorrectionRecord& k : got) {
    if (k.index >= m.n + emits)
      throw fail("for point " + std::to_string(k.index) + " of " + std::to_string(m.n) +
                 (emits ? " (+" + std::to_string(emits) + " new)" : std::string()));
    for (double x : k.value)
      if (!std::isfinite(x)) throw fail("with a value that is not finite for point " + std::to_string(k.index));
    const bool fresh = k.index >= m.n;
    Emission* e = fresh ? &m.emitted[k.index - m.n] : nullptr;
    auto mark = [&](int bit) {
      if (parts[k.index - m.n] & bit) throw fail("twice of one kind for new point " + std::to_string(k.index));
      parts[k.index - m.n] |= bit;
    };
    switch (k.kind) {
      case CorrectionKind::velocity:
        if (fresh) {
          mark(2);
          std::memcpy(e->velocity, k.value, sizeof e->velocity);
        }
        break;
      case CorrectionKind::mass:
        if (!(k.value[0] >= 0)) throw fail("with mass " + std::to_string(k.value[0]) + " for point " + std::to_string(k.index));
        if (fresh) {
          if (!(k.value[0] > 0)) throw fail("with mass 0 for new point " + std::to_string(k.index));
          mark(4);
          e->mass = k.value[0];
        } else {
          m.mass_changes.push_back({k.index, k.value[0]});
        }
        break;
      case CorrectionKind::emit:
        if (!fresh) throw fail("emitting at index " + std::to_string(k.index) + ", which is not a new point");
        mark(1);
        std::memcpy(e->position, k.value, sizeof e->position);
        break;
      case CorrectionKind::impulse:
        if (fresh) throw fail("with an impulse for new point " + std::to_string(k.index));
        break;
      default:
        throw fail("of unknown kind " + std::to_string(static_cast<uint32_t>(k.kind)));
    }
  }
  for (size_t i = 0; i < emits; ++i)
    if (parts[i] != 7) throw fail("for new point " + std::to_string(m.n + i) + " without its emit, velocity and mass records");
  return got;
}

size_t Participant::advance(span<double> x, span<double> v) {
  Impl& m = *impl_;
  const size_t n = m.n;
  if (x.size() < 3 * n || v.size() < 3 * n)
    throw Error("participant '" + m.name + "': advance(x, v) needs " + std::to_string(3 * n) + " values each", {});
  const double* x0 = m.buffers.x0.data();
  const double dt = m.window.dt;
  size_t touched = 0;
  for (const CorrectionRecord& k : advance()) {
    if (k.kind != CorrectionKind::velocity || k.index >= n) continue;
    ++touched;
    for (int a = 0; a < 3; ++a) {
      v[3 * k.index + a] = k.value[a];
      x[3 * k.index + a] = x0[3 * k.index + a] + dt * k.value[a];
    }
  }
  return touched;
}

bool Participant::window_complete() const { return impl_->repeat == 0; }
span<const CorrectionRecord> Participant::last_corrections() const { return impl_->last; }
span<const MassChange> Participant::mass_changes() const { return impl_->mass_changes; }
span<const Emission> Participant::emitted() const { return impl_->emitted; }
span<const double> Participant::boundary_samples() const { return impl_->boundary; }

span<double> Participant::reactions(size_t m) {
  Impl& w = *impl_;
  if (!w.has_state)
    throw Error("participant '" + w.name + "': reactions() before state() in window " +
                    std::to_string(w.window.index),
                {});
  if (6 * m != w.boundary.size())
    throw Error("participant '" + w.name + "': reactions(" + std::to_string(m) + "): the last corrections brought " +
                    std::to_string(w.boundary.size() / 6) + " boundary samples",
                {});
  const std::span<double> r = w.guarded([&] { return w.link->reactions(m); });
  return {r.data(), r.size()};
}

const char* version() { return DRENCH_VERSION_STRING; }

void Participant::finalize() {
  Impl& m = *impl_;
  if (m.finalized) return;
  m.finalized = true;
  m.link->leave();
}

}  // namespace drench
