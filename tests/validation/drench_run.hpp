#pragma once
// Validation through `drench run` (the coupler and the reference adapters as processes): one run of a scene
// of the source tree with --set overrides, under a deadline, its summary.json read back; and the energy
// ledger's figures (summary.json "energy"). Tests that use it also hold a Watchdog (child_process.hpp).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "child_process.hpp"

namespace drench::test {

struct RunResult {
  int code = -1;
  double wall = 0;  // s
  nlohmann::json summary;
  std::filesystem::path out;
};

// `drench run SOURCE_DIR/scene --out TMP/drench_<tag>_<pid> --quiet --set ...`; a run past `limit` is killed
// and fails the test, as does a non-zero exit code.
inline RunResult drench_run(const std::string& scene, const std::string& tag,
                            const std::vector<std::string>& sets,
                            std::chrono::seconds limit = std::chrono::seconds(170)) {
  namespace fs = std::filesystem;
  RunResult r;
  r.out = fs::temp_directory_path() / ("drench_" + tag + "_" + std::to_string(getpid()));
  fs::remove_all(r.out);
  fs::create_directories(r.out);
  std::vector<std::string> argv = {std::string(DRENCH_BIN_DIR) + "/drench",
                                   "run",
                                   (fs::path(DRENCH_SOURCE_DIR) / scene).string(),
                                   "--out",
                                   r.out.string(),
                                   "--quiet"};
  for (const auto& s : sets) argv.insert(argv.end(), {"--set", s});
  const auto t0 = std::chrono::steady_clock::now();
  Child c(argv, r.out / "drench_run.log");
  const auto rc = c.wait_for(limit);
  r.wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (!rc) {
    c.signal(SIGKILL);
    ADD_FAILURE() << tag << ": drench run did not end within " << limit.count() << " s";
    return r;
  }
  r.code = *rc;
  std::ifstream in(r.out / "summary.json");
  if (in) r.summary = nlohmann::json::parse(in);
  EXPECT_EQ(r.code, 0) << tag << ":\n" << c.log();
  return r;
}

// summary.json energy.<key>; a missing or null figure fails the test and reads as +inf.
inline double figure(const RunResult& r, const char* key) {
  const auto& e = r.summary["energy"][key];
  EXPECT_TRUE(e.is_number()) << key << " missing or null";
  return e.is_number() ? e.get<double>() : std::numeric_limits<double>::infinity();
}

}  // namespace drench::test
