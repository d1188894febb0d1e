#include "drench/scene/solver_kind.hpp"

#include <cstdio>
#include <stdexcept>

namespace drench::scene {

std::span<const SolverKind> solver_kinds() {
  static const SolverKind kinds[] = {sph_kind(), cloth_kind(), mesh_kind(), external_kind()};
  return kinds;
}

const SolverKind& solver_kind(const std::string& solver) {
  for (const SolverKind& k : solver_kinds())
    if (solver == k.solver) return k;
  throw std::logic_error("no solver kind '" + solver + "'");  // read_participant checked the name
}

void Geometry::add(const Vec3& p, const std::string& key) {
  box.add(p);
  if (!(p.cwiseAbs().maxCoeff() <= reach)) {
    reach = p.cwiseAbs().maxCoeff();
    reach_key = key;
  }
}

std::string participant_key(size_t i) {
  return "participants[" + std::to_string(i) + "]";
}

std::string approx(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

bool in_range(double x) {
  return x >= 1 / kMaxMagnitude && x <= kMaxMagnitude;
}

}  // namespace drench::scene
