// RunStats' summary figures: a figure with no value is null (nothing touched the mesh), a measured one is
// the measurement, and the worst window wins.
#include <gtest/gtest.h>

#include <limits>

#include "drench/coupling/run_stats.hpp"

namespace drench {
namespace {

CouplingResult window(double min_distance, double tangential_before, double tangential_after) {
  CouplingResult r;
  r.stats.min_distance = min_distance;
  r.stats.tangential_before = tangential_before;
  r.stats.tangential_after = tangential_after;
  return r;
}

TEST(RunStats, figures_without_a_value_are_null) {
  RunStats s;
  s.add(window(std::numeric_limits<double>::infinity(), 0, 0), 1e-3, 0);
  const nlohmann::json j = s.json(0.002);
  EXPECT_TRUE(j["min_distance_over_thickness"].is_null()) << j.dump();
  EXPECT_TRUE(j["noslip_residual"].is_null()) << j.dump();
}

TEST(RunStats, measured_figures_are_the_worst_window) {
  RunStats s;
  s.add(window(std::numeric_limits<double>::infinity(), 0, 0), 1e-3, 0);
  s.add(window(0.0015, 2.0, 0.5), 1e-3, 0);
  s.add(window(0.0030, 2.0, 0.5), 1e-3, 1);
  const nlohmann::json j = s.json(0.002);
  EXPECT_DOUBLE_EQ(j["min_distance_over_thickness"].get<double>(), 0.75);
  EXPECT_DOUBLE_EQ(j["noslip_residual"].get<double>(), 0.25);
  EXPECT_EQ(j["leaks"].get<long>(), 1);
}

}  // namespace
}  // namespace drench
