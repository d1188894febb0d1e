// summary.json of a `drench run` that did not end well: a participant that gives up, an adapter killed, a
// coupler that rejects a participant's state, a coupler that cannot be started or does not end, Ctrl-C. Each
// keeps drench run's exit code, leaves the frames written so far, and writes summary.json with "status", the
// failure (who, exit code, why, its log) and what is known of the run (the windows the coupler completed, the
// leaks so far; null where nothing is known). The same scenes without the fault end with status "ok".
// Each test under a watchdog; every process of the session gone, no segment left.
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "child_process.hpp"
#include "run_dir.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr double kDt = 0.002;
constexpr int kWindows = 30, kFrameEvery = 5;

// A scripted fluid (drench-test-participant as an external command, given `extra` options) over the
// reference cloth, which writes a frame every kFrameEvery windows.
nlohmann::json external_scene(const std::vector<std::string>& extra) {
  std::vector<std::string> command = {
      kBin + "/drench-test-participant", "--name", "{name}", "--uri", "{uri}", "--role", "fluid"};
  command.insert(command.end(), extra.begin(), extra.end());
  nlohmann::json j = small_scene();
  j["time"] = {{"dt", kDt}, {"end", kDt * kWindows}, {"frame_every", kFrameEvery}};
  j["participants"] = {{{"name", "drops"}, {"solver", "external"}, {"role", "fluid"}, {"command", command}},
                       small_scene()["participants"][1]};
  return j;
}

nlohmann::json read_summary(const fs::path& out) {
  std::ifstream in(out / "summary.json");
  return in ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json();
}

// Pids of processes whose command line names the session of the `drench run` of pid `launcher`.
std::vector<pid_t> session_processes(pid_t launcher) {
  std::vector<pid_t> out;
  const std::string session = "small-" + std::to_string(launcher);
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string n = e.path().filename();
    if (n.find_first_not_of("0123456789") != std::string::npos) continue;
    if (command_of(std::stoi(n)).find(session) != std::string::npos) out.push_back(std::stoi(n));
  }
  return out;
}

void expect_nothing_left(const Child& run) {
  EXPECT_TRUE(session_processes(run.pid()).empty()) << "a process of the session still runs";
  EXPECT_TRUE(drench_segments(run.pid()).empty()) << "a segment of the session is left";
}

// The keys of DESIGN §5 are there, with a value or null.
void expect_contract_keys(const nlohmann::json& s) {
  for (const char* key : {"scene", "transport", "windows", "simulated_time", "wall_seconds", "leaks",
                          "min_distance_over_thickness", "momentum_error", "noslip_residual", "particles_max",
                          "cloth_triangles", "coupling", "transport_us_per_window_median", "solvers",
                          "energy", "status", "failure"})
    EXPECT_TRUE(s.contains(key)) << "summary.json lacks '" << key << "': " << s.dump(2);
  for (const char* key : {"ms_per_window_median", "ms_per_window_p99", "seconds_total", "phases_seconds",
                          "ccd_candidate_pairs", "impacts", "failsafe_zones"})
    EXPECT_TRUE(s["coupling"].contains(key)) << "summary.json lacks 'coupling." << key << "'";
  EXPECT_TRUE(s["wall_seconds"].is_number());
}

// Frames 0, 1, ... of `participant` on disk, as files DIR/frames/<participant>_<frame, 5 digits><ext>.
int frames_of(const fs::path& out, const std::string& participant, const std::string& ext = ".obj") {
  int n = 0;
  for (char name[64];; ++n) {
    std::snprintf(name, sizeof name, "%s_%05d%s", participant.c_str(), n, ext.c_str());
    if (!fs::exists(out / "frames" / name)) return n;
  }
}

