// Dam break (Martin & Moyce 1952): a column of width a and height 2 a collapses along the floor of a tank;
// the surge front Z = x / a against T = t sqrt(2 g / a) must stay within 10 % of the experiment for T <= 3.
// A 2D-like thin 3D slab (6 particles deep between two walls) keeps the particle count low; the walls are
// free-slip, so the slab behaves like the 2D flow of the experiment (the z walls exert only normal forces,
// and with the hydrostatic wall pressure they carry the weight like fluid in their place would, so the slab's
// pressure field is that of an infinitely wide column).
//
// What was wrong, and what the comparison now does:
// - The solver's walls mirrored each particle's own pressure (p_b = p_i), which leaves the side walls of the
//   slab without vertical support: the column's pressure came out 8-10 % too high (see
//   test_sph_resting_column.cpp) and pushed the surge out faster. Fixed in the solver (hydrostatic wall
//   pressure, Params::hydrostatic_walls): the lead dropped by up to 3.3 points (T = 1.2: +17.4 % -> +14.5 %).
// - The remaining lead, +10-16 % for T in 0.8..1.7, is the converged inviscid free-slip answer: it does not
//   change with resolution (a / 24 and a / 36 agree within 1 %), PCISPH tolerance (1 % and 0.1 %: 0.5 %),
//   XSPH (0 and 0.05: 1 %) or time step (cfl 0.1, max_dt 0.25 ms: 2 % slower, as XSPH then smooths 4 times
//   as often). It is an offset in time, not in speed: from T = 1.4 on the simulated front moves at the
//   experiment's dZ/dT (checked below, within 10 %), and matching equal Z gives a delay of the experiment of
//   Delta T ~ 0.15-0.2 throughout. Martin & Moyce released the column by removing a retaining plate, which
//   takes time; the experiment's t = 0 precedes the free column. As in Lethe's Martin & Moyce example
//   (chaos-polymtl/lethe, examples/multiphysics/dam-break/dam-break-2d.py, time_correction = 0.175), the
//   simulated time is shifted by that release delay, Delta T = 0.175 (taken from there, not fitted here),
//   before the comparison. The band stays 10 %; the test prints both comparisons.
// - Front: the largest x of a particle plus s / 2 (a particle stands for the cell of width s around it). At
//   this resolution the leading particles form a connected film one to two particles thick, not droplets.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "solvers/sph/solver.hpp"

