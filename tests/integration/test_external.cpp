// External participants (solver "external") and the Python module (python/drench.py): the Python solver
// dummy against drench-coupler stops on the C plate at the documented height; errors of the library reach
// Python naming the peer; a Python fluid on a wet cloth takes the mass changes; a Python fluid in the
// boundary-particle baseline reads the cloth's samples and its reactions move the cloth (none: refused);
// `drench run examples/external_python.json` starts the Python fluid from its
// command (shm and dds) and the plate stops it; an external participant without a command is started from
// the instructions drench run prints; bad external entries are refused, exit 2, naming the key.
// Each test under a watchdog; every child reaped, no segment left.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "child_process.hpp"
#include "drench/io/obj.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;
const std::string kSource = DRENCH_SOURCE_DIR, kPython = DRENCH_PYTHON;
const std::string kDdsConfig = "CYCLONEDDS_URI=file://" DRENCH_DDS_LOOPBACK_CONFIG;

// Why the Python tests cannot run here, or empty when they can (Debian's python3 with python3-numpy).
std::string python_missing() {
  static const std::string why = [] {
    if (access(kPython.c_str(), X_OK) != 0) return kPython + " is missing";
    const fs::path log = fs::temp_directory_path() / ("drench_numpy_" + std::to_string(getpid()) + ".log");
    Child c({kPython, "-c", "import numpy"}, log);
    const auto rc = c.wait_for(30s);
    fs::remove(log);
    return rc == 0 ? std::string() : kPython + " has no numpy (install python3-numpy)";
  }();
  return why;
}

#define SKIP_WITHOUT_NUMPY()                                          \
  if (const std::string why = python_missing(); !why.empty()) GTEST_SKIP() << why

struct TempDir {
  fs::path dir;
  explicit TempDir(const std::string& name)
      : dir(fs::temp_directory_path() / ("drench_external_" + std::to_string(getpid()) + "_" + name)) {
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~TempDir() {
    if (!::testing::Test::HasFailure()) fs::remove_all(dir);
  }
  fs::path write(const nlohmann::json& j, const std::string& name) const {
    std::ofstream(dir / name) << j.dump(2);
    return dir / name;
  }
};

nlohmann::json read_json(const fs::path& f) {
  std::ifstream in(f);
  return nlohmann::json::parse(in);
}

// The dummies' documented result: "lowest particle at y = 0.000997" with h = 0.001 (free fall would end
// 2.9 cm below the plate at y = 0).
void expect_documented_height(const std::string& log) {
  const size_t at = log.find("lowest particle at y = ");
  ASSERT_NE(at, std::string::npos) << log;
  EXPECT_NEAR(std::stod(log.substr(at + 23)), 0.000997, 1e-6) << log;
}

// Both ways of taking the corrections: the record array (numpy) and advance_apply (the library).
class ExternalPythonDummy : public ::testing::TestWithParam<std::string> {};

TEST_P(ExternalPythonDummy, stops_on_the_c_plate_at_the_documented_height) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(60s, "python dummy");
  TempDir d("dummy" + GetParam());
  const std::string session = "pydummy" + GetParam() + "_" + std::to_string(getpid()), uri = "shm://" + session;
  const std::vector<std::string> env = {"DRENCH_LIBRARY=" DRENCH_LIBRARY};
  Child daemon({kBin + "/drench-coupler", kSource + "/examples/dummy_plate.json", "--uri", uri, "--summary",
                (d.dir / "summary.json").string()},
               d.dir / "coupler.log");
  std::vector<std::string> argv = {kPython, kSource + "/python/solverdummy.py", "water", uri};
  if (GetParam() == "apply") argv.push_back("--apply");
  Child water(argv, d.dir / "water.log", env);
  Child plate({kBin + "/drench-solverdummy-c", "plate", uri}, d.dir / "plate.log");
  ASSERT_EQ(daemon.wait_for(40s), 0) << daemon.log();
  ASSERT_EQ(water.wait_for(10s), 0) << water.log();
  ASSERT_EQ(plate.wait_for(5s), 0) << plate.log();
  expect_documented_height(water.log());
  const nlohmann::json sum = read_json(d.dir / "summary.json");
  EXPECT_EQ(sum["leaks"], 0);
  EXPECT_EQ(sum["windows"], 100);
  EXPECT_GT(sum["coupling"]["contacts"].get<long>(), 0);
  EXPECT_TRUE(leftover_segments(session).empty());
}

