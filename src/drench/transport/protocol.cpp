#include "drench/transport/protocol.hpp"

#include <cmath>

#include "drench/version.h"

namespace drench::transport {

const char* to_string(Role r) {
  switch (r) {
    case Role::fluid: return "fluid";
    case Role::cloth: return "cloth";
    case Role::kinematic: return "kinematic";
  }
  return "unknown";
}

std::optional<Role> parse_role(const std::string& s) {
  if (s == "fluid") return Role::fluid;
  if (s == "cloth") return Role::cloth;
  if (s == "kinematic") return Role::kinematic;
  return std::nullopt;
}

bool valid_name(const std::string& s) {
  if (s.empty() || s.size() > kMaxNameLength) return false;
  for (char c : s) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                    c == '-';
    if (!ok) return false;
  }
  return true;
}

uint32_t pack_version(uint32_t major, uint32_t minor, uint32_t patch) {
  return (major & 0xffff) << 16 | (minor & 0xff) << 8 | (patch & 0xff);
}

uint32_t library_version() { return pack_version(DRENCH_VERSION_MAJOR, DRENCH_VERSION_MINOR, DRENCH_VERSION_PATCH); }

std::string version_string(uint32_t v) {
  return std::to_string(v >> 16) + "." + std::to_string((v >> 8) & 0xff) + "." + std::to_string(v & 0xff);
}

std::string check_declaration(const Declaration& d) {
  const std::string who = "participant '" + d.name + "': ";
  if (!valid_name(d.name)) return who + "field 'name' must be 1-47 of [A-Za-z0-9_-]";
  if (d.protocol_version != kProtocolVersion)
    return who + "field 'protocol_version' is " + std::to_string(d.protocol_version) + ", the daemon speaks " +
           std::to_string(kProtocolVersion);
  if (d.library_version >> 8 != library_version() >> 8)
    return who + "field 'library_version' is " + version_string(d.library_version) + ", the daemon is drench " +
           version_string(library_version()) + " (a participant needs the same major.minor: rebuild it against " +
           "this drench)";
  if (d.role != Role::fluid && d.role != Role::cloth && d.role != Role::kinematic)
    return who + "field 'role' is " + std::to_string(static_cast<uint32_t>(d.role)) + ", not fluid|cloth|kinematic";
  if (d.role == Role::fluid && !d.triangles.empty()) return who + "field 'triangles': a fluid has none";
  if (d.role != Role::fluid && d.triangles.empty()) return who + "field 'triangles': a mesh needs at least one";
  for (size_t t = 0; t < d.triangles.size(); ++t)
    for (int32_t v : d.triangles[t])
      if (v < 0 || static_cast<uint64_t>(v) >= d.points)
        return who + "field 'triangles': triangle " + std::to_string(t) + " has vertex index " + std::to_string(v) +
               ", outside [0, " + std::to_string(d.points) + ")";
  return {};
}

std::string check_state(const std::string& participant, const Declaration& d, const StateView& s,
                        uint64_t expected_window) {
  const std::string who = "participant '" + participant + "': ";
  if (s.window != expected_window)
    return who + "field 'window' is " + std::to_string(s.window) + ", expected " + std::to_string(expected_window);
  const size_t n = s.inv_mass.size();
  if (s.x0.size() != 3 * n || s.x1.size() != 3 * n)
    return who + "field 'count': " + std::to_string(s.x0.size()) + " and " + std::to_string(s.x1.size()) +
           " position values for " + std::to_string(n) + " points";
  if (d.role != Role::fluid && n != d.points)
    return who + "field 'count' is " + std::to_string(n) + ", the mesh declared " + std::to_string(d.points) +
           " vertices";
  for (size_t i = 0; i < 3 * n; ++i) {
    if (!std::isfinite(s.x0[i])) return who + "field 'x0': point " + std::to_string(i / 3) + " is not finite";
    if (!std::isfinite(s.x1[i])) return who + "field 'x1': point " + std::to_string(i / 3) + " is not finite";
  }
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(s.inv_mass[i]) || s.inv_mass[i] < 0)
      return who + "field 'inv_mass': point " + std::to_string(i) + " is negative or not finite";
  if (!s.reactions.empty() && d.role != Role::fluid) return who + "field 'reactions': only a fluid sends them";
  if (s.reactions.size() % 3 != 0 || s.reactions.size() > 3 * kMaxBoundarySamples)
    return who + "field 'reactions' has " + std::to_string(s.reactions.size()) + " values, not 3 per boundary sample";
  for (size_t i = 0; i < s.reactions.size(); ++i)
    if (!std::isfinite(s.reactions[i]))
      return who + "field 'reactions': sample " + std::to_string(i / 3) + " is not finite";
  return {};
}

}  // namespace drench::transport
