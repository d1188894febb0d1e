#pragma once
// The independent leak verifier: counts particles whose final motion in a window touches a triangle's
// final motion. It shares no code with the coupler's CCD: its own broad phase (a uniform 2D grid over the
// mesh's two widest axes), its own filters, and exact integer arithmetic (Boost.Multiprecision) for every
// pair the filters cannot clear, so a bug in the coupler cannot hide itself.
#include <cstdint>
#include <span>
#include <vector>

#include "drench/coupling/coupler.hpp"

namespace drench {

struct LeakReport {
  long leaks = 0;         // particles whose segment touches some triangle (distance exactly 0)
  long pairs_tested = 0;  // pairs whose boxes overlap
  long exact_tests = 0;   // pairs that needed exact arithmetic
  std::vector<std::pair<int, int>> leaking;  // (body, point) of each leaking particle
};

// The verifier, keeping its buffers from one call to the next: a coupler daemon or a bench verifies every
// window, and buffers allocated afresh each time were handed back to the system and faulted in again every
// window (bench-coupling: three quarters of its 8.4 K page faults per run).
class LeakVerifier {
 public:
  // bodies: as given to Coupler::couple, but with x1 = the final positions x0 + dt v' of every point.
  LeakReport verify(std::span<const BodyView> bodies);

 private:
  struct Item {
    Aabb box;
    int body, index;  // index: point for particles, triangle for meshes
  };
  struct Range {
    int u0, u1, w0, w1;
  };
  std::vector<Item> particles_, triangles_;
  std::vector<Range> tri_range_;
  std::vector<uint32_t> start_, listed_, fill_;
  std::vector<char> leaked_;
  std::vector<long> tested_, exact_;
};

// One verification with buffers of its own (LeakVerifier::verify).
LeakReport verify_no_leaks(std::span<const BodyView> bodies);

// Exact decision for one point-triangle motion: true when the point touches the closed triangle at
// some t in [0, 1]. Conservative only where the subdivision depth runs out (reported as a touch).
bool exact_point_triangle_touch(const Vec3& p0, const Vec3& a0, const Vec3& b0, const Vec3& c0,
                                const Vec3& p1, const Vec3& a1, const Vec3& b1, const Vec3& c1);

}  // namespace drench
