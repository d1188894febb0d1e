// The energy ledger (src/drench/energy): the energy bound of a fluid particle against free fall, percentiles
// against a known distribution, the combined ledger against exact bookkeeping (free fall conserves, injected
// energy shows as excess, emitted and removed energy are accounted), and the edge stretch of a mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "drench/energy/ledger.hpp"

namespace drench::energy {
namespace {

const Vec3 kG(0, -9.81, 0);

TEST(SpeedBound, free_fall_from_the_top_is_exactly_at_the_bound) {
  // Thrown down at v_in from y_top: |v|^2 = v_in^2 + 2 g (y_top - y) at every time.
  const double v_in = 1.5, y_top = 0.15;
  SpeedBound b(v_in, y_top, kG);
  for (double t = 0; t < 0.2; t += 0.01) {
    const Vec3 x(0.01, y_top - v_in * t - 0.5 * 9.81 * t * t, 0), v(0, -v_in - 9.81 * t, 0);
    b.add(std::vector<Vec3>{x}, std::vector<Vec3>{v});
    EXPECT_NEAR(b.ratio(x, v), 1.0, 1e-12);
  }
  EXPECT_NEAR(b.max(), 1.0, 1e-12);
  // Positive control: a particle twice as fast as the fall allows.
  b.add(std::vector<Vec3>{Vec3(0, 0.05, 0)}, std::vector<Vec3>{Vec3(0, 2 * b.bound(Vec3(0, 0.05, 0)), 0)});
  EXPECT_NEAR(b.max(), 2.0, 1e-12);
  // Above y_top the bound is v_in; without gravity it is v_in everywhere.
  EXPECT_DOUBLE_EQ(b.bound(Vec3(0, 1.0, 0)), v_in);
  EXPECT_DOUBLE_EQ(SpeedBound(4.0, 0, Vec3::Zero()).bound(Vec3(0, -5, 0)), 4.0);
}

TEST(SpeedBound, p99_is_the_largest_percentile_of_one_sample) {
  // One sample of ratios 0.001, 0.002, ..., 1.000 (bound 1 m/s in zero gravity): 99 % are at most 0.990.
  SpeedBound b(1.0, 0, Vec3::Zero());
  std::vector<Vec3> x, v;
  for (int i = 1; i <= 1000; ++i) x.push_back(Vec3::Zero()), v.push_back(Vec3(0.001 * i, 0, 0));
  b.add(x, v);
  EXPECT_NEAR(b.p99(), 0.990, 1e-12);
  EXPECT_NEAR(b.max(), 1.0, 1e-12);
  // A calmer second sample does not lower it; a faster one raises it.
  b.add(std::vector<Vec3>(10, Vec3::Zero()), std::vector<Vec3>(10, Vec3(0.1, 0, 0)));
  EXPECT_NEAR(b.p99(), 0.990, 1e-12);
  b.add(std::vector<Vec3>(10, Vec3::Zero()), std::vector<Vec3>(10, Vec3(1.5, 0, 0)));
  EXPECT_NEAR(b.p99(), 1.5, 1e-12);
  EXPECT_NEAR(b.max(), 1.5, 1e-12);
  EXPECT_EQ(b.samples(), 3);
  EXPECT_TRUE(std::isnan(SpeedBound(1, 0, kG).p99()));
  EXPECT_TRUE(SpeedBound(1, 0, kG).json()["p99"].is_null());
}

// A body of one point of mass m falling freely from rest at height y0, sampled at times t_k.
Series free_fall(double m, double y0, int samples, double dt) {
  Series s;
  for (int k = 0; k < samples; ++k) {
    const double t = k * dt, y = y0 - 0.5 * 9.81 * t * t, v = 9.81 * t;
    s.add(0.5 * m * v * v, m * 9.81 * y, 0, 0, 0, m);
    s.height_min = std::min(s.height_min, y);
  }
  return s;
}

TEST(Ledger, free_fall_has_no_excess_and_injected_energy_shows) {
  std::vector<Series> parts = {free_fall(2.0, 1.0, 20, 0.01)};
  nlohmann::json e = combine_ledger(parts, kG);
  EXPECT_NEAR(e["excess_max"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(e["excess_relative_max"].get<double>(), 0.0, 1e-12);
  EXPECT_EQ(e["samples"], 20);
  // Positive control: 0.5 J appears in sample 10 and stays.
  for (size_t k = 10; k < parts[0].kinetic.size(); ++k) parts[0].kinetic[k] += 0.5;
  e = combine_ledger(parts, kG);
  EXPECT_NEAR(e["excess_max"].get<double>(), 0.5, 1e-12);
  // Relative to what came in above the lowest height reached: 2 kg fell 0.5 * 9.81 * 0.19^2 m.
  const double drop = 0.5 * 9.81 * 0.19 * 0.19;
  EXPECT_NEAR(e["excess_relative_max"].get<double>(), 0.5 / (2.0 * 9.81 * drop), 1e-9);
}

TEST(Ledger, emitted_and_removed_energy_is_accounted) {
  // A body that holds 1 J, gains a particle of 0.3 J from an emitter at sample 2 and loses 0.1 J to a sink at
  // sample 4; a second part (a moving mesh) did 0.2 J of work on it at sample 3.
  Series fluid, mesh;
  const double held[] = {1.0, 1.0, 1.3, 1.5, 1.4};
  const double in[] = {0, 0, 0.3, 0.3, 0.3}, out[] = {0, 0, 0, 0, 0.1}, mesh_in[] = {0, 0, 0, 0.2, 0.2};
  for (int k = 0; k < 5; ++k) fluid.add(held[k], 0, 0, in[k], out[k], 1), mesh.add(0, 0, 0, mesh_in[k], 0, 0);
  const std::vector<Series> parts = {fluid, mesh};
  const nlohmann::json e = combine_ledger(parts, Vec3::Zero());
  EXPECT_NEAR(e["excess_max"].get<double>(), 0.0, 1e-12);
  EXPECT_NEAR(e["work_in"].get<double>(), 0.5, 1e-12);
  // A sink left out of the books reads as a deficit, never as an excess.
  Series leaky = fluid;
  leaky.work_out.assign(5, 0.0);
  const std::vector<Series> p2 = {leaky, mesh};
  EXPECT_NEAR(combine_ledger(p2, Vec3::Zero())["excess_max"].get<double>(), 0.0, 1e-12);
  // ... while energy the emitter's books miss is an excess.
  Series unbooked = fluid;
  unbooked.work_in.assign(5, 0.0);
  const std::vector<Series> p3 = {unbooked, mesh};
  EXPECT_NEAR(combine_ledger(p3, Vec3::Zero())["excess_max"].get<double>(), 0.3, 1e-12);
}

TEST(Ledger, samples_add_the_parts_up_window_by_window) {
  // Two free-falling bodies: every sample's total is the start's (no excess); the second body's emitter adds
  // 0.25 J at sample 3, which work_in books from then on.
  Series a = free_fall(1.0, 0.5, 6, 0.01), b = free_fall(3.0, 0.2, 6, 0.01);
  for (size_t k = 3; k < b.kinetic.size(); ++k) b.kinetic[k] += 0.25, b.work_in[k] = 0.25;
  const std::vector<Series> parts = {a, b};
  const std::vector<Sample> s = ledger_samples(parts);
  ASSERT_EQ(s.size(), 6u);
  for (size_t k = 0; k < s.size(); ++k) {
    EXPECT_NEAR(s[k].kinetic, a.kinetic[k] + b.kinetic[k], 1e-15);
    EXPECT_NEAR(s[k].excess, 0.0, 1e-12) << "sample " << k;
    EXPECT_DOUBLE_EQ(s[k].work_in, k >= 3 ? 0.25 : 0.0);
    EXPECT_DOUBLE_EQ(s[k].mass_in, 4.0);
  }
}

TEST(Ledger, json_round_trip_and_empty_parts) {
  const Series s = free_fall(1.0, 0.5, 5, 0.01);
  const Series r = Series::from_json(s.to_json());
  EXPECT_EQ(r.kinetic, s.kinetic);
  EXPECT_EQ(r.potential, s.potential);
  EXPECT_DOUBLE_EQ(r.height_min, s.height_min);
  const nlohmann::json e = combine_ledger(std::vector<Series>{Series{}}, kG);
  EXPECT_TRUE(e["excess_max"].is_null());
  EXPECT_EQ(e["samples"], 0);
}

TEST(Stretch, largest_edge_over_rest_length) {
  const std::vector<Tri> tris = {{0, 1, 2}, {1, 3, 2}};
  const auto edges = mesh_edges(tris);
  ASSERT_EQ(edges.size(), 5u);  // the shared edge once
  std::vector<Vec3> x = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), Vec3(1, 1, 0)};
  std::vector<double> rest(edges.size());
  for (size_t k = 0; k < edges.size(); ++k) rest[k] = (x[edges[k][0]] - x[edges[k][1]]).norm();
  EXPECT_DOUBLE_EQ(stretch_max(x, edges, rest), 1.0);
  x[3] = Vec3(2, 1, 0);  // edges 1-3 (rest 1) -> |(1, 1)| and 2-3 (rest 1) -> 2
  EXPECT_DOUBLE_EQ(stretch_max(x, edges, rest), 2.0);
}

}  // namespace
}  // namespace drench::energy