INSTANTIATE_TEST_SUITE_P(Corrections, ExternalPythonDummy, ::testing::Values("records", "apply"));

// drench_last_error() becomes the exception's text: here the missing peer, drench-coupler.
TEST(ExternalPython, library_errors_are_python_exceptions_naming_the_peer) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(30s, "python error");
  TempDir d("error");
  const std::string session = "pynobody_" + std::to_string(getpid());
  Child water({kPython, kSource + "/python/solverdummy.py", "water", "shm://" + session}, d.dir / "water.log",
              {"DRENCH_LIBRARY=" DRENCH_LIBRARY, "DRENCH_JOIN_TIMEOUT_MS=300"});
  ASSERT_EQ(water.wait_for(20s), 3) << water.log();
  EXPECT_NE(water.log().find("water: participant 'water': no drench-coupler for session '" + session + "'"),
            std::string::npos)
      << water.log();
  EXPECT_EQ(water.log().find("Traceback"), std::string::npos) << water.log();
  EXPECT_TRUE(leftover_segments(session).empty());
}

// Wetting with a Python fluid: the reference cloth absorbs water, the coupler sends the fluid its particles'
// new masses (drench.Participant.mass_changes()), and what the Python fluid holds at the end plus what the
// cloth absorbed is what it started with (100 particles of 1 g).
TEST(ExternalPython, a_python_fluid_loses_to_a_wet_cloth_what_the_cloth_absorbs) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(60s, "python fluid on a wet cloth");
  TempDir d("wet");
  const nlohmann::json j = {
      {"name", "pywet"},
      {"time", {{"dt", 0.001}, {"end", 0.1}}},
      {"coupling", {{"thickness", 0.001}}},
      {"wetting", {{"absorption", 200}, {"capacity", 10}}},
      {"participants",
       {{{"name", "water"},
         {"solver", "external"},
         {"role", "fluid"},
         {"command", {kPython, kSource + "/python/solverdummy.py", "{name}", "{uri}"}}},
        {{"name", "cloth"},
         {"solver", "cloth"},
         {"pinned", "corners"},
         {"mesh", {{"grid", {{"center", {0, 0, 0}}, {"size", {0.2, 0.2}}, {"cells", {10, 10}}, {"normal", "y"}}}}}}}}};
  Child run({kBin + "/drench", "run", d.write(j, "wet.json").string(), "--out", (d.dir / "out").string(), "--quiet"},
            d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(run.wait_for(50s), 0) << run.log();
  const nlohmann::json sum = read_json(d.dir / "out/summary.json");
  const double absorbed = sum["wetting"]["absorbed_mass"].get<double>();
  EXPECT_GT(absorbed, 1e-3) << "the cloth absorbed nothing: the test tests nothing";
  EXPECT_TRUE(sum["wetting"]["mass_error"].is_null()) << "drench cannot see an external fluid's books";
  std::ifstream in(d.dir / "out/logs/water.log");
  const std::string log(std::istreambuf_iterator<char>(in), {});
  const size_t at = log.find("fluid mass ");
  ASSERT_NE(at, std::string::npos) << log;
  EXPECT_NEAR(std::stod(log.substr(at + 11)) + absorbed, 0.1, 1e-12) << log;
  EXPECT_TRUE(leftover_segments("pywet-" + std::to_string(run.pid())).empty());
}

// The boundary-particle baseline with a Python fluid (tests/integration/boundary_fluid.py): no gravity, a
// free 0.2 m x 0.2 m reference cloth of 2 x 2 cells at y = 0 sampled every 5 cm. The script checks in Python
// what drench.Participant.boundary_samples() gives (none before the first advance; then 9 vertices + 12
// axis-edge midpoints + 8 points on the diagonals' thirds + 8 triangle centroids = 37, on the cloth's plane,
// at rest at first; a read-only view) and that reactions() refuses before state(), a wrong count, and a
// finalized participant; it answers every sample with (0, J, 0) N s through reactions(). Here: the coupler
// received what the script sent and gave it all to the free vertices, and the cloth's centre of mass moved by
// what that momentum implies.
constexpr double kBoundaryImpulse = -1e-6;  // N s per sample and window: 3.7e-5 N s a window on 4 g of cloth
constexpr int kBoundaryWindows = 20, kBoundarySamples = 37;

