#pragma once
// One session of the runtime tests: a scene file, drench-coupler and drench-test-participant processes
// over shm or dds (the loopback-only DDS configuration), their logs in a temporary directory.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"

namespace drench::test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

inline constexpr double kDt = 0.002;

inline std::string unique_session() {
  static int counter = 0;
  char name[48];
  std::snprintf(name, sizeof name, "t%d_%d", static_cast<int>(getpid()), counter++);
  return name;
}

struct Peer {
  std::string name, solver, role;
  std::vector<std::string> args;  // extra arguments of drench-test-participant
};

// One session: a scene file, the daemon and participant processes, their logs.
class Session {
 public:
  Session(const std::string& transport, const std::string& name_for_logs)
      : transport_(transport), session_(unique_session()) {
    dir_ = fs::temp_directory_path() / ("drench_" + session_ + "_" + name_for_logs);
    fs::create_directories(dir_);
    env_ = {"CYCLONEDDS_URI=file://" DRENCH_DDS_LOOPBACK_CONFIG, "DRENCH_JOIN_TIMEOUT_MS=15000"};
  }
  ~Session() {
    if (!::testing::Test::HasFailure()) fs::remove_all(dir_);
  }
  std::string uri() const { return transport_ == "shm" ? "shm://" + session_ : "dds://0/" + session_; }
  const std::string& session() const { return session_; }
  const fs::path& dir() const { return dir_; }
  void add_env(const std::string& e) { env_.push_back(e); }

  fs::path scene(const std::vector<Peer>& peers, int windows, const nlohmann::json& runtime = nullptr) const {
    nlohmann::json j = {{"name", "runtime_test"}, {"time", {{"dt", kDt}, {"end", kDt * windows}}}};
    for (const Peer& p : peers) {
      nlohmann::json q = {{"name", p.name}, {"solver", p.solver}};
      if (p.solver == "sph")
        q["blocks"] = {{{"min", {0, 0, 0}}, {"max", {0.01, 0.01, 0.01}}}};
      else
        q["mesh"] = {{"grid", {{"size", {0.3, 0.3}}, {"cells", {12, 12}}}}};
      j["participants"].push_back(q);
    }
    if (!runtime.is_null()) j["runtime"] = runtime;
    const fs::path f = dir_ / "scene.json";
    std::ofstream(f) << j.dump(2);
    return f;
  }
  std::unique_ptr<Child> daemon(const fs::path& scene, std::vector<std::string> extra = {}) const {
    std::vector<std::string> argv = {
        kBin + "/drench-coupler",        scene.string(), "--uri", uri(), "--summary",
        (dir_ / "summary.json").string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    return std::make_unique<Child>(argv, dir_ / "coupler.log", env_);
  }
  std::unique_ptr<Child> participant(const Peer& p, const std::string& log_name = {}) const {
    std::vector<std::string> argv = {kBin + "/drench-test-participant",
                                     "--name",
                                     p.name,
                                     "--uri",
                                     uri(),
                                     "--role",
                                     p.role,
                                     "--record",
                                     (dir_ / (p.name + ".rec")).string(),
                                     "--progress"};
    argv.insert(argv.end(), p.args.begin(), p.args.end());
    return std::make_unique<Child>(argv, dir_ / ((log_name.empty() ? p.name : log_name) + ".log"), env_);
  }
  nlohmann::json summary() const {
    std::ifstream in(dir_ / "summary.json");
    return in ? nlohmann::json::parse(in) : nlohmann::json();
  }
  std::string record(const std::string& participant) const {
    std::ifstream in(dir_ / (participant + ".rec"), std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }

 private:
  std::string transport_, session_;
  fs::path dir_;
  std::vector<std::string> env_;
};

// The standard three: a growing fluid, a cloth with pinned corners, a static plate under both.
inline std::vector<Peer> three_peers() {
  return {{"water", "sph", "fluid", {"--points", "400", "--grow", "20", "--seed", "5"}},
          {"cloth", "cloth", "cloth", {"--cells", "12"}},
          {"plate", "mesh", "kinematic", {}}};
}

// Waits (at most 1 s) until `pid` shows as stopped (SIGSTOP) in /proc.
inline void wait_until_stopped(pid_t pid) {
  for (int i = 0; i < 500; ++i) {
    std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
    std::string stat;
    std::getline(in, stat);
    const size_t close = stat.rfind(')');
    if (close != std::string::npos && stat.substr(close + 2, 1) == "T") return;
    std::this_thread::sleep_for(2ms);
  }
}

}  // namespace drench::test