TEST(DrenchRunFailure, an_external_participant_that_exits_3_is_named_in_a_failed_summary) {
  Watchdog dog(60s, "external participant exits 3");
  RunDir d("exit3");
  constexpr int kGivesUpAt = 12;  // windows 0..11 complete
  const fs::path out = d.dir / "out";
  Child run(
      {kBin + "/drench", "run", d.scene(external_scene({"--exit-at", std::to_string(kGivesUpAt)})).string(),
       "--out", out.string()},
      d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  const auto rc = run.wait_for(40s);
  ASSERT_TRUE(rc.has_value()) << run.log();
  EXPECT_EQ(*rc, 3) << "drench run's exit code for a failed child (DESIGN: 3, a peer failed): " << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << "no summary.json: " << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  const nlohmann::json& f = s["failure"];
  EXPECT_EQ(f["participant"], "drops") << f.dump(2);
  EXPECT_EQ(f["exit_code"], 3) << f.dump(2);
  EXPECT_EQ(f["log"], "logs/drops.log");
  EXPECT_TRUE(fs::exists(out / f["log"].get<std::string>()));
  EXPECT_NE(f["reason"].get<std::string>().find("exited with code 3"), std::string::npos) << f.dump(2);
  EXPECT_NE(f["reason"].get<std::string>().find("participant 'drops'"), std::string::npos)
      << "the coupler's word on it: " << f.dump(2);
  // The coupler's count, the time it reached, and the frames the cloth wrote at windows 0, 5, 10.
  EXPECT_EQ(s["windows"], kGivesUpAt);
  EXPECT_NEAR(s["simulated_time"].get<double>(), kGivesUpAt * kDt, 1e-12);
  EXPECT_EQ(frames_of(out, "cloth"), kGivesUpAt / kFrameEvery + 1) << "frames written so far were lost";
  EXPECT_EQ(s["leaks"], 0);
  EXPECT_EQ(s["scene"], "small");
  EXPECT_EQ(s["transport"], "shm");
  EXPECT_EQ(s["cloth_triangles"], 200);
  EXPECT_EQ(s["particles_max"], 200) << "the scripted fluid's";
  EXPECT_TRUE(s["solvers"]["drops"]["seconds_total"].is_null()) << "an external solver reports nothing";
  EXPECT_TRUE(s["energy"]["excess_max"].is_null()) << "no ledger without every participant's books";
  expect_nothing_left(run);
}

// The control: the same scene without the fault.
TEST(DrenchRunFailure, the_same_scene_without_the_fault_has_status_ok) {
  Watchdog dog(60s, "external participant, no fault");
  RunDir d("exit3_control");
  const fs::path out = d.dir / "out";
  Child run({kBin + "/drench", "run", d.scene(external_scene({})).string(), "--out", out.string()},
            d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(run.wait_for(40s), 0) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "ok");
  EXPECT_TRUE(s["failure"].is_null()) << s["failure"].dump();
  EXPECT_EQ(s["windows"], kWindows);
  EXPECT_EQ(frames_of(out, "cloth"), kWindows / kFrameEvery + 1);
  expect_nothing_left(run);
}

// An external command that fails before it joins: drench run stops the coupler, which was waiting for it (its
// own word, "interrupted", is drench run's doing and not the reason); no window ran.
TEST(DrenchRunFailure, an_external_command_that_fails_before_joining_is_named_with_0_windows) {
  Watchdog dog(60s, "external command fails at once");
  RunDir d("exit7");
  nlohmann::json j = external_scene({});
  j["participants"][0]["command"] = {"/bin/sh", "-c", "exit 7"};
  const fs::path out = d.dir / "out";
  Child run({kBin + "/drench", "run", d.scene(j).string(), "--out", out.string()}, d.dir / "run.log",
            {"OMP_NUM_THREADS=1"});
  ASSERT_EQ(run.wait_for(40s), 3) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_EQ(s["failure"]["participant"], "drops");
  EXPECT_EQ(s["failure"]["exit_code"], 7);
  EXPECT_EQ(s["failure"]["reason"], "exited with code 7") << s["failure"].dump(2);
  EXPECT_EQ(s["windows"], 0);
  EXPECT_EQ(frames_of(out, "cloth"), 1) << "the cloth's start state only: it never got a window";
  expect_nothing_left(run);
}

// A NaN in a participant's state is bad input on the wire: the coupler ends the session with exit 2, and so
// does drench run (the participant, told that the session ended, may exit first; the coupler is the cause).
TEST(DrenchRunFailure, a_coupler_that_rejects_a_participants_state_is_named_with_exit_code_2) {
  Watchdog dog(60s, "coupler rejects NaN");
  RunDir d("nan");
  const fs::path out = d.dir / "out";
  Child run(
      {kBin + "/drench", "run", d.scene(external_scene({"--nan-at", "7"})).string(), "--out", out.string()},
      d.dir / "run.log", {"OMP_NUM_THREADS=1"});
  const auto rc = run.wait_for(40s);
  ASSERT_TRUE(rc.has_value()) << run.log();
  EXPECT_EQ(*rc, 2) << run.log();
  EXPECT_NE(run.log().find("drench run: drench-coupler failed with exit code 2"), std::string::npos)
      << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_EQ(s["failure"]["participant"], "drench-coupler") << s["failure"].dump(2);
  EXPECT_EQ(s["failure"]["exit_code"], 2);
  EXPECT_EQ(s["failure"]["log"], "logs/coupler.log");
  EXPECT_NE(s["failure"]["reason"].get<std::string>().find("drops"), std::string::npos)
      << s["failure"].dump(2);
  EXPECT_EQ(s["windows"], 7) << "windows 0..6 were coupled; window 7's state was refused";
  EXPECT_EQ(frames_of(out, "cloth"), 7 / kFrameEvery + 1);
  expect_nothing_left(run);
}

// A reference adapter killed mid-run: the coupler notices (exit 3) and writes its summary; the cause is the
// adapter, killed by SIGKILL. The fluid's frames so far stay, and agree with the coupler's count.
TEST(DrenchRunFailure, a_killed_adapter_is_named_with_the_windows_done_so_far) {
  Watchdog dog(90s, "adapter killed");
  RunDir d("killed");
  nlohmann::json j = small_scene();
  j["time"]["end"] = 4.0;
  const fs::path out = d.dir / "out";
  Child run({kBin + "/drench", "run", d.scene(j).string(), "--out", out.string()}, d.dir / "run.log",
            {"OMP_NUM_THREADS=1"});
  ASSERT_TRUE(wait_for_progress(out, 25, 30s)) << run.log();
  pid_t victim = -1;
  for (pid_t c : children_of(run.pid()))
    if (command_of(c).find("drench-cloth") != std::string::npos) victim = c;
  ASSERT_GT(victim, 0) << run.log();
  kill(victim, SIGKILL);
  const auto rc = run.wait_for(10s);
  ASSERT_TRUE(rc.has_value()) << run.log();
  EXPECT_EQ(*rc, 3) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_EQ(s["failure"]["participant"], "cloth") << s["failure"].dump(2);
  EXPECT_EQ(s["failure"]["exit_code"], 128 + SIGKILL);
  EXPECT_NE(s["failure"]["reason"].get<std::string>().find("SIGKILL"), std::string::npos)
      << s["failure"].dump(2);
  EXPECT_EQ(s["failure"]["log"], "logs/cloth.log");
  ASSERT_TRUE(s["windows"].is_number()) << s.dump(2);
  const int windows = s["windows"].get<int>();
  EXPECT_GT(windows, 25);
  EXPECT_LT(windows, 2000) << "the run was killed long before its end";
  EXPECT_NEAR(s["simulated_time"].get<double>(), windows * 0.002, 1e-9);
  // The fluid writes frame f at the start of window 10 f: after `windows` windows, frames 0..windows / 10
  // (the one of window `windows` too when the fluid got to start it).
  const int water = frames_of(out, "water", ".vtk");
  EXPECT_GE(water, windows / 10) << windows << " windows";
  EXPECT_LE(water, windows / 10 + 1) << windows << " windows";
  EXPECT_EQ(s["leaks"], 0);
  expect_nothing_left(run);
}

TEST(DrenchRunFailure, ctrl_c_leaves_an_interrupted_summary_without_failure) {
  Watchdog dog(90s, "drench run interrupted");
  RunDir d("interrupted");
  nlohmann::json j = small_scene();
  j["time"]["end"] = 4.0;
  const fs::path out = d.dir / "out";
  Child run({kBin + "/drench", "run", d.scene(j).string(), "--out", out.string()}, d.dir / "run.log",
            {"OMP_NUM_THREADS=1"});
  ASSERT_TRUE(wait_for_progress(out, 15, 30s)) << run.log();
  run.signal(SIGINT);
  ASSERT_EQ(run.wait_for(10s), 130) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "interrupted");
  EXPECT_TRUE(s["failure"].is_null());
  EXPECT_GT(s["windows"].get<int>(), 15);
  EXPECT_TRUE(fs::exists(out / "frames" / "water_00001.vtk"));
  expect_nothing_left(run);
}

