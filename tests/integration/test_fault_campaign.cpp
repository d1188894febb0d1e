// The kill / stop campaign against `drench run` (labels `fault`): SIGKILL and SIGSTOP of the launcher, the
// coupler and each adapter at a seeded random window, over shm and dds (loopback-only configuration).
// Afterwards no process of the run is left (checked by pid), no segment of its session, and the same scene
// runs again. What each case must do:
//   SIGKILL of drench run     every child ends within 2 s (PR_SET_PDEATHSIG, the coupler's --parent-pid)
//   SIGSTOP of drench run     the children run the scene to its end; after SIGCONT drench run writes the
//                             summary and exits 0
//   SIGKILL of a child        drench run exits non-zero naming it, everything ends within 2 s
//   SIGSTOP of a child        its peers declare it unresponsive after runtime.heartbeat_ms and exit;
//                             drench run stops the stopped one (SIGTERM + SIGCONT) and exits non-zero
// This process is a subreaper, so the children of a killed launcher come to it and it reaps them.
#include <gtest/gtest.h>
#include <sys/prctl.h>
#include <sys/wait.h>

#include <map>
#include <random>

#include "child_process.hpp"
#include "run_dir.hpp"

namespace drench::test {
namespace {

using Seconds = std::chrono::duration<double>;
const std::vector<std::string> kVictims = {"drench run", "drench-coupler", "water", "cloth", "plate"};
constexpr int kHeartbeatMs = 1000;  // the default: a shorter DDS lease lapsed on a loaded machine
constexpr int kWindows = 1000;      // time.end 2 s at dt 0.002: about 2 s of run, still running when hit

std::vector<std::string> env_of_run() {
  return {"CYCLONEDDS_URI=file://" DRENCH_DDS_LOOPBACK_CONFIG, "OMP_NUM_THREADS=1"};
}

nlohmann::json campaign_scene() {
  nlohmann::json j = small_scene();
  j["time"]["end"] = 0.002 * kWindows;
  j["runtime"] = {{"heartbeat_ms", kHeartbeatMs}, {"window_timeout_ms", 5000}, {"join_timeout_ms", 10000}};
  return j;
}

// "R" running, "T" stopped, "Z" zombie, "" gone.
std::string state_of(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat;
  std::getline(in, stat);
  const size_t close = stat.rfind(')');
  return close == std::string::npos || close + 2 >= stat.size() ? "" : stat.substr(close + 2, 1);
}
bool ended(pid_t pid) {
  const std::string s = state_of(pid);
  return s.empty() || s == "Z" || s == "X";
}
void wait_stopped(pid_t pid) {
  for (int i = 0; i < 500 && state_of(pid) != "T"; ++i) std::this_thread::sleep_for(2ms);
}

// The run's four children, keyed "drench-coupler", "water", "cloth", "plate".
std::map<std::string, pid_t> children_by_name(pid_t launcher) {
  std::map<std::string, pid_t> out;
  for (pid_t p : children_of(launcher)) {
    const std::string cmd = command_of(p), exe = cmd.substr(0, cmd.find(' '));
    if (exe.size() >= 15 && exe.compare(exe.size() - 15, 15, "/drench-coupler") == 0)
      out["drench-coupler"] = p;
    for (const char* n : {"water", "cloth", "plate"})
      if (cmd.find(std::string("--participant ") + n + " ") != std::string::npos) out[n] = p;
  }
  return out;
}

struct Case {
  std::string transport, victim;
  int signal = SIGKILL;
  int window = 0;  // the signal comes once the run reported more windows than this
};

// Waits until every pid ended (reaping those that came to this process); seconds from `since` until the
// last one did, or -1 when one still runs `limit` seconds after `since`.
double wait_all_ended(const std::vector<pid_t>& pids, std::chrono::steady_clock::time_point since,
                      double limit) {
  double last = 0;
  std::map<pid_t, bool> done;
  while (done.size() < pids.size()) {
    for (pid_t p : pids) {
      if (done.count(p)) continue;
      waitpid(p, nullptr, WNOHANG);  // succeeds only for an orphan of a killed launcher (ours now)
      if (ended(p)) {
        done[p] = true;
        last = Seconds(std::chrono::steady_clock::now() - since).count();
      }
    }
    if (done.size() < pids.size() && Seconds(std::chrono::steady_clock::now() - since).count() > limit) {
      for (pid_t p : pids)
        if (!done.count(p))
          ADD_FAILURE() << "pid " << p << " (" << command_of(p) << ") is '" << state_of(p) << "'";
      return -1;
    }
    std::this_thread::sleep_for(2ms);
  }
  return last;
}

// The end of every log of the run, and what each child is doing (for a failure's message).
std::string logs_of(const fs::path& out, const std::vector<pid_t>& pids) {
  std::string all;
  for (const auto& e : fs::directory_iterator(out / "logs"))
    if (e.path().extension() == ".log")
      all += "== " + e.path().filename().string() + "\n" + read_file(e.path());
  for (pid_t p : pids) all += "pid " + std::to_string(p) + " '" + state_of(p) + "' " + command_of(p) + "\n";
  return all;
}

// A stopped launcher: its children run the scene to the end; after SIGCONT it writes the summary.
void expect_stopped_launcher_finishes(Child& run, const std::vector<pid_t>& pids, const fs::path& out) {
  wait_stopped(run.pid());
  const auto t = std::chrono::steady_clock::now();
  EXPECT_GE(wait_all_ended(pids, t, 30.0), 0) << "the children did not finish while drench run was stopped";
  run.signal(SIGCONT);
  EXPECT_EQ(run.wait_for(30s), 0) << run.log();
  std::ifstream in(out / "summary.json");
  ASSERT_TRUE(in) << "no summary after SIGCONT:\n" << run.log();
  EXPECT_EQ(nlohmann::json::parse(in)["windows"], kWindows);
}

// One case: the run, the signal at its window, what must follow; then no process, no segment, and a rerun
// of the same scene (shortened) exits 0.
void run_case(const Case& c, const RunDir& d, const fs::path& scene) {
  const std::string tag = c.transport + "_" + (c.signal == SIGKILL ? "kill_" : "stop_") +
                          (c.victim == "drench run" ? std::string("launcher") : c.victim);
  SCOPED_TRACE(tag + " after window " + std::to_string(c.window));
  const fs::path out = d.dir / tag;
  Child run(
      {kBin + "/drench", "run", scene.string(), "--transport", c.transport, "--out", out.string(), "--quiet"},
      d.dir / (tag + ".log"), env_of_run());
  ASSERT_TRUE(wait_for_progress(out, c.window, 30s)) << run.log();
  auto kids = children_by_name(run.pid());
  ASSERT_EQ(kids.size(), 4u) << "drench-coupler and three adapters";
  std::vector<pid_t> pids;
  for (const auto& [name, pid] : kids) pids.push_back(pid);
  const bool launcher = c.victim == "drench run";
  const pid_t victim = launcher ? run.pid() : kids[c.victim];
  const auto t = std::chrono::steady_clock::now();
  kill(victim, c.signal);
  double took = 0;
  if (launcher && c.signal == SIGSTOP) {
    expect_stopped_launcher_finishes(run, pids, out);
    took = Seconds(std::chrono::steady_clock::now() - t).count();
  } else if (launcher) {
    EXPECT_TRUE(run.wait_for(2s).has_value());
    took = wait_all_ended(pids, t, 3.0);
    EXPECT_GE(took, 0) << "a child of the killed drench run still runs after 3 s";
    EXPECT_LT(took, 2.0);
  } else {
    const auto rc = run.wait_for(10s);
    took = Seconds(std::chrono::steady_clock::now() - t).count();
    ASSERT_TRUE(rc.has_value()) << "drench run still runs 10 s after the signal:\n" << logs_of(out, pids);
    EXPECT_NE(*rc, 0) << run.log();
    EXPECT_NE(run.log().find(c.victim), std::string::npos) << "drench run does not name " << c.victim << ":\n"
                                                           << run.log();
    // A killed child: within 2 s; a stopped one: its heartbeat deadline and well under 2 s more.
    EXPECT_LT(took, 2.0 + (c.signal == SIGSTOP ? kHeartbeatMs / 1000.0 : 0.0)) << run.log();
    EXPECT_GE(wait_all_ended(pids, t, took + 0.5), 0) << "drench run exited and left a child running";
  }
  std::printf(
      "campaign %-16s after window %2d: drench run exit %d, every process ended %.3f s after the signal\n",
      tag.c_str(), c.window, run.wait_for(5s).value_or(-1), took);
  EXPECT_TRUE(drench_segments(run.pid()).empty());
  Child again({kBin + "/drench", "run", scene.string(), "--transport", c.transport, "--out",
               (out / "again").string(), "--quiet", "--set", "time.end=0.02"},
              d.dir / (tag + "_again.log"), env_of_run());
  EXPECT_EQ(again.wait_for(60s), 0) << again.log();
  EXPECT_TRUE(drench_segments(again.pid()).empty());
}

// Every victim once, each at a window drawn from a generator seeded by `seed` (the same cases every run).
void campaign(const std::string& transport, int signal, uint64_t seed) {
  RunDir d("campaign_" + transport + (signal == SIGKILL ? "_kill" : "_stop"));
  const fs::path scene = d.scene(campaign_scene());
  ASSERT_EQ(prctl(PR_SET_CHILD_SUBREAPER, 1), 0);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> window(2, 40);
  for (const std::string& v : kVictims) {
    run_case({transport, v, signal, window(rng)}, d, scene);
    if (::testing::Test::HasFatalFailure()) break;
  }
  prctl(PR_SET_CHILD_SUBREAPER, 0);
}

class FaultCampaign : public ::testing::TestWithParam<std::string> {};

TEST_P(FaultCampaign, sigkill_of_the_launcher_the_coupler_and_each_adapter_at_a_seeded_window) {
  Watchdog dog(150s, "kill campaign");
  campaign(GetParam(), SIGKILL, 17);
}
TEST_P(FaultCampaign, sigstop_of_the_launcher_the_coupler_and_each_adapter_at_a_seeded_window) {
  Watchdog dog(150s, "stop campaign");
  campaign(GetParam(), SIGSTOP, 29);
}

// Both at once: the coupler stopped, then drench run killed, in a session of its own (as from a terminal or a
// service), so its children go to init. The adapters die of their SIGTERM; the coupler's process group is
// orphaned with a stopped member, so the kernel sends it SIGHUP and SIGCONT: it died of the SIGHUP and left
// every segment of the session behind. It now ends the session on SIGHUP as on SIGTERM.
TEST(FaultCampaignShm, a_stopped_coupler_whose_launcher_is_killed_ends_and_removes_the_segments) {
  Watchdog dog(60s, "stopped coupler, killed launcher");
  RunDir d("stopped_coupler_killed_launcher");
  const fs::path scene = d.scene(campaign_scene()), out = d.dir / "out";
  Child run({"/usr/bin/setsid", kBin + "/drench", "run", scene.string(), "--out", out.string(), "--quiet"},
            d.dir / "run.log", env_of_run());
  ASSERT_TRUE(wait_for_progress(out, 5, 30s)) << run.log();
  auto kids = children_by_name(run.pid());
  ASSERT_EQ(kids.size(), 4u) << "drench-coupler and three adapters";
  std::vector<pid_t> pids;
  for (const auto& [name, pid] : kids) pids.push_back(pid);
  kill(kids["drench-coupler"], SIGSTOP);
  wait_stopped(kids["drench-coupler"]);
  const auto t = std::chrono::steady_clock::now();
  run.signal(SIGKILL);
  ASSERT_TRUE(run.wait_for(2s).has_value());
  const double took = wait_all_ended(pids, t, 3.0);
  EXPECT_GE(took, 0) << logs_of(out, pids);
  EXPECT_NE(read_file(out / "logs" / "coupler.log").find("is gone"), std::string::npos) << logs_of(out, pids);
  std::vector<std::string> left;
  for (int i = 0; i < 100 && !(left = drench_segments(run.pid())).empty(); ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_TRUE(left.empty()) << left.front();
  std::printf("stopped coupler, killed drench run: every process ended %.3f s after the SIGKILL\n", took);
  for (pid_t p : pids)
    if (!ended(p)) kill(p, SIGKILL);
}

INSTANTIATE_TEST_SUITE_P(Transports, FaultCampaign, ::testing::Values("shm", "dds"));

}  // namespace
}  // namespace drench::test
