// The deterministic scene mutator over every example (scene_mutator.hpp): `drench check` on each mutation
// (it starts nothing) and `drench run` on a few of them with a two-window time.end. No process may die of a
// signal or hang (each under a deadline, the test under a watchdog); the exit is 0 or 2, and every exit 2
// names a key in quotes.
#include <gtest/gtest.h>

#include <regex>

#include "child_process.hpp"
#include "run_dir.hpp"
#include "scene_mutator.hpp"

namespace drench::test {
namespace {

struct Example {
  std::string name;
  int mutations;  // fewer where one check takes long (large jets: the particle estimate)
};
void PrintTo(const Example& e, std::ostream* os) {
  *os << e.name;
}

const std::regex kQuotedKey(
    "'[^']+'");  // an exit 2 names a key, or the top level of a scene that is not an object

// The scene, with the meshes it names beside it.
nlohmann::json load_example(const std::string& name, const fs::path& into) {
  const fs::path examples = fs::path(DRENCH_SOURCE_DIR) / "examples";
  for (const auto& e : fs::directory_iterator(examples))
    if (e.path().extension() == ".obj")
      fs::copy_file(e.path(), into / e.path().filename(), fs::copy_options::skip_existing);
  std::ifstream in(examples / (name + ".json"));
  return nlohmann::json::parse(in);
}

// Runs argv; the exit code, checked: ended in time, by exit 0 or 2, and an exit 2 names a key.
int expect_0_or_2(const std::vector<std::string>& argv, const fs::path& log, const std::string& what,
                  std::chrono::seconds limit) {
  Child c(argv, log, {"OMP_NUM_THREADS=1"});
  const auto rc = c.wait_for(limit);
  EXPECT_TRUE(rc.has_value()) << what << ": still running after " << limit.count() << " s";
  if (!rc) return -1;
  EXPECT_TRUE(*rc == 0 || *rc == 2) << what << ": exit " << *rc << "\n" << c.log();
  if (*rc == 2) {
    const std::string log = c.log();
    EXPECT_TRUE(std::regex_search(log, kQuotedKey) || log.find("the file's top level") != std::string::npos)
        << what << ": names no key\n"
        << log;
  }
  return *rc;
}

class FaultMutator : public ::testing::TestWithParam<Example> {};

TEST_P(FaultMutator, every_mutation_is_checked_or_refused_naming_a_key_and_a_sample_runs) {
  Watchdog dog(120s, "mutator " + GetParam().name);
  RunDir d("mutator_" + GetParam().name);
  const nlohmann::json scene = load_example(GetParam().name, d.dir);
  const auto mutations = mutate(scene, std::hash<std::string>{}(GetParam().name), GetParam().mutations);
  const fs::path file = d.dir / "mutated.json";
  int refused = 0, accepted = 0;
  std::vector<size_t> to_run;
  size_t last_accepted = 0;
  for (size_t i = 0; i < mutations.size(); ++i) {
    std::ofstream(file) << mutations[i].text;
    const int rc = expect_0_or_2({kBin + "/drench", "check", file.string()}, d.dir / "check.log",
                                 GetParam().name + ": " + mutations[i].what, 10s);
    refused += rc == 2;
    accepted += rc == 0;
    if (rc == 0 && accepted == 1) to_run.push_back(i);  // the first and the last accepted, one refused
    if (rc == 0) last_accepted = i;
    if (rc == 2 && i == 3) to_run.push_back(i);
  }
  std::printf("%s: %zu mutations, %d refused, %d accepted by drench check\n", GetParam().name.c_str(),
              mutations.size(), refused, accepted);
  EXPECT_EQ(refused + accepted, static_cast<int>(mutations.size()));
  EXPECT_GT(refused, static_cast<int>(mutations.size()) / 4) << "the mutations hardly break the scene";
  if (accepted > 1) to_run.push_back(last_accepted);
  const double dt = scene["time"]["dt"].get<double>();
  for (size_t i : to_run) {
    std::ofstream(file) << mutations[i].text;
    const int rc =
        expect_0_or_2({kBin + "/drench", "run", file.string(), "--quiet", "--out", (d.dir / "run").string(),
                       "--set", "time.end=" + std::to_string(2 * dt)},
                      d.dir / "run.log", GetParam().name + ": drench run with " + mutations[i].what, 60s);
    std::printf("  drench run with %s: exit %d\n", mutations[i].what.c_str(), rc);
  }
}

INSTANTIATE_TEST_SUITE_P(Examples, FaultMutator,
                         ::testing::Values(Example{"dummy_plate", 50}, Example{"jet_on_cloth", 50},
                                           Example{"v_shape", 50}, Example{"wetting", 50},
                                           Example{"large_step", 20}, Example{"leak_comparison", 20},
                                           Example{"slip_comparison", 20}),
                         [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace drench::test
