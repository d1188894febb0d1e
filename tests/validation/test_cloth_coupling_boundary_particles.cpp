// The boundary-particle baseline of issue 14 (`coupling.method: boundary_particles`, Akinci et al. 2012)
// end to end through `drench run`: the 4 cm drop of bench/energy/drop_on_cloth.json onto the corner-pinned
// cloth, the cloth sampled each window and counted in the fluid's density and pressure, the fluid's impulses
// on the samples returned to the cloth. At Δt 0.001 the cloth stops the water; the momentum the fluid lost
// to the samples is what the cloth's vertices got. Positive control: the same run with the sampling off
// lets the water fall through the cloth (the verifier counts the crossings). A bad method value is refused
// with exit code 2 naming the key. Each run under a watchdog.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "drench/io/frames.hpp"
#include "drench_run.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr long kParticles = 512;  // the 8 x 8 x 8 block of drop_on_cloth.json

RunResult drop(const std::string& tag, const std::vector<std::string>& extra) {
  std::vector<std::string> sets = {"coupling.method=boundary_particles", "time.end=0.2",
                                   "time.frame_every=200"};
  sets.insert(sets.end(), extra.begin(), extra.end());
  return drench_run("bench/energy/drop_on_cloth.json", "boundary_particles_" + tag, sets, 120s);
}

// Particles of the run's last water frame below y (m).
long particles_below(const RunResult& r, double y) {
  std::vector<fs::path> frames;
  for (const auto& e : fs::directory_iterator(r.out / "frames"))
    if (e.path().filename().string().rfind("water_", 0) == 0 && e.path().extension() == ".vtk")
      frames.push_back(e.path());
  EXPECT_FALSE(frames.empty());
  if (frames.empty()) return -1;
  const ParticleFrame f = read_particles(*std::max_element(frames.begin(), frames.end()));
  EXPECT_EQ(static_cast<long>(f.positions.size()), kParticles);
  return std::count_if(f.positions.begin(), f.positions.end(), [&](const Vec3& x) { return x.y() < y; });
}

Vec3 vec(const nlohmann::json& j) {
  return {j[0].get<double>(), j[1].get<double>(), j[2].get<double>()};
}

TEST(ClothCouplingBoundaryParticles, drop_is_stopped_by_the_sampled_cloth_and_momentum_is_exchanged_exactly) {
  Watchdog dog(150s, "drop onto a sampled cloth");
  const RunResult r = drop("on", {});
  ASSERT_TRUE(r.summary.is_object());
  EXPECT_EQ(r.summary["coupling"]["method"], "boundary_particles");
  const nlohmann::json& b = r.summary["boundary_particles"];
  // 57 x 57 vertices and the midpoints of the edges longer than the fluid's spacing (5.36 mm, 7.6 mm).
  EXPECT_GT(b["samples"].get<long>(), 57 * 57);
  EXPECT_GT(b["windows_with_reactions"].get<long>(), 50) << "the water must reach the cloth";
  // The cloth sags by a few cm under the drop (measured 2-3 cm); the water stays on it: none below 6 cm
  // under the cloth's plane, and few crossings counted by the verifier over 200 windows.
  EXPECT_EQ(particles_below(r, -0.06), 0);
  EXPECT_LE(r.summary["leaks"].get<long>(), kParticles / 20);

  // Momentum: what the fluid reports having put on the samples is what the coupler received and what the
  // cloth's vertices got (free and pinned), and the fluid's own momentum change is gravity's impulse minus
  // it.
  const nlohmann::json& fluid = r.summary["solvers"]["water"]["boundary_particles"];
  const Vec3 J = vec(fluid["impulse"]);
  ASSERT_GT(J.norm(), 1e-3) << "the drop (0.064 kg at ~1 m/s) must push the cloth";
  EXPECT_LT((vec(b["fluid_impulse"]) - J).norm(), 1e-9 * J.norm());
  EXPECT_LT((vec(b["vertex_impulse"]) - J).norm(), 1e-9 * J.norm());
  const double mass = kParticles * r.summary["solvers"]["water"]["particle_mass"].get<double>();
  const double T = r.summary["simulated_time"].get<double>();
  const Vec3 gravity_impulse = mass * T * Vec3(0, -9.81, 0);
  const Vec3 dP = vec(fluid["momentum_final"]) - vec(fluid["momentum_initial"]);
  EXPECT_LT((dP - (gravity_impulse - J)).norm(), 1e-6 * J.norm())
      << "dP " << dP.transpose() << ", gravity " << gravity_impulse.transpose() << ", J " << J.transpose();
  EXPECT_LT(r.summary["momentum_error"].get<double>(), 1e-9);
}