namespace drench::sph {
namespace {

struct Point {
  std::string series;
  double T, Z;
};

std::vector<Point> read_experiment(const std::string& path) {
  std::vector<Point> points;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#' || line.rfind("series", 0) == 0) continue;
    std::stringstream ss(line);
    Point p;
    std::string T, Z;
    std::getline(ss, p.series, ',');
    std::getline(ss, T, ',');
    std::getline(ss, Z, ',');
    p.T = std::stod(T), p.Z = std::stod(Z);
    points.push_back(p);
  }
  return points;
}

// Z of the simulation at T by linear interpolation (T <= 0: the initial front).
double front_at(const std::vector<double>& Ts, const std::vector<double>& Zs, double T) {
  if (T <= Ts.front()) return Zs.front();
  const auto it = std::lower_bound(Ts.begin(), Ts.end(), T);
  if (it == Ts.end()) return Zs.back();
  const std::size_t k = static_cast<std::size_t>(it - Ts.begin());
  const double f = (T - Ts[k - 1]) / (Ts[k] - Ts[k - 1]);
  return Zs[k - 1] + f * (Zs[k] - Zs[k - 1]);
}

// Least-squares slope dZ/dT of points (T, Z).
double slope(const std::vector<double>& T, const std::vector<double>& Z) {
  double n = 0, st = 0, sz = 0, stt = 0, stz = 0;
  for (std::size_t i = 0; i < T.size(); ++i)
    n += 1, st += T[i], sz += Z[i], stt += T[i] * T[i], stz += T[i] * Z[i];
  return (n * stz - st * sz) / (n * stt - st * st);
}

class SphDamBreak : public ::testing::TestWithParam<PressureSolver> {};

TEST_P(SphDamBreak, surge_front_follows_martin_moyce) {
  const std::string path = DRENCH_SHARED_DATA "/dam-break-martin-moyce-1952.csv";
  if (!std::ifstream(path)) GTEST_SKIP() << "experiment data not found: " << path;
  const std::vector<Point> experiment = read_experiment(path);
  ASSERT_FALSE(experiment.empty());

  const double g = 9.81, a = 0.1;
  const double release_delay = 0.175;  // Delta T of the gate, see the top of this file
  Params params;
  params.pressure_solver = GetParam();
  params.spacing = a / 24;
  params.xsph = 0.05;
  const double s = params.spacing, depth = 6 * s;
  Solver solver(params);
  // Long enough that the front does not reach the far wall before T = 3 (Z ~ 4).
  solver.set_container({Eigen::Vector3d::Zero(), Eigen::Vector3d(6 * a, 3 * a, depth)});
  solver.add_block({Eigen::Vector3d::Zero(), Eigen::Vector3d(a, 2 * a, depth)});

  const double time_scale = std::sqrt(a / (2 * g));  // t = T * time_scale
  const double window = 0.005;
  std::vector<double> Ts{0.0}, Zs;
  const auto front = [&] {
    double x_max = 0;
    for (const auto& x : solver.positions()) x_max = std::max(x_max, x.x());
    return (x_max + 0.5 * s) / a;  // a particle stands for the cell of width s around it
  };
  Zs.push_back(front());
  for (int w = 0; Ts.back() < 3.05; ++w) {
    solver.begin_window(w * window, window);
    const WindowReport r = solver.advance(window);
    ASSERT_LT(r.max_speed, 10 * std::sqrt(2 * g * 2 * a)) << "unstable at t = " << solver.time();
    Ts.push_back(solver.time() / time_scale);
    Zs.push_back(front());
  }

  int compared = 0;
  double worst = 0, worst_raw = 0;
  std::vector<double> speed_T, speed_Z, speed_Zsim;
  std::printf("series     T      Z data  Z sim(T - %.3f)  error    [Z sim(T)  error without the delay]\n",
              release_delay);
  for (const Point& p : experiment) {
    if (p.T > 3.0) continue;
    const double Z = front_at(Ts, Zs, p.T - release_delay), Z_raw = front_at(Ts, Zs, p.T);
    std::printf("%-10s %.3f  %.3f   %.3f            %+5.1f %%  [%.3f  %+5.1f %%]\n", p.series.c_str(), p.T,
                p.Z, Z, 100 * (Z / p.Z - 1), Z_raw, 100 * (Z_raw / p.Z - 1));
    EXPECT_NEAR(Z, p.Z, 0.10 * p.Z) << p.series << " at T = " << p.T;
    worst = std::max(worst, std::abs(Z / p.Z - 1));
    worst_raw = std::max(worst_raw, std::abs(Z_raw / p.Z - 1));
    ++compared;
    if (p.T >= 1.4) speed_T.push_back(p.T), speed_Z.push_back(p.Z), speed_Zsim.push_back(Z);
  }
  EXPECT_GT(compared, 10);
  // The delay must not hide a wrong speed: the front's dZ/dT over T in [1.4, 3] agrees with the experiment's.
  ASSERT_GE(speed_T.size(), 5u);
  const double speed_data = slope(speed_T, speed_Z), speed_sim = slope(speed_T, speed_Zsim);
  std::printf(
      "worst |error| %.1f %% (without the delay %.1f %%); dZ/dT for T in [1.4, 3]: data %.3f, sim %.3f\n",
      100 * worst, 100 * worst_raw, speed_data, speed_sim);
  EXPECT_NEAR(speed_sim, speed_data, 0.10 * speed_data);
}

INSTANTIATE_TEST_SUITE_P(Solvers, SphDamBreak, ::testing::Values(PressureSolver::dfsph, PressureSolver::pcisph),
                         [](const auto& info) { return info.param == PressureSolver::dfsph ? "dfsph" : "pcisph"; });

}  // namespace
}  // namespace drench::sph
