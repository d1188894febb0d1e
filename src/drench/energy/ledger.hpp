#pragma once
// The energy ledger (DESIGN §1 "Energy"): contact may only take kinetic energy out or give back the bounded
// elastic energy of eq. 4. Every process measures what it holds per window; drench run adds the parts up and
// compares the total with what came in (emitters, moving meshes). See README.md in this folder.
#include <array>
#include <limits>
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench::energy {

// Height of x against gravity g: -g·x / |g| (m); 0 for every x when g = 0.
double height(const Vec3& x, const Vec3& g);

// ½ m |v|² + m |g| height(x) of one point (J).
double mechanical(const Vec3& x, const Vec3& v, double m, const Vec3& g);

struct PointEnergy {
  double kinetic = 0;                                           // Σ ½ m |v|² (J)
  double potential = 0;                                         // Σ m |g| height(x) (J), datum height 0
  double mass = 0;                                              // Σ m (kg)
  double height_min = std::numeric_limits<double>::infinity();  // lowest height of a point (m)
  double total() const { return kinetic + potential; }
};
// x, v, m: #N positions, velocities, masses.
PointEnergy point_energy(std::span<const Vec3> x, std::span<const Vec3> v, std::span<const double> m,
                         const Vec3& g);

// The energy bound of a fluid particle: the speed it can have at height y when it started at most at y_top
// with at most v_in, and only gravity did work: sqrt(v_in² + 2|g| max(y_top − y, 0)). Accumulates the ratio
// |v| / bound over the particles of every sample (a window or a frame): the largest ratio, and the largest
// 99th percentile of one sample (as ../shared/data/peer-splishsplash reports it, frame by frame).
class SpeedBound {
 public:
  SpeedBound(double v_in, double y_top, const Vec3& g) : v_in_(v_in), y_top_(y_top), g_(g) {}
  double bound(const Vec3& x) const;
  double ratio(const Vec3& x, const Vec3& v) const;
  // One sample: #N positions and velocities.
  void add(std::span<const Vec3> x, std::span<const Vec3> v);
  double max() const { return max_; }
  // The largest over the samples of the sample's 99th percentile (the ratio that 99 % of its particles do
  // not exceed); NaN before any sample with particles.
  double p99() const { return p99_; }
  long samples() const { return samples_; }
  // {"max", "p99", "v_in", "y_top", "samples"}; null for figures without samples.
  nlohmann::json json() const;

 private:
  double v_in_, y_top_;
  Vec3 g_;
  double max_ = 0, p99_ = std::numeric_limits<double>::quiet_NaN();
  long samples_ = 0;
  std::vector<double> scratch_;
};

// Edges of a triangle mesh, each once (i < j): #E pairs of vertex indices.
std::vector<std::array<int, 2>> mesh_edges(std::span<const Tri> triangles);
// The largest |x_i − x_j| / rest_ij over the edges; rest: #E rest lengths (> 0).
double stretch_max(std::span<const Vec3> x, std::span<const std::array<int, 2>> edges,
                   std::span<const double> rest);

// One participant's part of the ledger, one entry per sample: index 0 is the state before the first window,
// index k + 1 the state after window k. Every series is optional (an empty vector is all zeros).
struct Series {
  std::vector<double> kinetic, potential, elastic;  // J; potential with datum height 0
  std::vector<double>
      work_in;  // J, cumulative: energy brought in up to this sample (emitters, moving meshes)
  std::vector<double> work_out;  // J, cumulative: energy taken out by sinks (kill plane, absorption)
  std::vector<double> mass_in;   // kg, cumulative: the mass that ever was in the body up to this sample
  double height_min = std::numeric_limits<double>::infinity();  // lowest height any of its mass reached (m)
  static Series from_json(const nlohmann::json& j);  // as to_json writes it; missing keys are empty
  nlohmann::json to_json() const;
  // Appends one sample; work_in / work_out / mass_in are the cumulative figures at it.
  void add(double kinetic, double potential, double elastic, double work_in, double work_out, double mass_in);
};

// The parts added up, one entry per sample: energies (J), what came in and went out since sample 0 (J), the
// mass that ever was in (kg), and excess = total − total₀ − work_in + work_out (J).
struct Sample {
  double kinetic = 0, potential = 0, elastic = 0, work_in = 0, work_out = 0, mass_in = 0, excess = 0;
  double total() const { return kinetic + potential + elastic; }
};
std::vector<Sample> ledger_samples(std::span<const Series> parts);

// Adds every part up sample by sample (ledger_samples) and returns the `energy` block of summary.json (DESIGN
// §5): kinetic, potential, elastic (the last sample's totals, potential above the lowest height any mass
// reached), work_in (J), excess_max = max over samples of total − total₀ − work_in + work_out (J; ≤ 0 when no
// energy entered), excess_relative_max (excess_max / the energy that came in, measured above that lowest
// height; null when none came in), and samples. Speed and stretch figures are the callers' to add.
nlohmann::json combine_ledger(std::span<const Series> parts, const Vec3& g);
// The same from samples = ledger_samples(parts) already at hand.
nlohmann::json combine_ledger(std::span<const Series> parts, std::span<const Sample> samples, const Vec3& g);

}  // namespace drench::energy
