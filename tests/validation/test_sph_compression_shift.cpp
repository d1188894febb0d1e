// DFSPH's compression shift (src/solvers/sph/README.md): a compression present at a step's start, as a
// coupler leaves it when it stops fluid layers against a mesh within one window, is removed by displacing the
// particles, not by giving them velocity. A block of water squeezed to 0.9 of its rest spacing (37 % above
// rest density) in zero gravity: with the shift it relaxes towards rest density while its kinetic energy
// stays a small fraction of what the same block gets with the shift turned off (the control, which turns the
// compression into outward velocity).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "solvers/sph/solver.hpp"

namespace drench::sph {
namespace {

struct Outcome {
  double kinetic = 0, max_speed = 0, density_max = 0;
};

Outcome squeezed_block(double shift_threshold) {
  Params p;
  p.gravity = Eigen::Vector3d::Zero();
  p.shift_threshold = shift_threshold;
  Solver s(p);
  const double h = 0.9 * p.spacing;
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j)
      for (int k = 0; k < 10; ++k)
        s.add_particle(h * Eigen::Vector3d(i, j, k), Eigen::Vector3d::Zero(), s.particle_mass());
  for (int w = 0; w < 5; ++w) {
    s.begin_window(w * 0.001, 0.001);
    s.advance(0.001);
  }
  Outcome o;
  for (std::size_t i = 0; i < s.size(); ++i) {
    o.kinetic += 0.5 * s.masses()[i] * s.velocities()[i].squaredNorm();
    o.max_speed = std::max(o.max_speed, s.velocities()[i].norm());
  }
  for (double rho : s.densities()) o.density_max = std::max(o.density_max, rho);
  return o;
}

TEST(SphCompressionShift, squeezed_block_relaxes_without_a_velocity_kick) {
  const Outcome shift = squeezed_block(0.01), off = squeezed_block(100.0);
  std::printf(
      "kinetic energy after 5 ms: shift %.3g J (max speed %.3g m/s, density max %.1f), off %.3g J (%.3g m/s, "
      "%.1f)\n",
      shift.kinetic, shift.max_speed, shift.density_max, off.kinetic, off.max_speed, off.density_max);
  EXPECT_GT(off.max_speed, 0.5) << "the control must show the kick";
  EXPECT_LT(shift.kinetic, 0.1 * off.kinetic);
  EXPECT_LT(shift.max_speed, 0.3 * off.max_speed);
  EXPECT_LT(shift.density_max, 1.01 * 1000.0) << "the compression must be gone, not merely slowed";
}

}  // namespace
}  // namespace drench::sph
