// Wetting end to end through `drench run` (drench-coupler, drench-sph, drench-cloth as processes): the
// fluid's mass books balance across the processes to 1e-12, saturations stay in [0, 1], the mass reaches
// the cloth solver (a soaked cloth sags further than a dry one under the same jet), absorption 0 gives
// bitwise the motion of a scene without wetting, a dripping cloth keeps the books balanced, and shm and dds
// give the same frames. Each test under a
// watchdog.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/render.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;


constexpr int kCells = 10;

// A 0.2 m cloth of 10 x 10 cells tilted 30 degrees about z, pinned at its corners, under a jet: dry, the
// water runs off; wet, the cloth keeps what it absorbs.
void write_tilted_cloth(const fs::path& file) {
  std::ofstream f(file);
  f.precision(17);
  const double a = M_PI / 6, l = 0.2;
  for (int i = 0; i <= kCells; ++i)
    for (int j = 0; j <= kCells; ++j) {
      const double u = -l / 2 + l * i / kCells, z = -l / 2 + l * j / kCells;
      f << "v " << u * std::cos(a) << " " << -u * std::sin(a) << " " << z << "\n";
    }
  auto at = [](int i, int j) { return i * (kCells + 1) + j + 1; };
  for (int i = 0; i < kCells; ++i)
    for (int j = 0; j < kCells; ++j)
      f << "f " << at(i, j) << " " << at(i + 1, j) << " " << at(i + 1, j + 1) << "\nf " << at(i, j) << " "
        << at(i + 1, j + 1) << " " << at(i, j + 1) << "\n";
}

nlohmann::json scene(bool wetting, double absorption = 200) {
  nlohmann::json s = nlohmann::json::parse(R"({
    "name": "wet_small",
    "time": { "dt": 0.002, "end": 0.3, "frame_every": 10 },
    "coupling": { "thickness": 0.002, "slip": "no-slip" },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.01,
        "emitters": [ { "type": "jet", "center": [0, 0.04, 0], "direction": [0, -1, 0], "radius": 0.02,
                        "speed": 1.0, "start": 0.0, "end": 0.3 } ],
        "kill_below": -0.1 },
      { "name": "cloth", "solver": "cloth", "mesh": { "obj": "tilted.obj" }, "pinned": [0, 10, 110, 120],
        "areal_density": 0.5 }
    ]
  })");
  if (wetting) s["wetting"] = {{"absorption", absorption}, {"diffusion", 0.01}, {"capacity", 10}};
  return s;
}

struct Outcome {
  fs::path out;
  nlohmann::json summary;
};

class WettingRun : public ::testing::Test {
 protected:
  fs::path dir;
  void SetUp() override {
    dir = fs::temp_directory_path() / ("drench_wetting_" + std::to_string(getpid()) + "_" +
                                       ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
    write_tilted_cloth(dir / "tilted.obj");
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir);
  }
  Outcome run(const std::string& name, const nlohmann::json& s, const std::string& transport = "shm") {
    const fs::path file = dir / (name + ".json");
    std::ofstream(file) << s.dump(2);
    Outcome r{dir / name, {}};
    Child c({kBin + "/drench", "run", file.string(), "--transport", transport, "--out", r.out.string(), "--quiet"},
            dir / (name + ".log"), {"OMP_NUM_THREADS=1"});
    EXPECT_EQ(c.wait_for(90s), 0) << c.log();
    std::ifstream in(r.out / "summary.json");
    if (in) r.summary = nlohmann::json::parse(in);
    return r;
  }
};

std::vector<Vec3> obj_vertices(const fs::path& f) {
  std::ifstream in(f);
  std::vector<Vec3> v;
  for (std::string tag; in >> tag;) {
    if (tag == "v") {
      Vec3 x;
      in >> x[0] >> x[1] >> x[2];
      v.push_back(x);
    } else {
      std::getline(in, tag);
    }
  }
  return v;
}

// Mean downward displacement of the cloth from its rest shape in the last frame.
double mean_sag(const Outcome& r, const fs::path& rest_obj) {
  const auto rest = obj_vertices(rest_obj);
  const auto end = obj_vertices(r.out / "frames" / "cloth_00015.obj");
  EXPECT_EQ(rest.size(), end.size());
  double sag = 0;
  for (size_t i = 0; i < rest.size() && i < end.size(); ++i) sag += rest[i].y() - end[i].y();
  return sag / static_cast<double>(rest.size());
}

