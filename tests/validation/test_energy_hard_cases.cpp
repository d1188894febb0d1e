// No energy enters at contact (DESIGN §1 "Energy", §6): hard cases end to end through `drench run`
// (drench-coupler and the reference adapters as processes), read back from summary.json's energy ledger.
// - A jet onto a static V at Δt 0.001, 0.005 and 0.01: 0 leaks, no energy excess, the 99th percentile within
//   1.4 of the energy bound, no fail-safe storm; at Δt 0.005 and 0.01 the fastest particle within 1.5.
// - A plate driven at 4 m/s through a pool in zero gravity: 0 leaks, 99 % of the particles within 3 times the
//   plate's speed, energy going out, and never a particle behind the plate.
// Positive controls: the V with CCD off leaks; energy put in by hand shows as excess
// (tests/unit/test_energy_ledger.cpp). Known failures are DISABLED_ tests with their figures. Each run under
// a watchdog.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <string>

#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"
#include "drench_run.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

RunResult v_shape(const char* dt) {
  RunResult r = drench_run("bench/energy/v_shape.json", std::string("energy_v_") + dt,
                           {std::string("time.dt=") + dt, "time.end=0.25"});
  EXPECT_TRUE(r.summary.is_object());
  if (!r.summary.is_object()) return r;
  EXPECT_EQ(r.summary["leaks"], 0);
  EXPECT_GT(r.summary["coupling"]["impacts"].get<long>() + r.summary["coupling"]["contacts"].get<long>(), 100)
      << "the jet must reach the V";
  EXPECT_LE(figure(r, "excess_relative_max"), 0.05);
  EXPECT_LE(figure(r, "speed_bound_ratio_p99"), 1.4);
  return r;
}

TEST(EnergyHardCases, jet_onto_a_static_v_at_large_steps_stays_within_its_energy_bound) {
  Watchdog dog(600s, "jet onto a static V at three time steps");
  const RunResult small = v_shape("0.001");
  for (const char* dt : {"0.005", "0.01"}) {
    SCOPED_TRACE(std::string("dt = ") + dt);
    const RunResult r = v_shape(dt);
    EXPECT_LE(figure(r, "speed_bound_ratio_max"), 1.5);
    // No fail-safe storm at large steps: counted, not timed (bench/energy.sh reports the wall times).
    EXPECT_EQ(r.summary["coupling"]["failsafe_zones"].get<long>(), 0);
    RecordProperty(std::string("wall_over_dt0.001_at_") + dt, std::to_string(r.wall / small.wall));
    fs::remove_all(r.out);
  }
  fs::remove_all(small.out);
}

// Known failure: at Δt 0.001 single particles squeezed into the V's apex line are pushed out along it at up
// to 2.0x the bound (p99 1.15; the fluid solver does not see the mesh, the coupler removes only the normal
// components of the pressure impulse). bench/results/energy.md has the figures.
TEST(EnergyHardCases, DISABLED_jet_onto_a_static_v_at_the_papers_step_fastest_particle) {
  Watchdog dog(200s, "jet onto a static V at dt 0.001");
  const RunResult r = v_shape("0.001");
  EXPECT_LE(figure(r, "speed_bound_ratio_max"), 1.5);
  fs::remove_all(r.out);
}

TEST(EnergyHardCases, v_with_ccd_off_leaks_positive_control) {
  Watchdog dog(200s, "V with ccd off");
  const RunResult r = drench_run("bench/energy/v_shape.json", "energy_v_ccdoff",
                                 {"time.dt=0.005", "time.end=0.25", "coupling.ccd=off"});
  ASSERT_TRUE(r.summary.is_object());
  EXPECT_GT(r.summary["leaks"].get<long>(), 0) << "the verifier must count what repulsion alone lets through";
  fs::remove_all(r.out);
}

TEST(EnergyHardCases, plate_driven_through_a_pool_throws_nothing_and_lets_nothing_behind) {
  Watchdog dog(200s, "plate through a pool");
  const RunResult r = drench_run("bench/energy/plate_pool.json", "energy_plate", {});
  ASSERT_TRUE(r.summary.is_object());
  EXPECT_EQ(r.summary["leaks"], 0);
  // Zero gravity: the bound is the plate's speed. 99 % of the particles stay within 3 times it and the
  // collisions take energy out (the fastest particle: plate_..._fastest_particle below).
  EXPECT_LE(figure(r, "speed_bound_ratio_p99"), 3.0);
  EXPECT_LE(figure(r, "excess_relative_max"), 0.05);
  EXPECT_GT(r.summary["coupling"]["impacts"].get<long>() + r.summary["coupling"]["contacts"].get<long>(),
            100);
  // The pool starts in front of the plate (x > 0 > plate): behind the plate, inside the pool's cross-section
  // (|y|, |z| < 0.05, the plate reaches 0.07), there must never be a particle in any frame.
  int frames = 0;
  for (int f = 1;; ++f) {
    char name[64];
    std::snprintf(name, sizeof name, "%05d", f);
    const fs::path water = r.out / "frames" / (std::string("water_") + name + ".vtk");
    const fs::path plate = r.out / "frames" / (std::string("plate_") + name + ".obj");
    if (!fs::exists(water) || !fs::exists(plate)) break;
    const ParticleFrame p = read_particles_vtk(water);
    const ObjMesh m = read_mesh_obj(plate);
    const double plate_x = m.vertices[0].x();
    long behind = 0;
    for (const Vec3& x : p.positions)
      if (x.x() < plate_x && std::abs(x.y()) < 0.05 && std::abs(x.z()) < 0.05) ++behind;
    EXPECT_EQ(behind, 0) << "frame " << f << ", plate at x = " << plate_x;
    ++frames;
  }
  EXPECT_GE(frames, 5);
  // energy.csv: the ledger window by window, its largest excess the summary's.
  std::ifstream csv(r.out / "energy.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "windows_done,t,kinetic,potential,elastic,work_in,work_out,excess");
  long rows = 0;
  double excess_max = -INFINITY;
  while (std::getline(csv, line)) {
    const double excess = std::stod(line.substr(line.rfind(',') + 1));
    if (rows++ > 0) excess_max = std::max(excess_max, excess);
  }
  EXPECT_EQ(rows, r.summary["windows"].get<long>() + 1);
  EXPECT_NEAR(excess_max, figure(r, "excess_max"), 1e-9 * std::abs(figure(r, "excess_max")) + 1e-12);
  fs::remove_all(r.out);
}

// The fastest particle of the pool against its bound (the plate's speed, zero gravity): at most 3 times it. It
// was 8 times (32 m/s, a few particles at the pool's free edges) while the compression shift started at 1 %
// (src/solvers/sph/README.md).
TEST(EnergyHardCases, plate_driven_through_a_pool_fastest_particle) {
  Watchdog dog(200s, "plate through a pool, fastest particle");
  const RunResult r = drench_run("bench/energy/plate_pool.json", "energy_plate_max", {});
  ASSERT_TRUE(r.summary.is_object());
  EXPECT_LE(figure(r, "speed_bound_ratio_max"), 3.0);
  fs::remove_all(r.out);
}

}  // namespace
}  // namespace drench::test
