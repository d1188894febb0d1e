// Particle ids across the frames of a `drench run` with emission (a jet) and removal (kill_below), the
// PLY particle frames of output.particles, and the series of the surfaces. Each test under a watchdog.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "child_process.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/ply.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;


// A block falling onto a jet's stream, everything below y = 0 removed: particles come and go, and the
// solver sorts its arrays by cell every window.
nlohmann::json jet_scene(const std::string& particles) {
  nlohmann::json j = nlohmann::json::parse(R"({
    "name": "formats", "time": { "dt": 0.002, "end": 0.2, "frame_every": 5 },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.01,
        "blocks": [ { "min": [-0.03, 0.12, -0.03], "max": [0.03, 0.16, 0.03] } ],
        "emitters": [ { "type": "jet", "center": [0, 0.1, 0], "direction": [0, -1, 0], "radius": 0.02,
                        "speed": 1.0, "start": 0, "end": 0.2 } ],
        "kill_below": 0.0 } ],
    "surface": { "cell_size": 0.005 } })");
  j["output"] = {{"particles", particles}};
  return j;
}

struct RunDir {
  fs::path dir;
  explicit RunDir(const std::string& name) {
    dir = fs::temp_directory_path() / ("drench_formats_" + std::to_string(getpid()) + "_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~RunDir() {
    if (!::testing::Test::HasFailure()) fs::remove_all(dir);
  }
  // Runs `drench run` on scene j into dir/out; returns its exit code.
  int run(const nlohmann::json& j, std::string* log = nullptr) const {
    std::ofstream(dir / "scene.json") << j.dump(2);
    Child c(
        {kBin + "/drench", "run", (dir / "scene.json").string(), "--out", (dir / "out").string(), "--quiet"},
        dir / "run.log", {"OMP_NUM_THREADS=1"});
    const auto rc = c.wait_for(60s);
    if (log) *log = c.log();
    return rc ? *rc : -1;
  }
};

double max_speed(const ParticleFrame& f) {
  double m = 0;
  for (const Vec3& v : f.velocities) m = std::max(m, v.norm());
  return m;
}

// Particles of frame b that moved farther than `bound` from the particle of frame a they are matched to:
// by id, or (by_index) the particle at the same array index.
int too_far(const ParticleFrame& a, const ParticleFrame& b, double bound, bool by_index, int& matched) {
  std::map<std::int64_t, std::size_t> at;
  for (std::size_t i = 0; i < a.ids.size(); ++i) at[a.ids[i]] = i;
  int far = 0;
  for (std::size_t i = 0; i < b.positions.size(); ++i) {
    std::size_t k = i;
    if (!by_index) {
      const auto it = at.find(b.ids[i]);
      if (it == at.end()) continue;
      k = it->second;
    } else if (i >= a.positions.size()) {
      continue;
    }
    ++matched;
    far += (b.positions[i] - a.positions[k]).norm() > bound ? 1 : 0;
  }
  return far;
}

}  // namespace

TEST(FormatsRun, ids_are_unique_and_follow_particles_through_emission_removal_and_reorder) {
  Watchdog dog(90s, "drench run jet with ids");
  RunDir d("ids");
  std::string log;
  ASSERT_EQ(d.run(jet_scene("vtk"), &log), 0) << log;
  const fs::path frames = d.dir / "out" / "frames";
  const auto series = read_series(frames / "water.vtk.series");
  ASSERT_EQ(series.size(), 21u);
  const double frame_dt = 5 * 0.002, spacing = 0.01;
  std::vector<ParticleFrame> f;
  for (const auto& e : series) f.push_back(read_particles_vtk(frames / e.name));
  std::int64_t max_id_before = -1;
  int emitted = 0, removed = 0, by_id_far = 0, by_index_far = 0, matched = 0, index_matched = 0;
  for (std::size_t k = 0; k < f.size(); ++k) {
    ASSERT_EQ(f[k].ids.size(), f[k].positions.size()) << series[k].name;
    const std::set<std::int64_t> unique(f[k].ids.begin(), f[k].ids.end());
    EXPECT_EQ(unique.size(), f[k].ids.size()) << series[k].name << ": an id appears twice";
    if (k == 0) {
      max_id_before = *std::max_element(f[0].ids.begin(), f[0].ids.end());
      continue;
    }
    const std::set<std::int64_t> before(f[k - 1].ids.begin(), f[k - 1].ids.end());
    for (std::int64_t id : f[k].ids) emitted += id > max_id_before ? 1 : 0;
    for (std::int64_t id : before) removed += unique.count(id) ? 0 : 1;
    max_id_before = std::max(max_id_before, *std::max_element(f[k].ids.begin(), f[k].ids.end()));
    // A particle moves at most its largest speed times the frame interval (+ a spacing for what pressure
    // and gravity add within it).
    const double bound = std::max(max_speed(f[k - 1]), max_speed(f[k])) * frame_dt + spacing;
    by_id_far += too_far(f[k - 1], f[k], bound, false, matched);
    by_index_far += too_far(f[k - 1], f[k], bound, true, index_matched);
  }
  std::printf("emitted %d, removed %d; by id %d of %d moved too far, by index %d of %d\n", emitted, removed,
              by_id_far, matched, by_index_far, index_matched);
  EXPECT_GT(emitted, 100) << "the jet emitted new particles with fresh ids";
  EXPECT_GT(removed, 50) << "the kill plane removed particles";
  EXPECT_GT(matched, 2000);
  EXPECT_EQ(by_id_far, 0) << "a particle matched by id jumped between frames";
  // Positive control: matched by array index (what ids would be without following the reorder), the same
  // check fails.
  EXPECT_GT(index_matched, 2000);
  EXPECT_GT(by_index_far, 100) << "matching by index passed the check: it cannot tell ids from indices";
}

