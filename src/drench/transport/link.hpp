#pragma once
// The two ends of a session, as abstract links; `shm://SESSION` and `dds://DOMAIN/SESSION` implement
// them (make_participant_link / make_coupler_link pick by URI). Every blocking call watches its peer
// and throws TransportError (peer_died, timeout, aborted, refused) instead of waiting forever.
#include <memory>
#include <string>

#include "drench/transport/protocol.hpp"

namespace drench::transport {

// A solver's end. Loop: join -> { next_window -> state(n) -> (write) -> publish -> corrections } -> leave.
class ParticipantLink {
 public:
  virtual ~ParticipantLink() = default;
  // Declares the participant and blocks until the daemon accepts (Welcome) or refuses (throws `refused`).
  virtual Welcome join(const Declaration& d) = 0;
  // Blocks until the daemon announces the next window; nullopt when the session finished normally.
  virtual std::optional<WindowInfo> next_window() = 0;
  // Buffers for n points of the current window (zero-copy where the transport allows). They stay valid,
  // and keep what was written, until the next call of state() or next_window().
  virtual StateBuffers state(uint64_t n) = 0;
  // A fluid's reactions for the current window (coupling.method boundary_particles): 3m doubles, m the boundary
  // samples of the last corrections, written by the caller, published with the state. Call after state();
  // valid until the next state() or next_window(). Without a call the state carries none.
  virtual std::span<double> reactions(uint64_t m) = 0;
  // Hands the state written into state()'s buffers to the daemon for the current window.
  virtual void publish() = 0;
  // Blocks until the daemon's corrections for the published window arrive. Valid until next_window().
  virtual std::span<const WireCorrection> corrections() = 0;
  // After corrections(): the boundary samples the daemon sent with them (kBoundaryValues doubles each; empty
  // unless coupling.method is boundary_particles and this is a fluid). Valid until next_window().
  virtual std::span<const double> boundary() const = 0;
  // After corrections(): 0 when the window is done; k > 0 when the daemon asks for the window's k-th repeat
  // (only of a participant that declared `repeats`): state(), publish() and corrections() again, for the
  // same window, without next_window().
  virtual uint32_t repeat() const = 0;
  // Leaves the session; `error` (empty when all is well) tells the daemon why a participant gives up.
  virtual void leave(const std::string& error = {}) = 0;
};

// One accepted participant as the daemon sees it.
struct Member {
  Declaration declaration;
  int pid = 0;  // 0 where the transport does not know it
};

// The daemon's end.
class CouplerLink {
 public:
  virtual ~CouplerLink() = default;
  // Waits until every expected participant joined (in any order) and returns them in `expected`'s order.
  // Declarations that fail check_declaration, unknown names and duplicates are refused with a message
  // naming the participant and the field; the session goes on waiting for the right ones.
  virtual std::vector<Member> accept(const std::vector<std::string>& expected, const Welcome& w) = 0;
  // Announces window `w` to every member.
  virtual void begin_window(const WindowInfo& w) = 0;
  // Blocks until member i published the current window (or its repeat); the view is valid until
  // scatter(i, ...).
  virtual StateView gather(size_t i) = 0;
  // Sends member i its corrections for the current window; repeat > 0 asks it (it declared `repeats`) to
  // redo the window as its repeat number `repeat` and publish again. `boundary`: the boundary samples for a
  // fluid's next window (kBoundaryValues doubles each, at most kMaxBoundarySamples; only to a fluid).
  virtual void scatter(size_t i, std::span<const WireCorrection> c, uint32_t repeat = 0,
                       std::span<const double> boundary = {}) = 0;
  // Ends the session: finished (error empty) or aborted with a message every participant prints.
  virtual void finish(const std::string& error = {}) = 0;
};

struct Uri {
  enum class Scheme { shm, dds } scheme = Scheme::shm;
  std::string session;
  uint32_t domain = 0;  // dds only
};
// "shm://SESSION" or "dds://DOMAIN/SESSION" (DOMAIN an integer 0..232). Throws TransportError(bad_input).
Uri parse_uri(const std::string& uri);

std::unique_ptr<ParticipantLink> make_participant_link(const std::string& uri, const Deadlines& d = {});
std::unique_ptr<CouplerLink> make_coupler_link(const std::string& uri, const Deadlines& d = {});

// Implementations (used by the factories above).
std::unique_ptr<ParticipantLink> make_shm_participant_link(const Uri& uri, const Deadlines& d);
std::unique_ptr<CouplerLink> make_shm_coupler_link(const Uri& uri, const Deadlines& d);
std::unique_ptr<ParticipantLink> make_dds_participant_link(const Uri& uri, const Deadlines& d);
std::unique_ptr<CouplerLink> make_dds_coupler_link(const Uri& uri, const Deadlines& d);

}  // namespace drench::transport
