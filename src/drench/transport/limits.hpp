#pragma once
// What one session can carry, header-only so that the scene module refuses a scene the transports cannot
// run (before anything starts) without linking them.
#include <cstddef>

namespace drench::transport {

inline constexpr size_t kMaxNameLength = 47;    // session and participant names
inline constexpr size_t kMaxParticipants = 16;  // shm: the control segment's participant slots
// Join, window and heartbeat deadlines (ms): 11.6 days, far from overflowing a steady_clock in ns.
inline constexpr long kMaxDeadlineMs = 1'000'000'000;

}  // namespace drench::transport