// drench without drench-coupler beside it (exit 5, as today): the coupler is named, with no exit code (it
// never ran) and why; nothing of the run is known.
TEST(DrenchRunFailure, a_coupler_that_cannot_start_is_named_without_exit_code) {
  Watchdog dog(30s, "coupler cannot start");
  RunDir d("lonely");
  fs::create_directories(d.dir / "lonely");
  fs::copy_file(kBin + "/drench", d.dir / "lonely" / "drench");
  const fs::path out = d.dir / "out";
  Child run(
      {(d.dir / "lonely" / "drench").string(), "run", d.scene(small_scene()).string(), "--out", out.string()},
      d.dir / "run.log");
  ASSERT_EQ(run.wait_for(20s), 5) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_EQ(s["failure"]["participant"], "drench-coupler");
  EXPECT_TRUE(s["failure"]["exit_code"].is_null());
  EXPECT_NE(s["failure"]["reason"].get<std::string>().find("cannot start"), std::string::npos)
      << s["failure"].dump(2);
  for (const char* key : {"windows", "simulated_time", "leaks", "particles_max", "momentum_error"})
    EXPECT_TRUE(s[key].is_null()) << key << ": " << s[key].dump();
  for (const char* p : {"water", "cloth", "plate"})
    EXPECT_TRUE(s["solvers"][p]["seconds_total"].is_null()) << p;
  expect_nothing_left(run);
}