nlohmann::json python_boundary_scene(const std::vector<std::string>& extra) {
  std::vector<std::string> command = {kPython, kSource + "/tests/integration/boundary_fluid.py", "{name}",
                                      "{uri}"};
  // The scene's cloth and spacing, for the script's expectations.
  for (const char* a : {"--size", "0.2", "0.2", "--cells", "2", "2", "--spacing", "0.05"})
    command.push_back(a);
  command.insert(command.end(), {"--impulse", std::to_string(kBoundaryImpulse)});
  command.insert(command.end(), extra.begin(), extra.end());
  return {
      {"name", "pyboundary"},
      {"gravity", {0, 0, 0}},
      {"time", {{"dt", 0.001}, {"end", 0.001 * kBoundaryWindows}, {"frame_every", kBoundaryWindows}}},
      {"coupling", {{"method", "boundary_particles"}, {"boundary_spacing", 0.05}}},
      {"participants",
       {{{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"command", command}},
        {{"name", "cloth"},
         {"solver", "cloth"},
         {"pinned", "none"},
         {"areal_density", 0.1},
         {"response", "lumped"},  // the node masses take the impulses: Σ m δv = Σ J exactly
         {"mesh",
          {{"grid", {{"center", {0, 0, 0}}, {"size", {0.2, 0.2}}, {"cells", {2, 2}}, {"normal", "y"}}}}}}}}};
}

// The y of a mesh's centre of mass with the lumped masses of the reference cloth (Σ incident rest area / 3).
double centre_of_mass_y(const ObjMesh& rest, const ObjMesh& now) {
  std::vector<double> w(rest.vertices.size(), 0.0);
  for (const Tri& t : rest.triangles) {
    const double area =
        0.5 *
        (rest.vertices[t[1]] - rest.vertices[t[0]]).cross(rest.vertices[t[2]] - rest.vertices[t[0]]).norm();
    for (int v : t) w[v] += area / 3;
  }
  double sum = 0, y = 0;
  for (size_t v = 0; v < w.size(); ++v) sum += w[v], y += w[v] * now.vertices[v].y();
  return y / sum;
}

