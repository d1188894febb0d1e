// drench-bench-sph: the SPH pressure solvers (DFSPH, the default, and PCISPH) side by side.
// 1. A block of water collapsing in a container (a 3D dam break): one Markdown row per solver and particle
//    count: particles, sub-steps, ms per step (median, p90), ms per simulated ms, iterations (mean, max;
//    DFSPH: constant-density, then divergence-free), mean relative density error (mean, max over steps),
//    steps not converged.
// 2. The jet onto a floor of boundary particles (tests/validation/test_sph_jet_floor.cpp, the scene of
//    ../shared/data/peer-splishsplash/README.md): ms per 1 ms window, r = |v| / sqrt(1.5^2 + 2 g max(0.15 -
//    y, 0)) max and p99 (largest per-window p99) over 0.08-0.18 s (the impact) and over the whole run.
//   drench-bench-sph [--particles N ...] [--time T] [--window DT] [--jet-time T] [--dfsph-tolerance E]
//                    [--header]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "solvers/sph/solver.hpp"

namespace {

using drench::sph::Block;
using drench::sph::Container;
using drench::sph::Params;
using drench::sph::PressureSolver;
using drench::sph::Solver;

double dfsph_tolerance = Params{}.dfsph_tolerance;  // --dfsph-tolerance

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

const char* name(PressureSolver s) { return s == PressureSolver::dfsph ? "DFSPH" : "PCISPH"; }

void dam_break(PressureSolver kind, int particles, double duration, double window) {
  Params params;  // defaults: spacing 5 mm, water
  params.pressure_solver = kind;
  params.dfsph_tolerance = dfsph_tolerance;
  const double s = params.spacing;
  // A cube-like block (nx * ny * nz ~ particles) in a corner of a container twice as wide, released at rest.
  const int n = static_cast<int>(std::lround(std::cbrt(static_cast<double>(particles))));
  const int ny = static_cast<int>(std::lround(static_cast<double>(particles) / (n * n)));
  const double side = n * s, height = ny * s;
  Solver solver(params);
  solver.set_container({Eigen::Vector3d::Zero(), Eigen::Vector3d(2 * side, 2 * height, 2 * side)});
  const Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  solver.add_block({lo, lo + Eigen::Vector3d(side, height, side)});

  std::vector<double> ms, iterations, divergence, errors;
  int not_converged = 0;
  double total = 0;
  const int windows = static_cast<int>(std::lround(duration / window));
  for (int w = 0; w < windows; ++w) {
    solver.begin_window(w * window, window);
    const auto report = solver.advance(window);
    for (const auto& step : report.steps) {
      ms.push_back(1e3 * step.seconds);
      total += step.seconds;
      iterations.push_back(step.iterations);
      divergence.push_back(step.divergence_iterations);
      errors.push_back(step.density_error);
      not_converged += step.converged ? 0 : 1;
    }
  }
  double it_mean = 0, div_mean = 0, err_mean = 0;
  for (std::size_t i = 0; i < ms.size(); ++i)
    it_mean += iterations[i], div_mean += divergence[i], err_mean += errors[i];
  const double steps = static_cast<double>(ms.size());
  std::printf("| %s | %zu | %zu | %.2f | %.2f | %.2f | %.2f / %.2f | %.0f / %.0f | %.5f | %.5f | %d |\n",
              name(kind), solver.size(), ms.size(), quantile(ms, 0.5), quantile(ms, 0.9),
              1e3 * total / (1e3 * duration), it_mean / steps, div_mean / steps, quantile(iterations, 1.0),
              quantile(divergence, 1.0), err_mean / steps, quantile(errors, 1.0), not_converged);
  std::fflush(stdout);
}

void jet_floor(PressureSolver kind, double duration) {
  const double g = 9.81, speed = 1.5, y_disc = 0.15, dt = 0.001;
  Params params;
  params.pressure_solver = kind;
  Solver solver(params);
  solver.set_container({Eigen::Vector3d(-0.3, 0, -0.3), Eigen::Vector3d(0.3, 0.5, 0.3)});
  solver.add_jet({Eigen::Vector3d(0, y_disc, 0), Eigen::Vector3d(0, -1, 0), 0.03, speed, 0.0, 1.0});
  double seconds = 0, max_impact = 0, p99_impact = 0, max_all = 0, p99_all = 0, error = 0;
  int windows = 0;
  std::vector<double> r;
  for (int w = 0; w < static_cast<int>(std::lround(duration / dt)); ++w) {
    solver.begin_window(w * dt, dt);
    const auto t0 = std::chrono::steady_clock::now();
    const auto report = solver.advance(dt);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++windows;
    error = std::max(error, report.density_error);
    r.clear();
    for (std::size_t i = 0; i < solver.size(); ++i)
      r.push_back(solver.velocities()[i].norm() /
                  std::sqrt(speed * speed + 2 * g * std::max(y_disc - solver.positions()[i].y(), 0.0)));
    if (r.empty()) continue;
    const double mx = *std::max_element(r.begin(), r.end()), p99 = quantile(r, 0.99);
    max_all = std::max(max_all, mx), p99_all = std::max(p99_all, p99);
    if (solver.time() <= 0.18 + 1e-9) max_impact = std::max(max_impact, mx), p99_impact = std::max(p99_impact, p99);
    if (!std::isfinite(mx) || mx > 1e3) break;  // blown up
  }
  std::printf("| %s | %zu | %.3f | %.2f | %.3f / %.3f | %.3f / %.3f | %.5f |\n", name(kind), solver.size(),
              solver.time(), 1e3 * seconds / windows, max_impact, p99_impact, max_all, p99_all, error);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> counts;
  double duration = 0.1, window = 0.01, jet_time = 0.3;
  bool header = false;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--particles") && i + 1 < argc) {
      while (i + 1 < argc && argv[i + 1][0] != '-') counts.push_back(std::atoi(argv[++i]));
    } else if (!std::strcmp(argv[i], "--time") && i + 1 < argc) {
      duration = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--window") && i + 1 < argc) {
      window = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--jet-time") && i + 1 < argc) {
      jet_time = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--dfsph-tolerance") && i + 1 < argc) {
      dfsph_tolerance = std::atof(argv[++i]);
    } else if (!std::strcmp(argv[i], "--header")) {
      header = true;
    } else {
      std::fprintf(stderr,
                   "usage: %s [--particles N ...] [--time T] [--window DT] [--jet-time T] [--dfsph-tolerance E] "
                   "[--header]\n",
                   argv[0]);
      return 2;
    }
  }
  if (counts.empty()) counts = {15000, 100000};
  if (header) {
    std::printf(
        "Threads: %d; block collapsing in a container, spacing 5 mm, %.2f s in windows of %.3f s.\n\n",
        omp_get_max_threads(), duration, window);
    std::printf(
        "| solver | particles | steps | ms/step median | p90 | ms per simulated ms | iterations mean (density / "
        "divergence) | max | density error mean | max | not converged |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|\n");
  }
  for (int c : counts)
    for (PressureSolver kind : {PressureSolver::dfsph, PressureSolver::pcisph}) dam_break(kind, c, duration, window);
  if (jet_time > 0) {
    if (header)
      std::printf(
          "\nJet onto a floor (radius 0.03 m, 1.5 m/s, disc at y = 0.15 m, container [-0.3, 0, -0.3]..[0.3, 0.5, "
          "0.3], windows of 1 ms, %.2f s):\n\n"
          "| solver | particles | t reached | ms per window | r max / p99, 0-0.18 s | r max / p99, whole run | "
          "largest window density error |\n|---|---|---|---|---|---|---|\n",
          jet_time);
    for (PressureSolver kind : {PressureSolver::dfsph, PressureSolver::pcisph}) jet_floor(kind, jet_time);
  }
  return 0;
}
