#pragma once
// Small fixed-size types shared by every geometry kernel.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <limits>

namespace drench {

using Vec3 = Eigen::Vector3d;
using Tri = std::array<int, 3>;  // vertex indices of one triangle

// Axis-aligned box; empty() until something is added.
struct Aabb {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = Vec3::Constant(-std::numeric_limits<double>::infinity());

  void add(const Vec3& p) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  void inflate(double r) {
    lo.array() -= r;
    hi.array() += r;
  }
  bool overlaps(const Aabb& o) const {
    return (lo.array() <= o.hi.array()).all() && (o.lo.array() <= hi.array()).all();
  }
  bool empty() const { return (lo.array() > hi.array()).any(); }
};

// Box around a point's linear motion from a to b (its swept box).
inline Aabb swept_box(const Vec3& a, const Vec3& b) {
  Aabb box;
  box.add(a);
  box.add(b);
  return box;
}

// Unit roundoff of double arithmetic (2^-53).
inline constexpr double kUnitRoundoff = std::numeric_limits<double>::epsilon() / 2;

}  // namespace drench