TEST(ExternalPython, a_python_fluid_reads_the_boundary_samples_and_its_reactions_move_the_cloth) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(60s, "python fluid in the boundary-particle baseline");
  TempDir d("boundary");
  Child run({kBin + "/drench", "run", d.write(python_boundary_scene({}), "boundary.json").string(), "--out",
             (d.dir / "out").string(), "--quiet"},
            d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(run.wait_for(50s), 0) << run.log();
  std::ifstream in(d.dir / "out/logs/water.log");
  const std::string log(std::istreambuf_iterator<char>(in), {});
  const size_t at = log.find("sent J = [");
  ASSERT_NE(at, std::string::npos) << log;
  std::istringstream line(log.substr(at + 10));
  Vec3 sent;
  char comma;
  line >> sent.x() >> comma >> sent.y() >> comma >> sent.z();
  ASSERT_TRUE(line) << log;
  // Every window but the first (no samples yet) answers all 37 samples.
  const int windows = kBoundaryWindows - 1;
  EXPECT_NEAR(sent.y(), windows * kBoundarySamples * kBoundaryImpulse, 1e-15) << log;
  EXPECT_NE(log.find(" in 19 windows; 37 samples"), std::string::npos) << log;

  const nlohmann::json sum = read_json(d.dir / "out/summary.json");
  EXPECT_EQ(sum["coupling"]["method"], "boundary_particles");
  const nlohmann::json& b = sum["boundary_particles"];
  EXPECT_EQ(b["samples"], kBoundarySamples) << b.dump(2);
  EXPECT_EQ(b["windows_with_reactions"], windows) << b.dump(2);
  const auto vec = [](const nlohmann::json& j) {
    return Vec3(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
  };
  EXPECT_LT((vec(b["fluid_impulse"]) - sent).norm(), 1e-12 * sent.norm()) << b.dump(2);
  EXPECT_LT((vec(b["vertex_impulse"]) - sent).norm(), 1e-12 * sent.norm()) << b.dump(2);
  EXPECT_LT((vec(b["free_vertex_impulse"]) - sent).norm(), 1e-12 * sent.norm())
      << "no vertex is pinned: " << b.dump(2);

  // The cloth (4 g, no gravity) gets J / 19 in each of windows 1..19 and keeps its momentum between them:
  // its centre of mass ends dt (J / 19) (1 + 2 + ... + 19) / M = dt J 10 / M below y = 0 (1.76 mm).
  const ObjMesh rest = read_mesh_obj(d.dir / "out/frames/cloth_00000.obj");
  const ObjMesh end = read_mesh_obj(d.dir / "out/frames/cloth_00001.obj");
  ASSERT_EQ(rest.vertices.size(), 9u);
  EXPECT_EQ(centre_of_mass_y(rest, rest), 0.0);
  const double mass = 0.1 * 0.2 * 0.2;
  const double expected = 0.001 * sent.y() * 0.5 * (windows + 1) / mass;
  EXPECT_NEAR(centre_of_mass_y(rest, end), expected, 1e-6 * std::abs(expected));
  EXPECT_TRUE(leftover_segments("pyboundary-" + std::to_string(run.pid())).empty());
}

// The negative control: a Python fluid that reads the samples but reports no reactions stops the session
// naming the field (the reactions of the test above are what kept it going), and the Python fluid gets the
// coupler's word as drench.PeerFailed. drench run exits with the coupler's 2 (bad input on the wire), also
// when the cloth, told that the session ended, exits first.
TEST(ExternalPython, a_python_fluid_that_reports_no_reactions_is_refused) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(60s, "python fluid without reactions");
  TempDir d("no_reactions");
  Child run(
      {kBin + "/drench", "run", d.write(python_boundary_scene({"--no-reactions"}), "none.json").string(),
       "--out", (d.dir / "out").string(), "--quiet"},
      d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  const auto rc = run.wait_for(50s);
  ASSERT_TRUE(rc) << run.log();
  EXPECT_EQ(*rc, 2) << run.log();
  EXPECT_NE(run.log().find("drench run: drench-coupler failed with exit code 2"), std::string::npos) << run.log();
  const std::string why = "participant 'water': field 'reactions' has 0 samples, the coupler sent 37";
  EXPECT_NE(run.log().find(why), std::string::npos) << run.log();
  std::ifstream coupler(d.dir / "out/logs/coupler.log"), water(d.dir / "out/logs/water.log");
  EXPECT_NE(std::string(std::istreambuf_iterator<char>(coupler), {}).find("drench-coupler: " + why),
            std::string::npos);
  const std::string log(std::istreambuf_iterator<char>(water), {});
  EXPECT_NE(log.find("water: drench.PeerFailed: drench-coupler aborted the session: " + why),
            std::string::npos)
      << log;
  EXPECT_TRUE(leftover_segments("pyboundary-" + std::to_string(run.pid())).empty());
}

class ExternalRun : public ::testing::TestWithParam<std::string> {};

// The example as a user runs it: drench run starts the Python fluid from the scene's command (finding
// libdrench.so for it), the reference mesh adapter, and the coupler; the plate stops the water.
TEST_P(ExternalRun, the_python_example_runs_and_its_summary_shows_contacts) {
  SKIP_WITHOUT_NUMPY();
  Watchdog dog(90s, "drench run external_python.json");
  TempDir d("example_" + GetParam());
  Child run({kBin + "/drench", "run", kSource + "/examples/external_python.json", "--transport", GetParam(), "--out",
             (d.dir / "out").string()},
            d.dir / "run.log", {kDdsConfig, "OMP_NUM_THREADS=1"});
  ASSERT_EQ(run.wait_for(80s), 0) << run.log();
  const nlohmann::json sum = read_json(d.dir / "out/summary.json");
  EXPECT_EQ(sum["transport"], GetParam());
  EXPECT_GT(sum["coupling"]["contacts"].get<long>(), 0) << sum.dump(2);
  EXPECT_EQ(sum["leaks"], 0);
  EXPECT_EQ(sum["windows"], 100);
  EXPECT_EQ(sum["particles_max"], 100) << "the Python dummy's particles";
  // The Python fluid reports no energy: no ledger, and the summary says whose figures are missing.
  EXPECT_EQ(sum["energy"]["unreported"], nlohmann::json::array({"water"}));
  EXPECT_TRUE(sum["energy"]["excess_max"].is_null());
  EXPECT_EQ(sum["solvers"]["plate"]["windows"], 100) << "the reference mesh adapter's figures";
  std::ifstream in(d.dir / "out/logs/water.log");
  expect_documented_height(std::string(std::istreambuf_iterator<char>(in), {}));
  EXPECT_TRUE(leftover_segments("external_python-" + std::to_string(run.pid())).empty());
}

INSTANTIATE_TEST_SUITE_P(Transports, ExternalRun, ::testing::Values("shm", "dds"));

// An external fluid without a command and the reference plate.
nlohmann::json user_started_scene() {
  return nlohmann::json::parse(R"({
    "name": "by_hand",
    "time": { "dt": 0.001, "end": 0.1 },
    "coupling": { "thickness": 0.001 },
    "participants": [
      { "name": "water", "solver": "external", "role": "fluid" },
      { "name": "plate", "solver": "mesh", "mesh": { "obj": ")" + kSource + R"(/examples/plate.obj" } }
    ]
  })");
}