TEST_F(WettingRun, mass_is_conserved_across_the_processes_and_the_soaked_cloth_sags_further) {
  Watchdog dog(120s, "wetting run");
  const Outcome wet = run("wet", scene(true));
  const Outcome dry = run("dry", scene(false));
  ASSERT_TRUE(wet.summary.is_object());
  ASSERT_TRUE(dry.summary.is_object());
  const auto& w = wet.summary["wetting"];
  EXPECT_EQ(wet.summary["leaks"], 0);
  EXPECT_GT(w["absorbed_mass"].get<double>(), 0.1 * w["fluid_mass_total"].get<double>());
  EXPECT_LE(w["mass_error"].get<double>(), 1e-12);
  EXPECT_LE(w["cloth_mass_mismatch"].get<double>(), 1e-12);  // the cloth solver took every node mass
  EXPECT_GT(w["particles_absorbed"].get<long>(), 0);
  // The three processes' own figures: the fluid's loss is the cloth's gain.
  const auto& water = wet.summary["solvers"]["water"]["mass"];
  const double cloth_gain = wet.summary["solvers"]["cloth"]["absorbed_mass"].get<double>();
  EXPECT_NEAR(water["absorbed"].get<double>(), cloth_gain, 1e-12 * water["emitted"].get<double>());
  EXPECT_NEAR(w["absorbed_mass"].get<double>(), cloth_gain, 1e-12 * water["emitted"].get<double>());

  // Saturation of every cloth vertex in every frame within [0, 1]; the summary's maximum is the last frame's.
  double last_max = 0;
  for (int f = 0; f <= 15; ++f) {
    const RenderScene frame = load_frame(wet.out, f);
    ASSERT_EQ(frame.meshes.size(), 1u);
    const auto& sat = frame.meshes[0].saturation;
    ASSERT_EQ(sat.size(), static_cast<size_t>((kCells + 1) * (kCells + 1))) << "frame " << f;
    last_max = 0;
    for (double x : sat) {
      EXPECT_GE(x, -1e-15) << "frame " << f;
      EXPECT_LE(x, 1.0 + 1e-12) << "frame " << f;
      last_max = std::max(last_max, x);
    }
  }
  EXPECT_GT(last_max, 0.5);
  EXPECT_NEAR(last_max, w["saturation_max"].get<double>(), 1e-9);
  const double wet_sag = mean_sag(wet, dir / "tilted.obj"), dry_sag = mean_sag(dry, dir / "tilted.obj");
  // The dry cloth carries the water that rests on it (no-slip) through the CCD's inelastic stops, which keep
  // the water's gap and so take its whole approach velocity: since they do (not an aim at 0.1 h, which let
  // the dry water press less), the dry sag is larger and the soaked cloth sags 1.35x as far, not 1.5x.
  EXPECT_GT(wet_sag, 1.2 * dry_sag) << "wet " << wet_sag << " m, dry " << dry_sag << " m";
}

TEST_F(WettingRun, a_dripping_cloth_gives_water_back_and_the_books_still_balance) {
  Watchdog dog(120s, "dripping run");
  nlohmann::json s = scene(true);
  s["wetting"]["drip"] = true;  // a vertex holds 10 * 2e-4 kg: two 1 g particles
  const Outcome r = run("drip", s);
  ASSERT_TRUE(r.summary.is_object());
  const auto& w = r.summary["wetting"];
  EXPECT_GT(w["drips"].get<long>(), 0);
  EXPECT_EQ(r.summary["leaks"], 0);
  EXPECT_LE(w["mass_error"].get<double>(), 1e-12);
  // Drips are fluid again: what the fluid lost net is what the cloth holds.
  const auto& water = r.summary["solvers"]["water"]["mass"];
  EXPECT_NEAR(water["absorbed"].get<double>(), r.summary["solvers"]["cloth"]["absorbed_mass"].get<double>(),
              1e-12 * water["emitted"].get<double>());
}

TEST_F(WettingRun, absorption_zero_moves_everything_bitwise_as_without_wetting) {
  Watchdog dog(120s, "wetting off vs absorption 0");
  const Outcome off = run("off", scene(false));
  const Outcome zero = run("zero", scene(true, 0.0));
  ASSERT_TRUE(zero.summary.is_object());
  EXPECT_EQ(zero.summary["wetting"]["absorbed_mass"].get<double>(), 0.0);
  for (int f = 0; f <= 15; ++f) {
    char water[64], cloth[64];
    std::snprintf(water, sizeof water, "water_%05d.vtk", f);
    std::snprintf(cloth, sizeof cloth, "cloth_%05d.obj", f);
    const auto a = read_particles_vtk(off.out / "frames" / water), b = read_particles_vtk(zero.out / "frames" / water);
    ASSERT_EQ(a.positions.size(), b.positions.size()) << water;
    for (size_t i = 0; i < a.positions.size(); ++i) {
      ASSERT_EQ(a.positions[i], b.positions[i]) << water << " particle " << i;
      ASSERT_EQ(a.velocities[i], b.velocities[i]) << water << " particle " << i;
    }
    ASSERT_EQ(obj_vertices(off.out / "frames" / cloth), obj_vertices(zero.out / "frames" / cloth)) << cloth;
  }
}

TEST_F(WettingRun, mass_records_travel_bitwise_over_shm_and_dds) {
  Watchdog dog(150s, "wetting shm vs dds");
  nlohmann::json s = scene(true);
  s["time"]["end"] = 0.2;
  const Outcome shm = run("shm", s, "shm");
  const Outcome dds = run("dds", s, "dds");
  ASSERT_TRUE(dds.summary.is_object());
  EXPECT_EQ(shm.summary["wetting"]["absorbed_mass"], dds.summary["wetting"]["absorbed_mass"]);
  EXPECT_LE(dds.summary["wetting"]["mass_error"].get<double>(), 1e-12);
  for (const char* f : {"water_00010.vtk", "cloth_00010.vtk", "cloth_00010.obj"}) {
    std::ifstream a(shm.out / "frames" / f, std::ios::binary), b(dds.out / "frames" / f, std::ios::binary);
    const std::string x((std::istreambuf_iterator<char>(a)), {}), y((std::istreambuf_iterator<char>(b)), {});
    ASSERT_FALSE(x.empty()) << f;
    EXPECT_TRUE(x == y) << f << " differs between shm and dds";
  }
}

}  // namespace
}  // namespace drench::test
