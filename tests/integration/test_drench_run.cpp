// `drench run` end to end with the reference adapters (drench-sph, drench-cloth, drench-mesh) on both
// transports: exit 0, every summary key, no leaks, the same frames on shm and dds; bad scenes refused
// before anything starts; a child killed mid-run stops the whole run. Each test under a watchdog.
#include <dirent.h>
#include <gtest/gtest.h>
#include <sys/prctl.h>

#include <fstream>
#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>

#include "child_process.hpp"
#include "run_dir.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
class DrenchRun : public ::testing::TestWithParam<std::string> {};

TEST(DrenchRunBoth, a_small_scene_runs_on_shm_and_dds_with_identical_frames) {
  Watchdog dog(150s, "drench run shm + dds");
  RunDir d("both");
  const fs::path scene = d.scene(small_scene());
  std::map<std::string, nlohmann::json> summaries;
  for (const std::string t : {"shm", "dds"}) {
    Child run({kBin + "/drench", "run", scene.string(), "--transport", t, "--out", (d.dir / t).string()},
              d.dir / (t + ".log"), {"OMP_NUM_THREADS=1"});
    ASSERT_EQ(run.wait_for(120s), 0) << run.log();
    EXPECT_TRUE(drench_segments(run.pid()).empty());
    std::ifstream in(d.dir / t / "summary.json");
    ASSERT_TRUE(in) << run.log();
    summaries[t] = nlohmann::json::parse(in);
  }
  for (const auto& [t, s] : summaries) {
    for (const char* key : {"scene", "transport", "windows", "simulated_time", "wall_seconds", "leaks",
                            "min_distance_over_thickness", "momentum_error", "noslip_residual", "particles_max",
                            "cloth_triangles", "coupling", "transport_us_per_window_median", "solvers"})
      EXPECT_TRUE(s.contains(key)) << t << ": summary.json lacks '" << key << "'";
    for (const char* key : {"ms_per_window_median", "ms_per_window_p99", "seconds_total", "phases_seconds",
                            "ccd_candidate_pairs", "impacts", "failsafe_zones"})
      EXPECT_TRUE(s["coupling"].contains(key)) << t << ": summary.json lacks 'coupling." << key << "'";
    for (const char* p : {"water", "cloth", "plate"})
      EXPECT_TRUE(s["solvers"][p].contains("seconds_total")) << t << ": no solvers." << p << ".seconds_total";
    EXPECT_EQ(s["transport"], t);
    EXPECT_EQ(s["leaks"], 0) << t;
    EXPECT_EQ(s["windows"], 30);
    EXPECT_EQ(s["cloth_triangles"], 200);
    EXPECT_GT(s["coupling"]["contacts"].get<long>(), 0) << t << ": the water never touched the cloth";
    // Where the time went: each solver's own seconds as it reported them, the coupler's, and a rest that
    // makes up the wall time with the slowest solver (the participants advance side by side).
    const nlohmann::json& time = s["time"];
    double slowest = 0;
    for (const char* p : {"water", "cloth", "plate"}) {
      const nlohmann::json& own = s["solvers"][p].contains("solver_seconds") ? s["solvers"][p]["solver_seconds"]
                                                                            : nlohmann::json();
      EXPECT_EQ(time["solvers_seconds"][p], own) << t << ": " << p;  // null for the plate: no solver
      if (own.is_number()) slowest = std::max(slowest, own.get<double>());
    }
    EXPECT_TRUE(time["solvers_seconds"]["plate"].is_null()) << t;
    EXPECT_GT(time["solvers_seconds"]["water"].get<double>(), 0) << t;
    EXPECT_EQ(time["coupling_seconds"], s["coupling"]["seconds_total"]) << t;
    EXPECT_GE(time["other_seconds"].get<double>(), 0) << t;
    const double parts = slowest + time["coupling_seconds"].get<double>() + time["transport_seconds"].get<double>();
    EXPECT_LT(parts, s["wall_seconds"].get<double>()) << t << ": one window after another";
    EXPECT_NEAR(parts + time["other_seconds"].get<double>(), s["wall_seconds"].get<double>(), 1e-9) << t;
  }
  // Bitwise the same corrections over both transports, so bitwise the same frames.
  int compared = 0;
  for (const auto& e : fs::directory_iterator(d.dir / "shm" / "frames")) {
    const fs::path other = d.dir / "dds" / "frames" / e.path().filename();
    if (e.path().extension() == ".series") continue;
    ASSERT_TRUE(fs::exists(other)) << other;
    EXPECT_TRUE(read_file(e.path()) == read_file(other)) << e.path().filename() << " differs between shm and dds";
    ++compared;
  }
  EXPECT_EQ(compared, 4 * 2 + 4 * 2 + 4) << "frames 0..3 of water (.vtk), cloth and plate (.vtk + .obj)";
}