// The NAME=value words of the example line drench run prints ("  DRENCH_URI=... YOUR_SOLVER").
std::vector<std::string> printed_environment(const std::string& log) {
  const size_t at = log.find("\n  DRENCH_URI=");
  if (at == std::string::npos) return {};
  std::istringstream line(log.substr(at + 1, log.find('\n', at + 1) - at - 1));
  std::vector<std::string> env;
  for (std::string word; line >> word;)
    if (word.find('=') != std::string::npos) env.push_back(word);
  return env;
}

TEST(ExternalRun, a_participant_without_command_joins_from_the_printed_instructions) {
  Watchdog dog(60s, "external participant started by hand");
  TempDir d("by_hand");
  const fs::path scene = d.write(user_started_scene(), "by_hand.json");
  Child run({kBin + "/drench", "run", scene.string(), "--out", (d.dir / "out").string(), "--quiet"},
            d.dir / "run.log");
  ASSERT_TRUE(run.wait_for_log(" YOUR_SOLVER\n", 20s)) << run.log();
  const std::vector<std::string> env = printed_environment(run.log());
  ASSERT_EQ(env.size(), 3u) << run.log();
  EXPECT_EQ(env[1], "DRENCH_PARTICIPANT=water");
  // The C++ dummy with an empty URI joins the session $DRENCH_TRANSPORT names.
  Child water({kBin + "/drench-solverdummy-cpp", env[1].substr(env[1].find('=') + 1)}, d.dir / "water.log", env);
  ASSERT_EQ(water.wait_for(30s), 0) << water.log() << run.log();
  ASSERT_EQ(run.wait_for(30s), 0) << run.log();
  expect_documented_height(water.log());
  const nlohmann::json sum = read_json(d.dir / "out/summary.json");
  EXPECT_GT(sum["coupling"]["contacts"].get<long>(), 0);
  EXPECT_EQ(sum["leaks"], 0);
  EXPECT_TRUE(leftover_segments("by_hand-" + std::to_string(run.pid())).empty());
}

// Nobody starts it: the run ends when the join timeout passes, naming the participant that did not join.
TEST(ExternalRun, a_participant_nobody_starts_ends_the_run_at_the_join_timeout) {
  Watchdog dog(30s, "external participant never started");
  TempDir d("nobody");
  nlohmann::json j = user_started_scene();
  j["runtime"]["join_timeout_ms"] = 500;
  const fs::path scene = d.write(j, "nobody.json");
  Child run({kBin + "/drench", "run", scene.string(), "--out", (d.dir / "out").string()}, d.dir / "run.log");
  const auto rc = run.wait_for(20s);
  ASSERT_TRUE(rc) << run.log();
  EXPECT_NE(*rc, 0) << run.log();
  EXPECT_NE(run.log().find("participants did not join within 500 ms: water"), std::string::npos) << run.log();
  EXPECT_TRUE(leftover_segments("by_hand-" + std::to_string(run.pid())).empty());
}

