#pragma once
// `drench run` in the integration tests: a small scene with every adapter, a temporary run directory, the
// launcher's children and its session's segments, its progress.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace drench::test {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// A block of water over a small pinned cloth, a static plate under both: every adapter takes part.
inline nlohmann::json small_scene() {
  return nlohmann::json::parse(R"({
    "name": "small",
    "time": { "dt": 0.002, "end": 0.06, "frame_every": 10 },
    "coupling": { "thickness": 0.002 },
    "participants": [
      { "name": "water", "solver": "sph", "spacing": 0.01,
        "blocks": [ { "min": [-0.04, 0.01, -0.04], "max": [0.04, 0.05, 0.04], "velocity": [0, -1, 0] } ] },
      { "name": "cloth", "solver": "cloth",
        "mesh": { "grid": { "center": [0, 0, 0], "size": [0.2, 0.2], "cells": [10, 10], "normal": "y" } },
        "pinned": "corners" },
      { "name": "plate", "solver": "mesh",
        "mesh": { "grid": { "center": [0, -0.03, 0], "size": [0.3, 0.3], "cells": [2, 2], "normal": "y" } } }
    ]
  })");
}

inline std::string read_file(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct RunDir {
  fs::path dir;
  explicit RunDir(const std::string& name) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "drench_run_%d_", static_cast<int>(getpid()));
    dir = fs::temp_directory_path() / (buf + name);
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~RunDir() {
    if (!::testing::Test::HasFailure()) fs::remove_all(dir);
  }
  // 123456789 in the JSON is written as 1e999 (which JSON reads as infinity and cannot write).
  fs::path scene(const nlohmann::json& j, const std::string& name = "scene.json") const {
    std::string text = j.dump(2);
    for (size_t at; (at = text.find("123456789")) != std::string::npos;) text.replace(at, 9, "1e999");
    std::ofstream(dir / name) << text;
    return dir / name;
  }
};

// Shared-memory segments left by the `drench run` of pid `launcher` (its session is "<scene>-<pid>").
inline std::vector<std::string> drench_segments(pid_t launcher) {
  std::vector<std::string> out;
  const std::string prefix = "drench.small-" + std::to_string(launcher);
  for (const auto& e : fs::directory_iterator("/dev/shm")) {
    const std::string n = e.path().filename();
    if (n == prefix || n.rfind(prefix + ".", 0) == 0) out.push_back(n);
  }
  return out;
}

// Pids whose parent is `parent`.
inline std::vector<pid_t> children_of(pid_t parent) {
  std::vector<pid_t> out;
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string n = e.path().filename();
    if (n.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream in(e.path() / "stat");
    std::string stat;
    std::getline(in, stat);
    const size_t close = stat.rfind(')');
    if (close == std::string::npos) continue;
    std::istringstream rest(stat.substr(close + 2));
    char state;
    int ppid;
    rest >> state >> ppid;
    if (ppid == parent) out.push_back(std::stoi(n));
  }
  return out;
}

inline std::string command_of(pid_t pid) {
  std::string s = read_file("/proc/" + std::to_string(pid) + "/cmdline");
  std::replace(s.begin(), s.end(), '\0', ' ');
  return s;
}

// Waits up to `limit` for a child of `parent` whose command line contains `name`; its pid, or -1.
inline pid_t wait_for_child(pid_t parent, const std::string& name, std::chrono::milliseconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  do {
    for (pid_t p : children_of(parent))
      if (command_of(p).find(name) != std::string::npos) return p;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  } while (std::chrono::steady_clock::now() < deadline);
  return -1;
}

// Waits until the run in `out` reports more than `window` windows done.
inline bool wait_for_progress(const fs::path& out, int window, std::chrono::seconds limit) {
  const auto deadline = std::chrono::steady_clock::now() + limit;
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in(out / "logs" / "progress.json");
    const auto p = nlohmann::json::parse(in, nullptr, false);
    if (!p.is_discarded() && p.value("window", 0) > window) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

}  // namespace drench::test