struct BadScene {
  std::string name;
  std::function<void(nlohmann::json&)> edit;
  std::string message;  // what stderr must say
  std::string also = "";  // and this too, when not empty (the limit to raise)
};

// Each case: small_scene() edited, `drench run` exits 2 within 20 s naming the key (message), the file, and
// starts nothing (no output directory).
// The rest of the first line of `log` that starts with `prefix` ("" when none does).
std::string first_line_after(const std::string& log, const std::string& prefix) {
  std::istringstream in(log);
  for (std::string line; std::getline(in, line);)
    if (line.rfind(prefix, 0) == 0) return line.substr(prefix.size());
  return "";
}

void expect_refused(const RunDir& d, const std::vector<BadScene>& cases) {
  for (const BadScene& c : cases) {
    nlohmann::json j = small_scene();
    c.edit(j);
    const fs::path scene = d.scene(j, c.name + ".json");
    const fs::path out = d.dir / ("out_" + c.name);
    Child run({kBin + "/drench", "run", scene.string(), "--out", out.string()}, d.dir / (c.name + ".log"));
    EXPECT_EQ(run.wait_for(20s), 2) << c.name << ": " << run.log();
    EXPECT_NE(run.log().find(c.message), std::string::npos) << c.name << ": " << run.log();
    EXPECT_NE(run.log().find(c.also), std::string::npos) << c.name << ": " << run.log();
    EXPECT_NE(run.log().find(scene.string()), std::string::npos)
        << c.name << " does not name the file: " << run.log();
    EXPECT_FALSE(fs::exists(out)) << c.name << ": something started";
    // drench check gives the same exit code and the same message (after its own prefix).
    Child check({kBin + "/drench", "check", scene.string()}, d.dir / (c.name + ".check.log"));
    EXPECT_EQ(check.wait_for(20s), 2) << c.name << ": " << check.log();
    const std::string run_says = first_line_after(run.log(), "drench run: ");
    EXPECT_FALSE(run_says.empty()) << c.name << ": " << run.log();
    EXPECT_EQ(first_line_after(check.log(), "drench check: "), run_says) << c.name;
  }
}

// The .vtk frames of `participant` in a run's frames/ folder, and those its .vtk.series lists.
std::pair<std::set<std::string>, std::set<std::string>> frames_on_disk_and_listed(const fs::path& frames,
                                                                               const std::string& participant) {
  std::set<std::string> on_disk, listed;
  for (const auto& e : fs::directory_iterator(frames)) {
    const std::string n = e.path().filename();
    if (n.rfind(participant + "_", 0) == 0 && e.path().extension() == ".vtk") on_disk.insert(n);
  }
  std::ifstream in(frames / (participant + ".vtk.series"));
  const nlohmann::json series = nlohmann::json::parse(in);
  for (const auto& f : series["files"]) listed.insert(f["name"].get<std::string>());
  return {on_disk, listed};
}