TEST(FormatsRun, ply_frames_match_the_vtk_frames_and_surfaces_get_a_series) {
  Watchdog dog(90s, "drench run with PLY frames");
  RunDir d("both");
  std::string log;
  ASSERT_EQ(d.run(jet_scene("both"), &log), 0) << log;
  const fs::path out = d.dir / "out";
  const auto vtk = read_series(out / "frames" / "water.vtk.series");
  const auto ply = read_series(out / "frames" / "water.ply.series");
  ASSERT_EQ(vtk.size(), 21u);
  ASSERT_EQ(ply.size(), vtk.size());
  for (std::size_t k = 0; k < vtk.size(); k += 5) {
    EXPECT_EQ(ply[k].time, vtk[k].time);
    const ParticleFrame a = read_particles_vtk(out / "frames" / vtk[k].name);
    const ParticleFrame b = read_particles_ply(out / "frames" / ply[k].name);
    EXPECT_EQ(a.positions, b.positions) << ply[k].name;
    EXPECT_EQ(a.velocities, b.velocities) << ply[k].name;
    EXPECT_EQ(a.ids, b.ids) << ply[k].name;
  }
  // The surfaces: one per particle frame, .obj and .vtk, listed with the particle frames' times.
  const auto surf = read_series(out / "surface" / "water.vtk.series");
  ASSERT_EQ(surf.size(), vtk.size());
  for (std::size_t k = 0; k < surf.size(); ++k) {
    EXPECT_EQ(surf[k].name, vtk[k].name);
    EXPECT_EQ(surf[k].time, vtk[k].time);
    EXPECT_TRUE(fs::exists(out / "surface" / surf[k].name));
    EXPECT_TRUE(fs::exists((out / "surface" / surf[k].name).replace_extension(".obj")));
  }
}

TEST(FormatsRun, ply_only_frames_still_give_surfaces) {
  Watchdog dog(90s, "drench run with PLY frames only");
  RunDir d("ply");
  std::string log;
  ASSERT_EQ(d.run(jet_scene("ply"), &log), 0) << log;
  const fs::path out = d.dir / "out";
  EXPECT_TRUE(fs::exists(out / "frames" / "water_00020.ply"));
  EXPECT_FALSE(fs::exists(out / "frames" / "water_00020.vtk"));
  EXPECT_FALSE(fs::exists(out / "frames" / "water.vtk.series"));
  const auto summary = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  EXPECT_EQ(summary["surface"]["frames"], 21) << log;
}

TEST(FormatsRunBadInput, an_unknown_particle_format_is_refused_naming_the_key) {
  Watchdog dog(30s, "drench run output.particles obj");
  RunDir d("bad");
  std::string log;
  EXPECT_EQ(d.run(jet_scene("obj"), &log), 2) << log;
  EXPECT_NE(log.find("'output.particles' is 'obj', expected vtk | ply | both"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(d.dir / "out" / "frames" / "water_00000.vtk"));
}

}  // namespace drench::test