TEST(ClothCouplingBoundaryParticles, positive_control_without_samples_the_water_falls_through) {
  Watchdog dog(150s, "drop onto an unsampled cloth");
  const RunResult r = drop("off", {"coupling.boundary_sampling=off"});
  ASSERT_TRUE(r.summary.is_object());
  EXPECT_EQ(r.summary["boundary_particles"]["windows_with_reactions"], 0);
  EXPECT_GT(particles_below(r, -0.06), kParticles * 9 / 10);
  EXPECT_GT(r.summary["leaks"].get<long>(), kParticles / 2) << "the verifier must count the crossings";
}

// Protocol 5's samples and reactions travel on both transports, bitwise: the same frames from shm and dds.
TEST(ClothCouplingBoundaryParticles, shm_and_dds_carry_samples_and_reactions_bitwise_alike) {
  Watchdog dog(150s, "boundary particles on shm and dds");
  const fs::path dir = fs::temp_directory_path() / ("drench_boundary_transports_" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  for (const std::string t : {"shm", "dds"}) {
    Child c({std::string(DRENCH_BIN_DIR) + "/drench", "run",
             (fs::path(DRENCH_SOURCE_DIR) / "bench/energy/drop_on_cloth.json").string(), "--transport", t,
             "--out", (dir / t).string(), "--quiet", "--set", "coupling.method=boundary_particles", "--set",
             "time.end=0.14", "--set", "time.frame_every=70"},
            dir / (t + ".log"),
            {"OMP_NUM_THREADS=1",
             "CYCLONEDDS_URI=file://" DRENCH_SOURCE_DIR "/examples/cyclonedds-loopback.xml"});
    ASSERT_EQ(c.wait_for(120s), 0) << c.log();
  }
  const nlohmann::json s = nlohmann::json::parse(std::ifstream(dir / "dds" / "summary.json"));
  EXPECT_EQ(s["transport"], "dds");
  EXPECT_GT(s["boundary_particles"]["windows_with_reactions"].get<long>(), 10)
      << "the water must reach the cloth";
  int compared = 0;
  for (const char* f : {"water_00002.vtk", "cloth_00002.obj"}) {
    std::ifstream a(dir / "shm" / "frames" / f, std::ios::binary),
        b(dir / "dds" / "frames" / f, std::ios::binary);
    ASSERT_TRUE(a && b) << f;
    EXPECT_TRUE(std::string(std::istreambuf_iterator<char>(a), {}) ==
                std::string(std::istreambuf_iterator<char>(b), {}))
        << f << " differs between shm and dds";
    ++compared;
  }
  EXPECT_EQ(compared, 2);
  fs::remove_all(dir);
}

// `drench run ... --set` each of `sets` must exit with 2 before anything runs, its output containing
// `message`.
void refused(const std::vector<std::string>& sets, const std::string& message) {
  const fs::path out = fs::temp_directory_path() / ("drench_bad_method_" + std::to_string(getpid()));
  std::vector<std::string> argv = {std::string(DRENCH_BIN_DIR) + "/drench",
                                   "run",
                                   (fs::path(DRENCH_SOURCE_DIR) / "bench/energy/drop_on_cloth.json").string(),
                                   "--out",
                                   out.string(),
                                   "--quiet"};
  for (const auto& k : sets) argv.insert(argv.end(), {"--set", k});
  Child c(argv, fs::temp_directory_path() / ("drench_bad_method_" + std::to_string(getpid()) + ".log"));
  const auto rc = c.wait_for(50s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 2) << c.log();
  EXPECT_NE(c.log().find(message), std::string::npos) << c.log();
  fs::remove_all(out);
}

TEST(ClothCouplingBoundaryParticles, bad_method_is_refused_naming_the_key) {
  Watchdog dog(60s, "bad coupling.method");
  refused({"coupling.method=boundary_particle"},
          "'coupling.method' is 'boundary_particle', expected impulse | boundary_particles");
  refused({"coupling.method=boundary_particles", "coupling.scheme=implicit"},
          "'coupling.method' 'boundary_particles' runs with coupling.scheme 'explicit' only");
  refused({"coupling.method=boundary_particles", "coupling.boundary_spacing=-1"},
          "'coupling.boundary_spacing' must be positive, not -1");
  // (The good values run: the tests above.)
  refused({"coupling.method=3"}, "'coupling.method' must be a string, not 3");
}

}  // namespace
}  // namespace drench::test
