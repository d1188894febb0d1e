// A column of water at rest in a container: after settling, DFSPH and PCISPH keep the mean density error below
// their tolerances and the pressure at the bottom is the hydrostatic rho g H.
//
// What the bottom pressure is: the pressure at the floor (y = 0), where the weight of the column rests, and
// H = 24 spacings is the height of the water at rest density (mass / (rho0 area)): then rho0 g H is exactly
// the weight per floor area, whatever the column's small compression. The bottom particle layer lies s / 2
// above the floor (hydrostatically rho g (H - s/2), 2 % less), so the floor pressure is taken from a
// least-squares line p(y) through the lower half of the column (away from the free surface, where the
// no-tension clamp bends the profile), extrapolated to y = 0.
//
// Why it used to be +7.6 %: the walls mirrored each particle's own pressure (p_b = p_i). A side wall's
// particles above and below x_i then push with the same pressure, so they carry none of the weight that fluid
// in their place would (fluid below is rho g (2 s) more pressed than fluid above). In an 8 x 8 column, 28 of
// 64 particles per layer touch a side wall and lose 15-28 % of their vertical support; the rest of the
// cross-section needs a steeper gradient, +7.5 % by this count, +7.6 % measured. The solver now extrapolates
// the wall pressure hydrostatically, p_b = p_i + rho0 g . (x_b - x_i) (Adami et al. 2012),
// Params::hydrostatic_walls.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "solvers/sph/solver.hpp"

namespace drench::sph {
namespace {

class SphResting : public ::testing::TestWithParam<PressureSolver> {};

TEST_P(SphResting, column_density_error_and_hydrostatic_bottom_pressure) {
  Params params;
  params.pressure_solver = GetParam();
  const bool dfsph = GetParam() == PressureSolver::dfsph;
  const double tolerance = dfsph ? params.dfsph_tolerance : params.tolerance;
  params.spacing = 0.01;
  params.viscosity = 1e-3;  // a little damping, so that the start-up waves die out within the test's time
  const double s = params.spacing, g = -params.gravity.y();
  const int layers = 24;
  const double width = 8 * s, height = layers * s;
  Solver solver(params);
  solver.set_container({Eigen::Vector3d::Zero(), Eigen::Vector3d(width, 2 * height, width)});
  solver.add_block({Eigen::Vector3d::Zero(), Eigen::Vector3d(width, height, width)});

  const double window = 0.01;
  double error_sum = 0, floor_sum = 0, slope_sum = 0, layer_sum = 0, worst_error = 0;
  int samples = 0;
  bool converged = true;
  for (int w = 0; w < 150; ++w) {
    solver.begin_window(w * window, window);
    const WindowReport r = solver.advance(window);
    ASSERT_EQ(r.particles, static_cast<std::size_t>(8 * 8 * layers));
    if (w < 100) continue;  // settling
    converged = converged && r.converged;
    worst_error = std::max(worst_error, r.density_error);
    error_sum += r.density_error;
    const auto x = solver.positions();
    const auto p = solver.pressures();
    // Least-squares line p = p_floor + slope y through the particles of the lower half.
    double n = 0, sy = 0, sp = 0, syy = 0, syp = 0;
    double y_min = x[0].y();
    for (std::size_t i = 0; i < x.size(); ++i) {
      y_min = std::min(y_min, x[i].y());
      if (x[i].y() > 0.5 * height) continue;
      n += 1, sy += x[i].y(), sp += p[i], syy += x[i].y() * x[i].y(), syp += x[i].y() * p[i];
    }
    ASSERT_GT(n, 8 * 8 * 4);
    const double slope = (n * syp - sy * sp) / (n * syy - sy * sy);
    floor_sum += (sp - slope * sy) / n;
    slope_sum += slope;
    // Bottom layer: particles within half a spacing of the lowest one (for the record).
    double sum = 0;
    int count = 0;
    for (std::size_t i = 0; i < x.size(); ++i)
      if (x[i].y() < y_min + 0.5 * s) sum += p[i], ++count;
    ASSERT_GT(count, 0);
    layer_sum += sum / count;
    ++samples;
  }
  const double mean_error = error_sum / samples;
  const double floor_pressure = floor_sum / samples, gradient = -slope_sum / samples;
  const double bottom_layer = layer_sum / samples;
  const double hydrostatic = params.density * g * height;
  RecordProperty("mean_density_error", std::to_string(mean_error));
  RecordProperty("floor_pressure_over_rho_g_H", std::to_string(floor_pressure / hydrostatic));
  std::printf(
      "mean density error %.5f (worst window %.5f, tolerance %.3f)\n"
      "floor pressure %.1f Pa, rho g H %.1f Pa: ratio %.4f; gradient / (rho g) %.4f\n"
      "bottom layer (y = s/2) mean pressure %.1f Pa, rho g (H - s/2) %.1f Pa: ratio %.4f\n",
      mean_error, worst_error, tolerance, floor_pressure, hydrostatic, floor_pressure / hydrostatic,
      gradient / (params.density * g), bottom_layer, params.density * g * (height - 0.5 * s),
      bottom_layer / (params.density * g * (height - 0.5 * s)));
  EXPECT_TRUE(converged);
  EXPECT_LT(mean_error, tolerance);
  EXPECT_NEAR(floor_pressure / hydrostatic, 1.0, 0.05);
}

INSTANTIATE_TEST_SUITE_P(Solvers, SphResting, ::testing::Values(PressureSolver::dfsph, PressureSolver::pcisph),
                         [](const auto& info) { return info.param == PressureSolver::dfsph ? "dfsph" : "pcisph"; });

}  // namespace
}  // namespace drench::sph