// A command that fails is a failing child like an adapter: the others are stopped, the run names it.
TEST(ExternalRun, an_external_command_that_fails_stops_the_run_naming_it) {
  Watchdog dog(30s, "failing external command");
  TempDir d("failing");
  nlohmann::json j = user_started_scene();
  j["participants"][0]["command"] = {"/bin/sh", "-c", "echo joining {uri} as {name}; exit 7"};
  const fs::path scene = d.write(j, "failing.json");
  Child run({kBin + "/drench", "run", scene.string(), "--out", (d.dir / "out").string()}, d.dir / "run.log");
  ASSERT_EQ(run.wait_for(20s), 3) << run.log();  // DESIGN: 3, a peer failed
  EXPECT_NE(run.log().find("participant 'water' (external: /bin/sh) failed with exit code 7"), std::string::npos)
      << run.log();
  // The tail of its log: {uri} and {name} were replaced.
  EXPECT_NE(run.log().find("joining shm://by_hand-" + std::to_string(run.pid()) + " as water"), std::string::npos)
      << run.log();
  EXPECT_TRUE(leftover_segments("by_hand-" + std::to_string(run.pid())).empty());
}

// Ctrl-C stops an external command as it stops the adapters: a solver that never joins (sleep) is ended,
// reaped, and the run exits 130.
TEST(ExternalRun, ctrl_c_stops_an_external_command) {
  Watchdog dog(30s, "Ctrl-C with an external command");
  TempDir d("interrupt");
  nlohmann::json j = user_started_scene();
  j["participants"][0]["command"] = {"sleep", "60"};
  const fs::path scene = d.write(j, "interrupt.json");
  Child run({kBin + "/drench", "run", scene.string(), "--out", (d.dir / "out").string()}, d.dir / "run.log");
  const fs::path proc = "/proc/" + std::to_string(run.pid()) + "/task/" + std::to_string(run.pid()) + "/children";
  std::string children;
  for (auto end = std::chrono::steady_clock::now() + 10s;
       std::count(children.begin(), children.end(), ' ') < 3 && std::chrono::steady_clock::now() < end;) {
    std::this_thread::sleep_for(20ms);
    std::ifstream in(proc);
    children.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::vector<pid_t> pids;
  for (std::istringstream in(children); in;)
    if (pid_t p; in >> p) pids.push_back(p);
  ASSERT_EQ(pids.size(), 3u) << "coupler, sleep, drench-mesh: " << children;
  run.signal(SIGINT);
  ASSERT_EQ(run.wait_for(15s), 130) << run.log();
  for (pid_t p : pids) EXPECT_FALSE(fs::exists("/proc/" + std::to_string(p))) << p << " still exists";
  EXPECT_TRUE(leftover_segments("by_hand-" + std::to_string(run.pid())).empty());
}

struct BadEntry {
  std::string name;
  nlohmann::json entry;  // participants[0]
  std::string message;
};

// drench run and drench check refuse each, exit 2, naming the key and the file; nothing starts.
TEST(ExternalBadInput, bad_external_entries_are_refused_with_exit_2_naming_the_key) {
  Watchdog dog(60s, "bad external entries");
  TempDir d("bad");
  const std::vector<BadEntry> cases = {
      {"missing_role", {{"name", "water"}, {"solver", "external"}},
       "'participants[0].role' is required for an external participant"},
      {"unknown_role", {{"name", "water"}, {"solver", "external"}, {"role", "gas"}},
       "'participants[0].role' is 'gas', expected fluid | cloth | mesh"},
      {"sph_key", {{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"spacing", 0.005}},
       "'participants[0].spacing' is not a key of an external participant"},
      {"command_not_argv", {{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"command", "a.out"}},
       "'participants[0].command' must be a non-empty array of strings"},
      {"command_not_found",
       {{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"command", {"no-such-solver-here", "{uri}"}}},
       "'participants[0].command' starts 'no-such-solver-here', which is not an executable file on PATH"},
  };
  for (const BadEntry& c : cases) {
    nlohmann::json j = user_started_scene();
    j["participants"][0] = c.entry;
    const fs::path scene = d.write(j, c.name + ".json"), out = d.dir / ("out_" + c.name);
    for (const std::string command : {"run", "check"}) {
      std::vector<std::string> argv = {kBin + "/drench", command, scene.string()};
      if (command == "run") argv.insert(argv.end(), {"--out", out.string()});
      Child child(argv, d.dir / (c.name + "_" + command + ".log"));
      EXPECT_EQ(child.wait_for(20s), 2) << c.name << " " << command << ": " << child.log();
      EXPECT_NE(child.log().find(scene.string() + ": " + c.message), std::string::npos)
          << c.name << " " << command << ": " << child.log();
    }
    EXPECT_FALSE(fs::exists(out)) << c.name << ": something started";
  }
}

}  // namespace
}  // namespace drench::test
