// `drench study` end to end: a grid of time steps against a reference run of a small drop falling over a
// pinned cloth (the drop does not reach the cloth: a smooth case), each run a real `drench run`. Outputs
// with every key, errors that shrink with the time step, zero error for a copy of the reference and exactly
// the offset for a translated copy, the fluid's free-fall lag where Euler's error is known, resume, and bad
// --vary keys refused. Each test under a watchdog.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
using nlohmann::json;


// 64 particles in free fall 2 cm above a 10 x 10 cloth pinned at its corners, which sags under gravity.
json drop_scene(const std::string& name) {
  json j = json::parse(R"({
    "name": "",
    "time": { "dt": 0.002, "end": 0.08, "frame_every": 5 },
    "coupling": { "thickness": 0.002 },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.01,
        "blocks": [ { "min": [-0.02, 0.02, -0.02], "max": [0.02, 0.06, 0.02] } ], "kill_below": -0.5 },
      { "name": "cloth", "solver": "cloth",
        "mesh": { "grid": { "center": [0, 0, 0], "size": [0.2, 0.2], "cells": [10, 10], "normal": "y" } },
        "pinned": "corners" }
    ]
  })");
  j["name"] = name;
  return j;
}

struct StudyDir {
  fs::path dir;
  explicit StudyDir(const std::string& name) {
    dir = fs::temp_directory_path() / ("drench_study_" + std::to_string(getpid()) + "_" + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
    std::ofstream(dir / "scene.json") << drop_scene(scene_name()).dump(2);
  }
  ~StudyDir() {
    if (!::testing::Test::HasFailure()) fs::remove_all(dir);
  }
  // The scene's name, so the shared-memory sessions of its runs ("<name>-<pid>"), are this test's own.
  std::string scene_name() const { return "study_" + dir.filename().string().substr(std::string("drench_study_").size()); }
  fs::path scene() const { return dir / "scene.json"; }
  fs::path out() const { return dir / "study"; }
  // Runs `drench study scene.json ARGS --out study`; returns the exit code, the output in `log`.
  int study(const std::vector<std::string>& args, std::string& log, const std::string& name = "study") const {
    std::vector<std::string> argv = {kBin + "/drench", "study", scene().string()};
    argv.insert(argv.end(), args.begin(), args.end());
    argv.insert(argv.end(), {"--out", out().string()});
    Child c(argv, dir / (name + ".log"), {"OMP_NUM_THREADS=1"});
    const auto rc = c.wait_for(60s);
    log = c.log();
    return rc.value_or(-1);
  }
  json study_json() const {
    std::ifstream in(out() / "study.json");
    return json::parse(in);
  }
};

const json& run_named(const json& st, const std::string& name) {
  for (const json& r : st["runs"])
    if (r["name"] == name) return r;
  static const json none;
  ADD_FAILURE() << "no run " << name;
  return none;
}

// The PNG signature and the IHDR chunk's width and height (big-endian, bytes 16-23).
std::pair<uint32_t, uint32_t> png_size(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::string head(24, '\0');
  in.read(head.data(), 24);
  EXPECT_EQ(head.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << f;
  EXPECT_EQ(head.substr(12, 4), "IHDR") << f;
  auto be32 = [&](size_t at) {
    uint32_t v = 0;
    for (size_t k = 0; k < 4; ++k) v = (v << 8) | static_cast<unsigned char>(head[at + k]);
    return v;
  };
  return {be32(16), be32(20)};
}

// No shared-memory segment of any run of this study's scene is left behind.
void expect_no_segments(const StudyDir& d) {
  for (const auto& e : fs::directory_iterator("/dev/shm"))
    EXPECT_NE(e.path().filename().string().rfind("drench." + d.scene_name() + "-", 0), 0u) << e.path();
}

TEST(Study, three_settings_and_a_reference_write_study_json_csv_and_png_with_every_key) {
  Watchdog dog(90s, "drench study, 3 settings");
  StudyDir d("keys");
  std::string log;
  ASSERT_EQ(d.study({"--vary", "time.dt=0.004,0.002,0.001"}, log), 0) << log;
  expect_no_segments(d);
  const json st = d.study_json();
  for (const char* k :
       {"scene", "scene_file", "varied", "measures", "runs", "reference", "order", "frame_interval"})
    EXPECT_TRUE(st.contains(k)) << "study.json lacks '" << k << "'";
  const std::vector<std::string> measures = {"cloth_displacement_rms",
                                             "cloth_displacement_max",
                                             "cloth_displacement_rms_relative",
                                             "cloth_displacement_max_relative",
                                             "cloth_momentum",
                                             "cloth_momentum_relative",
                                             "fluid_centroid",
                                             "fluid_front"};
  for (const auto& m : measures) {
    EXPECT_TRUE(st["measures"][m].contains("compares")) << m;
    EXPECT_TRUE(st["measures"][m].contains("units")) << m;
  }
  ASSERT_EQ(st["runs"].size(), 3u);
  for (const json& r : st["runs"]) {
    for (const char* k : {"name", "settings", "summary", "exit_code", "wall_seconds", "windows", "leaks",
                          "min_distance_over_thickness", "energy", "errors", "frame_every"})
      EXPECT_TRUE(r.contains(k)) << r["name"] << " lacks '" << k << "'";
    EXPECT_TRUE(r["settings"]["time.dt"].is_number()) << r["name"];
    for (const auto& m : measures) EXPECT_TRUE(r["errors"][m].is_number()) << r["name"] << ": " << m;
    for (const char* k : {"speed_bound_ratio_max", "excess_max", "excess_relative_max", "cloth_stretch_max"})
      EXPECT_TRUE(r["energy"][k].is_number()) << r["name"] << ": energy." << k;
    EXPECT_EQ(r["leaks"], 0);
    // Frames every 0.012 s in every run: 0.01 s rounded to a multiple of the largest time step.
    EXPECT_NEAR(r["frame_every"].get<double>() * r["dt"].get<double>(), 0.012, 1e-12) << r["name"];
    EXPECT_EQ(r["errors"]["times_compared"], 7) << r["name"];
  }
  // The default reference: the smallest time step halved.
  EXPECT_DOUBLE_EQ(st["reference"]["settings"]["time.dt"].get<double>(), 0.0005);
  EXPECT_EQ(st["reference"]["windows"], 160);
  EXPECT_GT(st["reference"]["scales"]["sag"].get<double>(), 0.005);
  for (const auto& m : measures) EXPECT_EQ(st["order"]["time.dt"][m].size(), 2u) << m;

  std::ifstream csv(d.out() / "study.csv");
  std::string header, line;
  std::getline(csv, header);
  for (const std::string col :
       {"name", "time.dt", "wall_seconds", "leaks", "min_distance_over_thickness", "cloth_displacement_rms",
        "fluid_front", "speed_bound_ratio_max", "cloth_stretch_max"})
    EXPECT_NE(("," + header + ",").find("," + col + ","), std::string::npos) << "study.csv lacks " << col;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);  // three settings and the reference
  const auto [w, h] = png_size(d.out() / "study.png");
  EXPECT_EQ(w, 900u);
  EXPECT_EQ(h, 600u);
}

TEST(Study, errors_shrink_as_the_time_step_shrinks_at_first_order_on_a_smooth_case) {
  Watchdog dog(90s, "drench study, convergence");
  StudyDir d("order");
  std::string log;
  ASSERT_EQ(d.study({"--vary", "time.dt=0.004,0.002,0.001"}, log), 0) << log;
  const json st = d.study_json();
  for (const char* m : {"cloth_displacement_rms", "cloth_displacement_max", "cloth_momentum"}) {
    const double e4 = run_named(st, "time.dt=0.004")["errors"][m],
                 e2 = run_named(st, "time.dt=0.002")["errors"][m],
                 e1 = run_named(st, "time.dt=0.001")["errors"][m];
    EXPECT_GT(e4, e2) << m;
    EXPECT_GT(e2, e1) << m;
    EXPECT_GT(e1, 0.0) << m;
    // Backward Euler in the cloth: first order, so each halving of the step roughly halves the error.
    for (const json& slope : st["order"]["time.dt"][m]) {
      EXPECT_GT(slope.get<double>(), 0.5) << m;
      EXPECT_LT(slope.get<double>(), 2.0) << m;
    }
  }
  // The drop falls freely: the fluid solver steps at min(window, 1 ms) (sph max_dt) with symplectic Euler,
  // whose height after time t trails the exact one by |g| t h / 2, so every run (1 ms sub-steps) is off the
  // reference (0.5 ms) by |g| t (0.001 - 0.0005) / 2 at the last frame compared, t = 0.072 s.
  for (const json& r : st["runs"]) {
    const double t = r["errors"]["t_max"];
    EXPECT_NEAR(t, 0.072, 1e-12);
    EXPECT_NEAR(r["errors"]["fluid_centroid"].get<double>(), 9.81 * t * (0.001 - 0.0005) / 2, 1e-9)
        << r["name"];
    EXPECT_NEAR(r["errors"]["fluid_front"].get<double>(), 9.81 * t * (0.001 - 0.0005) / 2, 1e-9) << r["name"];
  }
  // The reference's own halving difference is the error of the run at twice its step.
  const json& halving = st["reference"]["halving"];
  ASSERT_TRUE(halving.is_object());
  EXPECT_EQ(halving["run"], "time.dt=0.001");
  EXPECT_EQ(halving["errors"], run_named(st, "time.dt=0.001")["errors"]);
}

// Every frame of `run`'s cloth and water moved by `offset`.
void translate_frames(const fs::path& run, const Vec3& offset) {
  int meshes = 0, particles = 0;
  for (const auto& e : fs::directory_iterator(run / "frames")) {
    const std::string n = e.path().filename().string();
    if (n.rfind("cloth_", 0) == 0 && e.path().extension() == ".obj") {
      ObjMesh m = read_mesh_obj(e.path());
      for (Vec3& v : m.vertices) v += offset;
      write_mesh_obj(e.path(), m.vertices, m.triangles);
      ++meshes;
    } else if (n.rfind("water_", 0) == 0 && e.path().extension() == ".vtk") {
      ParticleFrame f = read_particles_vtk(e.path());
      for (Vec3& x : f.positions) x += offset;
      PointScalars scalars;
      for (const auto& [name, values] : f.scalars) scalars.emplace_back(name, values);
      write_particles_vtk(e.path(), f.positions, f.velocities, scalars);
      ++particles;
    }
  }
  ASSERT_EQ(meshes, 7);
  ASSERT_EQ(particles, 7);
}

TEST(Study, a_copy_of_the_reference_gives_zero_error_and_a_translated_copy_exactly_the_offset) {
  Watchdog dog(90s, "drench study, self and translated");
  StudyDir d("self");
  std::string log;
  // time.dt=0.002 is the reference's setting: a second run of the same scene, its own folder.
  ASSERT_EQ(d.study({"--vary", "time.dt=0.002,0.004", "--reference", "time.dt=0.002"}, log), 0) << log;
  json st = d.study_json();
  const json same = run_named(st, "time.dt=0.002")["errors"];
  for (const char* m : {"cloth_displacement_rms", "cloth_displacement_max", "cloth_momentum",
                        "fluid_centroid", "fluid_front"})
    EXPECT_EQ(same[m], 0.0) << m;
  EXPECT_GT(run_named(st, "time.dt=0.004")["errors"]["cloth_displacement_rms"].get<double>(), 1e-5);

  const Vec3 offset(0.003, -0.004, 0.0);  // |offset| = 0.005 m, 0.004 m along gravity
  translate_frames(d.out() / "runs" / "time.dt=0.002", offset);
  ASSERT_EQ(d.study({"--vary", "time.dt=0.002,0.004", "--reference", "time.dt=0.002"}, log, "again"), 0)
      << log;
  st = d.study_json();
  const json moved = run_named(st, "time.dt=0.002")["errors"];
  EXPECT_NEAR(moved["cloth_displacement_rms"].get<double>(), 0.005, 1e-12);
  EXPECT_NEAR(moved["cloth_displacement_max"].get<double>(), 0.005, 1e-12);
  EXPECT_NEAR(moved["fluid_centroid"].get<double>(), 0.005, 1e-12);
  EXPECT_NEAR(moved["fluid_front"].get<double>(), 0.004, 1e-12);
  const double sag = st["reference"]["scales"]["sag"];
  EXPECT_NEAR(moved["cloth_displacement_rms_relative"].get<double>(), 0.005 / sag, 1e-9);
  // A translation changes no velocity: the cloth's momentum agrees with the reference's still.
  EXPECT_LT(moved["cloth_momentum"].get<double>(), 1e-12);
}

struct timespec mtime(const fs::path& f) {
  struct stat st {};
  EXPECT_EQ(stat(f.c_str(), &st), 0) << f;
  return st.st_mtim;
}
bool same_time(const struct timespec& a, const struct timespec& b) {
  return a.tv_sec == b.tv_sec && a.tv_nsec == b.tv_nsec;
}

TEST(Study, a_second_study_skips_finished_settings_and_reruns_only_what_is_missing_or_changed) {
  Watchdog dog(90s, "drench study, resume");
  StudyDir d("resume");
  std::string log;
  const std::vector<std::string> args = {"--vary", "time.dt=0.004,0.002"};
  ASSERT_EQ(d.study(args, log), 0) << log;
  EXPECT_EQ(log.find("not rerun"), std::string::npos) << log;
  const fs::path a = d.out() / "runs" / "time.dt=0.004" / "summary.json",
                 b = d.out() / "runs" / "time.dt=0.002" / "summary.json",
                 ref = d.out() / "reference" / "summary.json";
  const auto ta = mtime(a), tb = mtime(b), tr = mtime(ref);

  ASSERT_EQ(d.study(args, log, "again"), 0) << log;
  for (const char* n : {"time.dt=0.004", "time.dt=0.002", "reference"})
    EXPECT_NE(log.find(std::string("study: ") + n + ": done before"), std::string::npos) << n << "\n" << log;
  EXPECT_TRUE(same_time(mtime(a), ta));
  EXPECT_TRUE(same_time(mtime(b), tb));
  EXPECT_TRUE(same_time(mtime(ref), tr));
  for (const json& r : d.study_json()["runs"]) EXPECT_TRUE(r["resumed"].get<bool>()) << r["name"];

  // Positive control: a run whose summary is gone runs again, the others are still skipped.
  fs::remove(a);
  ASSERT_EQ(d.study(args, log, "third"), 0) << log;
  EXPECT_EQ(log.find("study: time.dt=0.004: done before"), std::string::npos) << log;
  EXPECT_NE(log.find("study: time.dt=0.002: done before"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(a));
  EXPECT_TRUE(same_time(mtime(b), tb));
  // Other settings for every run (a different end time): nothing is skipped.
  ASSERT_EQ(d.study({"--vary", "time.dt=0.004,0.002", "--set", "time.end=0.04"}, log, "fourth"), 0) << log;
  EXPECT_EQ(log.find("not rerun"), std::string::npos) << log;
  EXPECT_FALSE(same_time(mtime(b), tb));
  expect_no_segments(d);
}

TEST(Study, a_reference_that_names_another_key_still_takes_half_the_smallest_time_step) {
  Watchdog dog(60s, "drench study, reference of two keys");
  StudyDir d("twokeys");
  std::string log;
  ASSERT_EQ(d.study({"--vary", "time.dt=0.004", "--vary", "coupling.thickness=0.002,0.003", "--reference",
                     "coupling.thickness=0.0025", "--set", "time.end=0.024"},
                    log),
            0)
      << log;
  const json st = d.study_json();
  EXPECT_EQ(st["reference"]["settings"], json::parse(R"({"time.dt": 0.002, "coupling.thickness": 0.0025})"));
  EXPECT_EQ(st["runs"].size(), 2u);
  EXPECT_TRUE(st["reference"]["halving"].is_null());  // the run at 0.004 has another thickness
  EXPECT_TRUE(st["reference"].contains("halving_note"));
}

TEST(Study, bad_vary_keys_and_values_give_exit_2_naming_them_before_anything_runs) {
  Watchdog dog(30s, "drench study, bad input");
  StudyDir d("bad");
  std::string log;
  struct Case {
    std::vector<std::string> args;
    std::string named;
  };
  const std::vector<Case> cases = {
      {{"--vary", "time.dtt=0.001,0.002"}, "'time.dtt'"},
      {{"--vary", "time.dt=0.002", "--vary", "participants.water.spacingg=0.01,0.02"},
       "participants.water.spacingg"},
      {{"--vary", "time.dt=0.002", "--vary", "participants.oil.spacing=0.01"}, "participants.oil"},
      {{"--vary", "coupling.thickness=0.001,-1", "--reference", "coupling.thickness=0.0005"},
       "'coupling.thickness' must be positive"},
      {{"--vary", "time.dt=0.002,,0.001"}, "an empty value"},
      {{"--vary", "time.dt"}, "expected key=value"},
      {{"--vary", "coupling.thickness=0.001,0.002"}, "--reference key=value is required"},
      {{"--vary", "time.frame_every=1,2"}, "time.frame_every"},
  };
  for (const Case& c : cases) {
    EXPECT_EQ(d.study(c.args, log), 2) << c.named << "\n" << log;
    EXPECT_NE(log.find(c.named), std::string::npos) << log;
    EXPECT_FALSE(fs::exists(d.out())) << c.named << ": something ran";
  }
}

}  // namespace
}  // namespace drench::test