// A coupler that does not end after every participant did (stopped here) is stopped by drench run, exit 3 as
// today; it wrote neither progress nor summary, so the windows are null, not 0.
TEST(DrenchRunFailure, a_coupler_that_does_not_end_is_named_and_nothing_is_made_up) {
  Watchdog dog(60s, "stopped coupler");
  RunDir d("hung");
  nlohmann::json j = small_scene();
  j["participants"] = nlohmann::json::array(
      {{{"name", "water"}, {"solver", "external"}, {"role", "fluid"}, {"command", {"/bin/true"}}}});
  j["runtime"] = {{"join_timeout_ms", 1000}, {"window_timeout_ms", 1000}, {"heartbeat_ms", 200}};
  const fs::path out = d.dir / "out";
  Child run({kBin + "/drench", "run", d.scene(j).string(), "--out", out.string()}, d.dir / "run.log");
  const pid_t coupler = wait_for_child(run.pid(), "drench-coupler", 5s);
  ASSERT_GT(coupler, 0) << run.log();
  ASSERT_EQ(kill(coupler, SIGSTOP), 0);
  ASSERT_EQ(run.wait_for(20s), 3) << run.log();
  const nlohmann::json s = read_summary(out);
  ASSERT_TRUE(s.is_object()) << run.log();
  expect_contract_keys(s);
  EXPECT_EQ(s["status"], "failed");
  EXPECT_EQ(s["failure"]["participant"], "drench-coupler");
  EXPECT_NE(s["failure"]["reason"].get<std::string>().find("did not end within"), std::string::npos)
      << s["failure"].dump(2);
  EXPECT_TRUE(s["windows"].is_null()) << s["windows"].dump();
  EXPECT_TRUE(s["leaks"].is_null()) << s["leaks"].dump();
  expect_nothing_left(run);
}

// drench study resumes a study by skipping the settings whose folder has a summary.json of the same settings:
// a summary of a failed run no longer counts as done.
TEST(DrenchRunFailure, a_study_reruns_a_setting_whose_summary_says_failed) {
  Watchdog dog(120s, "study after a failed run");
  RunDir d("study");
  const fs::path scene = d.scene(small_scene()), out = d.dir / "study";
  auto study = [&](const std::string& name) {
    Child c(
        {kBin + "/drench", "study", scene.string(), "--vary", "time.dt=0.004,0.002", "--out", out.string()},
        d.dir / (name + ".log"), {"OMP_NUM_THREADS=1"});
    EXPECT_EQ(c.wait_for(50s), 0) << c.log();
    return c.log();
  };
  study("first");
  const fs::path failed = out / "runs" / "time.dt=0.004" / "summary.json";
  nlohmann::json s = read_summary(failed.parent_path());
  ASSERT_EQ(s["status"], "ok") << s.dump(2);
  s["status"] = "failed";
  std::ofstream(failed) << s.dump(2);
  const std::string log = study("again");
  EXPECT_EQ(log.find("study: time.dt=0.004: done before"), std::string::npos) << log;
  EXPECT_NE(log.find("study: time.dt=0.002: done before"), std::string::npos) << "the control: " << log;
  EXPECT_EQ(read_summary(failed.parent_path())["status"], "ok") << "run again, and well";
}

}  // namespace
}  // namespace drench::test
