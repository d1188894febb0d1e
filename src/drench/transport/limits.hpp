#pragma once
// What one session can carry, header-only so that the scene module refuses a scene the transports cannot
// run (before anything starts) without linking them.
#include <cstddef>
#include <cstdint>
#include <string>

namespace drench::transport {

inline constexpr size_t kMaxNameLength = 47;    // session and participant names
inline constexpr size_t kMaxParticipants = 16;  // shm: the control segment's participant slots
// Join, window and heartbeat deadlines (ms): 11.6 days, far from overflowing a steady_clock in ns.
inline constexpr long kMaxDeadlineMs = 1'000'000'000;
// Points one participant may publish in a window (state(n)): 2^28, 15 GB of x0, x1 and inverse masses;
// far above runtime.max_particles' default and below the wire's 32-bit point indices.
inline constexpr uint64_t kMaxPoints = uint64_t{1} << 28;
// Why a participant's state(n) is refused, "" when it is not: both links refuse the same way.
inline std::string state_size_refusal(uint64_t n) {
  if (n <= kMaxPoints) return "";
  return "state(" + std::to_string(n) + "): more points than one participant may publish (" +
         std::to_string(kMaxPoints) + ")";
}

}  // namespace drench::transport
