// Eight `drench run` sessions at once on shared memory (distinct scene names, so distinct sessions): each
// exits 0 with the summary of its scene and the same frames as every other (the scenes are equal but for
// the name, and a run is deterministic), and no segment of any of them stays.
#include <gtest/gtest.h>

#include <memory>

#include "child_process.hpp"
#include "run_dir.hpp"

namespace drench::test {
namespace {

constexpr int kSessions = 8;
constexpr int kWindows = 100;

TEST(FaultParallel, eight_sessions_at_once_finish_with_the_same_results_and_leave_no_segment) {
  Watchdog dog(240s, "8 parallel sessions");
  RunDir d("parallel");
  std::vector<std::unique_ptr<Child>> runs;
  for (int k = 0; k < kSessions; ++k) {
    nlohmann::json j = small_scene();
    j["name"] = "par" + std::to_string(k);
    j["time"]["end"] = 0.002 * kWindows;
    const fs::path scene = d.scene(j, "par" + std::to_string(k) + ".json");
    runs.push_back(std::make_unique<Child>(
        std::vector<std::string>{kBin + "/drench", "run", scene.string(), "--quiet", "--out",
                                 (d.dir / ("out" + std::to_string(k))).string()},
        d.dir / ("par" + std::to_string(k) + ".log"), std::vector<std::string>{"OMP_NUM_THREADS=1"}));
  }
  std::string first_frame;
  for (int k = 0; k < kSessions; ++k) {
    ASSERT_EQ(runs[k]->wait_for(200s), 0) << runs[k]->log();
    const fs::path out = d.dir / ("out" + std::to_string(k));
    std::ifstream in(out / "summary.json");
    ASSERT_TRUE(in) << runs[k]->log();
    const auto sum = nlohmann::json::parse(in);
    EXPECT_EQ(sum["scene"], "par" + std::to_string(k));
    EXPECT_EQ(sum["windows"], kWindows);
    EXPECT_EQ(sum["leaks"], 0);
    const std::string frame = read_file(out / "frames" / "water_00010.vtk");  // window 100 (frame_every 10)
    ASSERT_FALSE(frame.empty()) << "no last frame in " << out;
    if (k == 0) first_frame = frame;
    EXPECT_TRUE(frame == first_frame) << "session " << k << " ended with other particles than session 0";
    const auto left = leftover_segments("par" + std::to_string(k) + "-" + std::to_string(runs[k]->pid()));
    EXPECT_TRUE(left.empty()) << left.front();
  }
}

}  // namespace
}  // namespace drench::test