// A rerun into a used output folder leaves only its own frames there (ParaView and a glob would otherwise
// pick up the earlier run's last frames), keeps files that are not drench's, and --set before the scene
// path takes one value (it used to swallow the path).
TEST(DrenchRunOutput, a_rerun_into_a_used_folder_leaves_only_its_own_frames) {
  Watchdog dog(120s, "rerun into a used folder");
  RunDir d("rerun");
  const fs::path scene = d.scene(small_scene()), out = d.dir / "o";
  Child first({kBin + "/drench", "run", scene.string(), "--out", out.string(), "--quiet"}, d.dir / "first.log",
              {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(first.wait_for(60s), 0) << first.log();
  std::ofstream(out / "notes.txt") << "kept\n";
  const auto [before, listed_before] = frames_on_disk_and_listed(out / "frames", "water");
  Child second({kBin + "/drench", "run", "--set", "time.end=0.02", scene.string(), "--out", out.string()},
               d.dir / "second.log", {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(second.wait_for(60s), 0) << second.log();
  const auto [after, listed_after] = frames_on_disk_and_listed(out / "frames", "water");
  EXPECT_GT(before.size(), after.size()) << "the first run must have written more frames (positive control)";
  EXPECT_EQ(before, listed_before);
  EXPECT_EQ(after, listed_after) << "frames of the earlier run were left beside the series";
  EXPECT_NE(second.log().find("files of an earlier run"), std::string::npos) << second.log();
  EXPECT_TRUE(fs::exists(out / "notes.txt"));
  std::ifstream in(out / "summary.json");
  EXPECT_NEAR(nlohmann::json::parse(in)["simulated_time"].get<double>(), 0.02, 1e-9);
}

// Exit codes (DESIGN): 2 for input that is not what it should be, whichever command reads it (a malformed
// particle file, mesh or query file), 5 for a failure of drench itself (here a broken installation: drench run
// without the drench-coupler beside it).
TEST(DrenchExitCodes, bad_files_give_2_naming_the_file_and_a_broken_installation_5) {
  Watchdog dog(60s, "exit codes");
  RunDir d("exit_codes");
  std::ofstream(d.dir / "bad.vtk") << "# vtk DataFile Version 3.0\nnot a particle file\nASCII\nDATASET POLYDATA\nPOINTS x double\n";
  std::ofstream(d.dir / "bad.obj") << "v 0 0 0\nv 1 0 0\nf 1 2 9\n";
  std::ofstream(d.dir / "good.obj") << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  std::ofstream(d.dir / "bad.csv") << "this,is,not\na,query,file\n";
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{kBin + "/drench", "reconstruct", (d.dir / "bad.vtk").string(), "-r", "0.0025", "-o",
        (d.dir / "s.obj").string()},
       "bad.vtk"},
      {{kBin + "/drench", "intersections", (d.dir / "bad.obj").string(), (d.dir / "good.obj").string()},
       "bad.obj"},
      {{kBin + "/drench", "ccd-bench", (d.dir / "bad.csv").string()}, "bad.csv"},
  };
  int k = 0;
  for (const auto& [argv, file] : bad) {
    Child c(argv, d.dir / ("bad" + std::to_string(k++) + ".log"));
    EXPECT_EQ(c.wait_for(20s), 2) << c.log();
    EXPECT_NE(c.log().find(file), std::string::npos) << "the message names the file: " << c.log();
    EXPECT_EQ(c.log().find("internal error"), std::string::npos) << c.log();
  }
  // Positive control of the other side: the good mesh against itself is read and counted (exit 0).
  Child ok({kBin + "/drench", "intersections", (d.dir / "good.obj").string(), (d.dir / "good.obj").string()},
           d.dir / "ok.log");
  EXPECT_EQ(ok.wait_for(20s), 0) << ok.log();
  // drench alone in a folder: it cannot start drench-coupler, which is drench's failure, not the scene's.
  fs::create_directories(d.dir / "lonely");
  fs::copy_file(kBin + "/drench", d.dir / "lonely" / "drench");
  Child lonely({(d.dir / "lonely" / "drench").string(), "run", d.scene(small_scene()).string(), "--out",
                (d.dir / "o").string()},
               d.dir / "lonely.log");
  EXPECT_EQ(lonely.wait_for(20s), 5) << lonely.log();
  EXPECT_NE(lonely.log().find("drench-coupler"), std::string::npos) << lonely.log();
}

TEST(DrenchRunBadInput, bad_scenes_are_refused_with_exit_2_before_anything_starts) {
  Watchdog dog(60s, "bad scenes");
  RunDir d("bad");
  const std::vector<BadScene> cases = {
      {"unknown_key", [](nlohmann::json& j) { j["coupling"]["stifness"] = 1; },
       "'coupling.stifness' is not a known key here"},
      {"unknown_solver", [](nlohmann::json& j) { j["participants"][1]["solver"] = "fem"; },
       "'participants[1].solver' is 'fem', expected sph | cloth | mesh | external"},
      {"wrong_type", [](nlohmann::json& j) { j["time"]["dt"] = "fast"; }, "'time.dt' must be a number"},
      {"missing_file", [](nlohmann::json& j) { j["participants"][2]["mesh"] = {{"obj", "nowhere.obj"}}; },
       "'participants[2].mesh.obj' names a file that does not exist"},
      {"not_finite", [](nlohmann::json& j) { j["participants"][0]["blocks"][0]["velocity"][1] = 123456789; },
       "not valid JSON: number overflow parsing '1e999'"},
      {"zero_size", [](nlohmann::json& j) { j["participants"][0]["spacing"] = 0; },
       "'participants[0].spacing' must be positive"},
      {"negative_size", [](nlohmann::json& j) { j["coupling"]["thickness"] = -0.001; },
       "'coupling.thickness' must be positive"},
      {"relaxation_above_1", [](nlohmann::json& j) { j["coupling"]["relaxation"] = 2; },
       "'coupling.relaxation' must be in (0, 1]"},  // it used to name 'relaxation' alone
      {"pinned_out_of_range", [](nlohmann::json& j) { j["participants"][1]["pinned"] = {0, 5000}; },
       "'cloth.pinned' lists vertex 5000"},
  };
  expect_refused(d, cases);
  // --set goes through the same checks.
  const fs::path scene = d.scene(small_scene());
  Child run({kBin + "/drench", "run", scene.string(), "--set", "time.end=-1", "--out", (d.dir / "o").string()},
            d.dir / "set.log");
  EXPECT_EQ(run.wait_for(20s), 2) << run.log();
  EXPECT_NE(run.log().find("'time.end' must be positive"), std::string::npos) << run.log();
  Child nan({kBin + "/drench", "run", scene.string(), "--set", "participants.water.spacing=nan"}, d.dir / "nan.log");
  EXPECT_EQ(nan.wait_for(20s), 2) << nan.log();
  EXPECT_NE(nan.log().find("'participants[0].spacing' must be a number, not \"nan\""), std::string::npos) << nan.log();
}

// Scenes every check of the scene file passed, that then failed after every process started (a degenerate
// triangle, an overflowing direction, a 17th participant, non-finite masses or motion: exit 1 or SIGFPE
// of drench-sph), or ran with a wrapped integer (pinned 2^32 pinned vertex 0; 10^13 ms, a wrong message).
TEST(DrenchRunFaultInput, scenes_that_cannot_run_are_refused_before_anything_starts) {
  Watchdog dog(90s, "scenes that cannot run");
  RunDir d("cannot_run");
  std::ofstream(d.dir / "degenerate.obj") << "v 0 0 0\nv 0.1 0 0\nv 0.2 0 0\nv 0 0 0.1\nf 1 2 3\nf 1 2 4\n";
  const auto jet = [](nlohmann::json& j, const nlohmann::json& direction) {
    j["participants"][0]["emitters"] = nlohmann::json::parse(R"([{"center": [0, 0.1, 0], "speed": 1.0}])");
    j["participants"][0]["emitters"][0]["direction"] = direction;
  };
  expect_refused(
      d,
      {
          {"degenerate_cloth_triangle",
           [&](nlohmann::json& j) {
             j["participants"][1]["mesh"] = {{"obj", (d.dir / "degenerate.obj").string()}};
             j["participants"][1]["pinned"] = nlohmann::json::array({0});
           },
           "'participants[1].mesh.obj' triangle 0 (vertices 0, 1, 2) has zero area"},
          {"jet_direction_overflows",
           [&](nlohmann::json& j) {
             jet(j, {1.5e308, 1.5e308, 0});
           },
           "'participants[0].emitters[0].direction' must have a finite length"},
          {"jet_direction_zero",
           [&](nlohmann::json& j) {
             jet(j, {0, 0, 0});
           },
           "'participants[0].emitters[0].direction' must not be zero"},
          {"more_participants_than_slots",
           [](nlohmann::json& j) {
             for (int i = 0; i < 15; ++i) {
               nlohmann::json plate = j["participants"][2];
               plate["name"] = "plate" + std::to_string(i);
               j["participants"].push_back(plate);
             }
           },
           "'participants' lists 18 participants, more than a session's 16"},
          {"density_overflows", [](nlohmann::json& j) { j["participants"][0]["density"] = 1e300; },
           "'participants[0].density' gives particles of 1e+294 kg"},
          {"density_underflows", [](nlohmann::json& j) { j["participants"][0]["density"] = 1e-300; },
           "'participants[0].density' gives particles of 1e-306 kg"},
          {"window_overflows", [](nlohmann::json& j) { j["time"]["dt"] = j["time"]["end"] = 1e300; },
           "'time.dt' moves the state by"},
          {"run_overflows",
           [](nlohmann::json& j) {
             j["time"] = {{"dt", 1e20}, {"end", 1e25}};
           },
           "'time.end' lets speeds reach"},
          {"thickness_wider_than_the_scene", [](nlohmann::json& j) { j["coupling"]["thickness"] = 1e308; },
           "'coupling.thickness' is 1e+308 m, wider than the whole scene"},
          {"pinned_beyond_int",
           [](nlohmann::json& j) { j["participants"][1]["pinned"] = nlohmann::json::parse("[4294967296]"); },
           "'participants[1].pinned' must be an integer in [0, 1000000000], not 4294967296"},
          {"join_timeout_overflows",
           [](nlohmann::json& j) { j["runtime"]["join_timeout_ms"] = 10000000000000L; },
           "'runtime.join_timeout_ms' must be an integer in [1, 1000000000], not 10000000000000"},
          {"numeric_participant_name", [](nlohmann::json& j) { j["participants"][1]["name"] = 5; },
           "'participants[1].name' must be a string, not 5"},
      });
}

// Work without bound: spacing 1e-6, a huge container, a jet of radius 1e6, 10^9 substeps or a 4096 x 4096
// cloth ran until memory or patience ended; spacing 1e-12 or blocks at 1e300 gave exit 0 with an empty
// fluid (an int overflow); a tiny dt wrapped the window count. Each is refused naming the key that asks too
// much and the runtime limit that would allow it.
TEST(DrenchRunFaultInput, scenes_that_ask_too_much_are_refused_naming_the_key_and_the_limit_to_raise) {
  Watchdog dog(90s, "scenes that ask too much");
  RunDir d("too_much");
  const auto water = [](nlohmann::json& j) -> nlohmann::json& { return j["participants"][0]; };
  expect_refused(
      d,
      {
          {"spacing_1e-6", [&](nlohmann::json& j) { water(j)["spacing"] = 1e-6; },
           "'participants[0].blocks[0]' asks for about 2.56e+14 particles", "raise 'runtime.max_particles'"},
          {"spacing_1e-12", [&](nlohmann::json& j) { water(j)["spacing"] = 1e-12; },
           "'participants[0].blocks[0]' asks for about 2.56e+32 particles", "raise 'runtime.max_particles'"},
          {"blocks_at_1e300",
           [&](nlohmann::json& j) {
             water(j)["blocks"] =
                 nlohmann::json::parse(R"([{"min": [1e300, 1e300, 1e300], "max": [2e300, 2e300, 2e300]}])");
           },
           "'participants[0].blocks[0]' asks for about inf particles", "raise 'runtime.max_particles'"},
          {"huge_container",
           [&](nlohmann::json& j) {
             water(j)["container"] = {{"min", {-1000, -1000, -1000}}, {"max", {1000, 1000, 1000}}};
           },
           "'participants[0].container' asks for about", "raise 'runtime.max_particles'"},
          {"jet_radius_1e6",
           [&](nlohmann::json& j) {
             water(j)["emitters"] = nlohmann::json::parse(
                 R"([{"center": [0, 0.1, 0], "direction": [0, -1, 0], "radius": 1e6}])");
           },
           "'participants[0].emitters[0]' asks for about", "raise 'runtime.max_particles'"},
          {"substeps_1e9", [](nlohmann::json& j) { j["participants"][1]["substeps"] = 1000000000; },
           "'participants[1].substeps' asks for about 3e+10 steps", "raise 'runtime.max_steps'"},
          {"dt_1e-300", [](nlohmann::json& j) { j["time"]["dt"] = 1e-300; }, "'time.dt' asks for about",
           "raise 'runtime.max_steps'"},
          {"cloth_4096x4096",
           [](nlohmann::json& j) {
             j["participants"][1]["mesh"]["grid"]["cells"] = {4096, 4096};
           },
           "'participants[1].mesh.grid.cells' asks for about 1.68e+07 mesh vertices",
           "raise 'runtime.max_cloth_vertices'"},
          {"surface_cells_1e-6",
           [](nlohmann::json& j) {
             j["surface"] = {{"cell_size", 1e-6}};
           },
           "'surface.cell_size' asks for about", "raise 'runtime.max_surface_cells'"},
          {"memory_over_a_lowered_limit",
           [&](nlohmann::json& j) {
             water(j)["spacing"] = 0.001;
             j["runtime"]["max_memory_mb"] = 100;
           },
           "'participants[0].blocks[0]' asks for about 262 MB of memory", "raise 'runtime.max_memory_mb'"},
          {"particles_over_a_lowered_limit", [](nlohmann::json& j) { j["runtime"]["max_particles"] = 100; },
           "'participants[0].blocks[0]' asks for about 256 particles",
           "more than runtime.max_particles = 100"},
          {"spacing_wider_than_the_block", [&](nlohmann::json& j) { water(j)["spacing"] = 1e308; },
           "'participants[0].blocks[0]' holds no particle"},
      });
  // The estimate of the scene as it is: 8 x 4 x 8 particles, 11 x 11 + 3 x 3 vertices, 30 windows.
  Child check({kBin + "/drench", "check", d.scene(small_scene()).string()}, d.dir / "check.log");
  EXPECT_EQ(check.wait_for(20s), 0) << check.log();
  EXPECT_NE(check.log().find("particles 256 (10000000), mesh vertices 130 (1000000), steps 30 (10000000)"),
            std::string::npos)
      << check.log();
}

// The checks live in the scene module: drench-coupler and every adapter refuse the same scenes, exit 2
// naming the key and the file. --set into a participant index beyond any integer, or past a participant
// whose name is a number, aborted each of them (SIGABRT: stoul, a JSON type error; drench run said only
// "stoul"); DRENCH_JOIN_TIMEOUT_MS=10^13 overflowed to an immediate timeout.
TEST(DrenchRunFaultInput, every_process_refuses_the_same_scenes_and_set_paths_naming_the_key) {
  Watchdog dog(120s, "every process refuses");
  RunDir d("every_process");
  nlohmann::json big = small_scene(), numeric = small_scene();
  big["participants"][1]["mesh"]["grid"]["cells"] = {4096, 4096};
  numeric["participants"][0]["name"] = 5;
  struct Case {
    fs::path scene;
    std::vector<std::string> set;
    std::string message;
  };
  const std::vector<Case> cases = {
      {d.scene(big, "big.json"),
       {},
       "'participants[1].mesh.grid.cells' asks for about 1.68e+07 mesh vertices"},
      {d.scene(small_scene(), "index.json"),
       {"--set", "participants.99999999999999999999999.x=1"},
       "--set 'participants.99999999999999999999999.x=1': no element 'participants.99999999999999999999999'"},
      {d.scene(numeric, "numeric.json"),
       {"--set", "participants.cloth.stretch=100"},
       "'participants[0].name' must be a string, not 5"},
  };
  const std::string uri = "shm://refuse-" + std::to_string(getpid());
  for (const Case& c : cases) {
    const std::vector<std::vector<std::string>> commands = {
        {kBin + "/drench", "run", c.scene.string(), "--out", (d.dir / "out").string()},
        {kBin + "/drench-coupler", c.scene.string(), "--uri", uri},
        {kBin + "/drench-sph", c.scene.string(), "--participant", "water", "--uri", uri},
        {kBin + "/drench-cloth", c.scene.string(), "--participant", "cloth", "--uri", uri},
        {kBin + "/drench-mesh", c.scene.string(), "--participant", "plate", "--uri", uri},
    };
    for (std::vector<std::string> command : commands) {
      command.insert(command.end(), c.set.begin(), c.set.end());
      Child p(command, d.dir / "process.log");
      EXPECT_EQ(p.wait_for(20s), 2) << command[0] << " " << c.scene << ": " << p.log();
      EXPECT_NE(p.log().find(c.message), std::string::npos) << command[0] << ": " << p.log();
      EXPECT_NE(p.log().find(c.scene.string()), std::string::npos)
          << command[0] << " does not name the file: " << p.log();
    }
  }
  EXPECT_FALSE(fs::exists(d.dir / "out")) << "something started";
  Child mesh({kBin + "/drench-mesh", cases[1].scene.string(), "--participant", "plate", "--uri", uri},
             d.dir / "join.log", {"DRENCH_JOIN_TIMEOUT_MS=10000000000000"});
  EXPECT_EQ(mesh.wait_for(20s), 2) << mesh.log();
  EXPECT_NE(mesh.log().find("DRENCH_JOIN_TIMEOUT_MS='10000000000000' is not an integer in [1, 1000000000]"),
            std::string::npos)
      << mesh.log();
}

// A reference adapter started by hand (no drench run, no DRENCH_*_MS in its environment) takes its deadlines
// from the scene's runtime block, as the daemon does; the environment still overrides them.
TEST(DrenchRunRuntime, an_adapter_started_by_hand_waits_for_the_scenes_join_timeout) {
  Watchdog dog(40s, "adapter join timeout");
  RunDir d("join_timeout");
  nlohmann::json j = small_scene();
  j["runtime"]["join_timeout_ms"] = 300;
  const fs::path scene = d.scene(j);
  auto join = [&](const std::string& tag, std::vector<std::string> env) {
    const std::string uri = "shm://drench-join-" + tag + "-" + std::to_string(getpid());
    const auto t = std::chrono::steady_clock::now();
    Child mesh({kBin + "/drench-mesh", scene.string(), "--participant", "plate", "--uri", uri},
               d.dir / (tag + ".log"), env);
    const std::optional<int> rc = mesh.wait_for(30s);
    const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
    EXPECT_TRUE(rc && *rc != 0) << tag << ": joined a session nobody serves: " << mesh.log();
    return took;
  };
  const double scene_says = join("scene", {});
  EXPECT_LT(scene_says, 5.0) << "the default join timeout is 20 s; the scene asks for 0.3 s";
  const double env_says = join("env", {"DRENCH_JOIN_TIMEOUT_MS=2500"});
  EXPECT_GT(env_says, 2.4) << "DRENCH_JOIN_TIMEOUT_MS overrides the scene";
  EXPECT_LT(env_says, 10.0);
}

TEST_P(DrenchRun, a_child_killed_mid_run_stops_the_run_within_2s_leaving_nothing_behind) {
  Watchdog dog(90s, "drench run kill");
  RunDir d("kill_" + GetParam());
  nlohmann::json j = small_scene();
  j["time"]["end"] = 4.0;  // long enough to be killed in the middle
  const fs::path scene = d.scene(j);
  Child run({kBin + "/drench", "run", scene.string(), "--transport", GetParam(), "--out", (d.dir / "out").string()},
            d.dir / "run.log");
  // Wait until windows run, then kill the cloth adapter.
  pid_t victim = -1;
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in(d.dir / "out" / "logs" / "progress.json");
    const auto p = nlohmann::json::parse(in, nullptr, false);
    if (!p.is_discarded() && p.value("window", 0) > 5) {
      for (pid_t c : children_of(run.pid()))
        if (command_of(c).find("drench-cloth") != std::string::npos) victim = c;
      break;
    }
    std::this_thread::sleep_for(20ms);
  }
  ASSERT_GT(victim, 0) << "no drench-cloth child found running: " << run.log();
  const auto children = children_of(run.pid());
  kill(victim, SIGKILL);
  const auto rc = run.wait_for(2500ms);
  ASSERT_TRUE(rc.has_value()) << "drench run still running 2 s after its cloth was killed";
  EXPECT_NE(*rc, 0);
  EXPECT_NE(run.log().find("cloth"), std::string::npos) << run.log();
  for (pid_t c : children) EXPECT_NE(kill(c, 0), 0) << "child " << c << " (" << command_of(c) << ") still exists";
  EXPECT_TRUE(drench_segments(run.pid()).empty());
  EXPECT_TRUE(fs::exists(d.dir / "out" / "frames" / "water_00000.vtk")) << "frames written so far were lost";
}

TEST_P(DrenchRun, ctrl_c_stops_every_child_and_keeps_the_frames) {
  Watchdog dog(90s, "drench run interrupt");
  RunDir d("int_" + GetParam());
  nlohmann::json j = small_scene();
  j["time"]["end"] = 4.0;
  const fs::path scene = d.scene(j);
  Child run({kBin + "/drench", "run", scene.string(), "--transport", GetParam(), "--out", (d.dir / "out").string()},
            d.dir / "run.log");
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  for (;;) {
    std::ifstream in(d.dir / "out" / "logs" / "progress.json");
    const auto p = nlohmann::json::parse(in, nullptr, false);
    if (!p.is_discarded() && p.value("window", 0) > 15) break;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << run.log();
    std::this_thread::sleep_for(20ms);
  }
  const auto children = children_of(run.pid());
  run.signal(SIGINT);
  const auto rc = run.wait_for(5s);
  ASSERT_TRUE(rc.has_value());
  EXPECT_EQ(*rc, 130) << run.log();
  for (pid_t c : children) EXPECT_NE(kill(c, 0), 0) << "child " << c << " still exists";
  EXPECT_TRUE(drench_segments(run.pid()).empty());
  EXPECT_TRUE(fs::exists(d.dir / "out" / "frames" / "water_00001.vtk")) << run.log();
}

// --- faults: a killed launcher, deep JSON -------------------------------------------------------------

class DrenchRunFault : public ::testing::TestWithParam<std::string> {};

// SIGKILL of `drench run` left the coupler and the adapters running to the end of the scene. This process
// becomes a subreaper, so the orphans come to it: it reaps each one and so knows when each ended.
TEST_P(DrenchRunFault, sigkill_of_drench_run_ends_every_child_within_2s_and_removes_the_segments) {
  Watchdog dog(90s, "drench run sigkill");
  RunDir d("launcher_" + GetParam());
  nlohmann::json j = small_scene();
  j["time"]["end"] = 4.0;
  const fs::path scene = d.scene(j), out = d.dir / "out";
  ASSERT_EQ(prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  Child run({kBin + "/drench", "run", scene.string(), "--transport", GetParam(), "--out", out.string()},
            d.dir / "run.log");
  ASSERT_TRUE(wait_for_progress(out, 5, 30s)) << run.log();
  std::vector<pid_t> orphans = children_of(run.pid());
  ASSERT_EQ(orphans.size(), 4u) << "drench-coupler and three adapters";
  pid_t coupler = -1;
  for (pid_t p : orphans)
    if (command_of(p).find("drench-coupler") != std::string::npos) coupler = p;
  const auto t_kill = std::chrono::steady_clock::now();
  run.signal(SIGKILL);
  ASSERT_TRUE(run.wait_for(2s).has_value());
  std::map<pid_t, int> ended;  // pid -> exit code or 128 + signal
  double last = 0;
  while (ended.size() < orphans.size() && std::chrono::steady_clock::now() - t_kill < 3s) {
    for (pid_t p : orphans) {
      int st = 0;
      if (!ended.count(p) && waitpid(p, &st, WNOHANG) == p) {
        ended[p] = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        last = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
      }
    }
    std::this_thread::sleep_for(2ms);
  }
  for (pid_t p : orphans)
    if (!ended.count(p)) {
      ADD_FAILURE() << "pid " << p << " (" << command_of(p) << ") still runs 3 s after drench run was killed";
      kill(p, SIGKILL);
      waitpid(p, nullptr, 0);
    }
  prctl(PR_SET_CHILD_SUBREAPER, 0);
  ASSERT_EQ(ended.size(), orphans.size());
  std::printf("every child of drench run ended %.3f s after its SIGKILL (%s)\n", last, GetParam().c_str());
  RecordProperty("seconds_to_last_child", std::to_string(last));
  EXPECT_LT(last, 2.0);
  // The coupler ends the session itself (it handles SIGTERM and watches its parent), naming the launcher.
  EXPECT_EQ(ended[coupler], 3);
  EXPECT_NE(
      read_file(out / "logs" / "coupler.log").find("drench run (pid " + std::to_string(run.pid()) + ")"),
      std::string::npos)
      << read_file(out / "logs" / "coupler.log");
  EXPECT_TRUE(drench_segments(run.pid()).empty());
}

INSTANTIATE_TEST_SUITE_P(Transports, DrenchRunFault, ::testing::Values("shm", "dds"));

// A coupler that is stopped after every participant ended well is noticed by no peer (none is left), so drench
// run itself gives it the longer of the join and window timeouts (and two heartbeats), then stops it and exits 3
// naming it. Here the only participant is an external command that ends at once; the coupler, waiting for it
// to join, is stopped before its own 1 s join timeout.
TEST(DrenchRunFault, a_coupler_stopped_after_every_participant_ended_is_stopped_and_named) {
  Watchdog dog(60s, "stopped coupler after the participants");
  RunDir d("stopped_coupler");
  nlohmann::json j = small_scene();
  j["participants"] = nlohmann::json::array(
      {{{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"command", {"/bin/true"}}}});
  j["runtime"] = {{"join_timeout_ms", 1000}, {"window_timeout_ms", 1000}, {"heartbeat_ms", 200}};
  const fs::path scene = d.scene(j), out = d.dir / "out";
  const auto t0 = std::chrono::steady_clock::now();
  Child run({kBin + "/drench", "run", scene.string(), "--out", out.string()}, d.dir / "run.log");
  const pid_t coupler = wait_for_child(run.pid(), "drench-coupler", 5s);
  ASSERT_GT(coupler, 0) << run.log();
  ASSERT_EQ(kill(coupler, SIGSTOP), 0);
  const auto rc = run.wait_for(20s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(rc.has_value()) << "drench run waited for the stopped coupler: " << run.log();
  EXPECT_EQ(*rc, 3) << run.log();
  EXPECT_NE(run.log().find("drench-coupler did not end within"), std::string::npos) << run.log();
  std::printf("drench run ended %.2f s after it started (linger 1.4 s)\n", took);
  EXPECT_NE(kill(coupler, 0), 0) << "the stopped coupler still exists";
  EXPECT_TRUE(drench_segments(run.pid()).empty());
}

// 100,000 nested brackets overflowed the stack of every process that read the scene (dump() in an error
// message, a recursive copy). Refused while parsing, with exit 2 naming the file, by each of them.
TEST(DrenchRunFaultInput, json_nested_100000_deep_is_refused_with_exit_2_by_every_process) {
  Watchdog dog(90s, "deep json");
  RunDir d("deep");
  std::string text = small_scene().dump();
  text.insert(text.size() - 1, ", \"deep\": " + std::string(100000, '[') + std::string(100000, ']'));
  const fs::path scene = d.dir / "deep.json";
  std::ofstream(scene) << text;
  const std::string uri = "shm://deep-" + std::to_string(getpid());
  const std::vector<std::vector<std::string>> commands = {
      {kBin + "/drench", "run", scene.string(), "--out", (d.dir / "out").string()},
      {kBin + "/drench-coupler", scene.string(), "--uri", uri},
      {kBin + "/drench-sph", scene.string(), "--participant", "water", "--uri", uri},
      {kBin + "/drench-cloth", scene.string(), "--participant", "cloth", "--uri", uri},
      {kBin + "/drench-mesh", scene.string(), "--participant", "plate", "--uri", uri},
      // --set values go through the same parser (60,000 levels: one argument holds at most 128 KiB).
      {kBin + "/drench", "run", d.scene(small_scene()).string(), "--out", (d.dir / "out").string(), "--set",
       "coupling.deep=" + std::string(60000, '[') + std::string(60000, ']')},
  };
  for (size_t i = 0; i < commands.size(); ++i) {
    Child c(commands[i], d.dir / ("deep" + std::to_string(i) + ".log"));
    const auto rc = c.wait_for(30s);
    ASSERT_TRUE(rc.has_value()) << commands[i][0];
    EXPECT_EQ(*rc, 2) << commands[i][0] << " " << commands[i][1] << ":\n" << c.log().substr(0, 2000);
    EXPECT_NE(c.log().find("nesting deeper than 64 levels"), std::string::npos) << c.log().substr(0, 2000);
    EXPECT_NE(c.log().find(i + 1 < commands.size() ? scene.string() : (d.dir / "scene.json").string()),
              std::string::npos)
        << "the message does not name the file: " << c.log().substr(0, 2000);
  }
  EXPECT_FALSE(fs::exists(d.dir / "out")) << "something started";
}

INSTANTIATE_TEST_SUITE_P(Transports, DrenchRun, ::testing::Values("shm", "dds"));

}  // namespace
}  // namespace drench::test
