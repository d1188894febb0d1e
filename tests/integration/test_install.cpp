// The installed package as a user gets it: `cmake --install` into a temporary prefix, then out-of-tree
// consumers of that prefix (find_package(drench CONFIG) in C, C++17 and C++20; pkg-config in C and C++17)
// built and run against the installed drench-coupler on examples/dummy_plate.json; the installed binaries
// finding their data next to themselves after the prefix moved; and libdrench.so exporting the API only.
// Every step is a child process under the test's watchdog.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>

#include "child_process.hpp"
#include "drench/version.h"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string slurp(const fs::path& f) {
  std::ifstream in(f);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// A temporary directory with a fresh installation under prefix(); kept when the test fails.
class Installed : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("drench_install_" + std::to_string(getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  fs::path prefix() const { return dir_ / "prefix"; }

  // Runs argv to its end (log in dir/NAME.log); the exit code, or -1 when it ran past `limit`.
  int run(const std::string& name, const std::vector<std::string>& argv, std::chrono::seconds limit,
          const std::vector<std::string>& env = {}) {
    Child c(argv, dir_ / (name + ".log"), env);
    const auto rc = c.wait_for(limit);
    last_log_ = c.log();
    return rc ? *rc : -1;
  }
  const std::string& log() const { return last_log_; }

  void install() {
    ASSERT_EQ(
        run("install", {DRENCH_CMAKE, "--install", DRENCH_BUILD_DIR, "--prefix", prefix().string()}, 60s), 0)
        << log();
  }

  // The dummies against the installed daemon on the installed example scene: the C++ fluid falls onto
  // the C plate and stops at the documented height, 100 windows, no leak.
  void run_dummies(const std::string& session, const fs::path& fluid, const fs::path& plate) {
    run_dummies_with(prefix(), session, fluid, plate);
  }
  // The same with the daemon and the scene of the installation `with`.
  void run_dummies_with(const fs::path& with, const std::string& session, const fs::path& fluid,
                        const fs::path& plate) {
    const fs::path bin = with / "bin", data = with / "share/drench";
    const std::string uri = "shm://" + session + "_" + std::to_string(getpid());
    const fs::path summary = dir_ / (session + "_summary.json");
    const std::vector<std::string> env = {"CYCLONEDDS_URI=file://" +
                                          (data / "cyclonedds-loopback.xml").string()};
    Child daemon({(bin / "drench-coupler").string(), (data / "examples/dummy_plate.json").string(), "--uri",
                  uri, "--summary", summary.string()},
                 dir_ / (session + "_coupler.log"), env);
    Child water({fluid.string(), "water", uri}, dir_ / (session + "_water.log"), env);
    Child plate_p({plate.string(), "plate", uri}, dir_ / (session + "_plate.log"), env);
    ASSERT_EQ(daemon.wait_for(40s), 0) << daemon.log();
    ASSERT_EQ(water.wait_for(5s), 0) << water.log();
    ASSERT_EQ(plate_p.wait_for(5s), 0) << plate_p.log();
    const std::string w = water.log();
    const size_t at = w.find("lowest particle at y = ");
    ASSERT_NE(at, std::string::npos) << w;
    // README: "lowest particle at y = 0.000997, h = 0.001" (free fall would end 2.9 cm below the plate).
    EXPECT_NEAR(std::stod(w.substr(at + 23)), 0.000997, 1e-6) << session << ": " << w;
    EXPECT_NE(plate_p.log().find("done after 100 windows"), std::string::npos) << plate_p.log();
    const nlohmann::json sum = nlohmann::json::parse(slurp(summary));
    EXPECT_EQ(sum["leaks"], 0);
    EXPECT_EQ(sum["windows"], 100);
    EXPECT_TRUE(leftover_segments(session + "_" + std::to_string(getpid())).empty());
  }

  fs::path dir_;
  std::string last_log_;
};

// Compiled into every C++ consumer: the standard it claims, and the conversions a solver relies on.
constexpr const char* kStdCheck = R"(#include <drench/participant.hpp>
#include <array>
#include <vector>
#if __cplusplus != EXPECTED_CPLUSPLUS
#error "not compiled as the C++ standard this consumer asks for"
#endif
#if DRENCH_VERSION_MAJOR != @MAJOR@ || DRENCH_VERSION_MINOR != @MINOR@ || DRENCH_VERSION_PATCH != @PATCH@
#error "drench/version.h does not match the installed package"
#endif
#if __cplusplus >= 202002L
#include <span>
#endif
static_assert(sizeof(drench::span<double>) == sizeof(double*) + sizeof(size_t), "a pointer and a size");
inline void drench_std_check(drench::Participant& p, std::vector<double>& x, const drench::State& s) {
  std::array<double, 3> a{};
  const std::vector<std::array<int32_t, 3>> triangles;
  p.declare(drench::Role::fluid, 1, x, triangles);
  p.declare(drench::Role::fluid, 1, a);
  p.advance(x, {x.data(), x.size()});
  drench::span<const double> c = s.x0;
  (void)c;
#if __cplusplus >= 202002L
  std::span<double> std_x0 = s.x0;
  std::span<const double> std_c = s.inv_mass;
  p.declare(drench::Role::fluid, 1, std_c);
  (void)std_x0;
#endif
}
)";

std::string std_check_source() {
  std::string s = kStdCheck;
  for (const auto& [key, value] :
       {std::pair{"@MAJOR@", DRENCH_VERSION_MAJOR}, std::pair{"@MINOR@", DRENCH_VERSION_MINOR},
        std::pair{"@PATCH@", DRENCH_VERSION_PATCH}})
    s.replace(s.find(key), std::string(key).size(), std::to_string(value));
  return s;
}

TEST_F(Installed, consumers_with_find_package_in_c_cxx17_and_cxx20_build_and_run_the_dummies) {
  Watchdog dog(300s, "find_package consumers");
  install();
  if (HasFatalFailure()) return;
  const fs::path src = dir_ / "consumer", build = dir_ / "consumer-build";
  fs::create_directories(src);
  std::ofstream(src / "std_check.cpp") << std_check_source();
  const fs::path examples = prefix() / "share/drench/examples";
  // The installed examples, as a user would copy them.
  std::ofstream(src / "CMakeLists.txt")
      << "cmake_minimum_required(VERSION 3.16)\n"
         "project(consumer LANGUAGES C CXX)\n"
         "find_package(drench " DRENCH_VERSION_STRING
         " CONFIG REQUIRED)\n"
         "add_executable(dummy_c "
      << (examples / "solverdummy.c") << ")\n"
      << "target_link_libraries(dummy_c PRIVATE drench::drench)\n"
         "foreach(std 17 20)\n"
         "  add_executable(dummy_cxx${std} "
      << (examples / "solverdummy.cpp")
      << " std_check.cpp)\n"
         "  target_link_libraries(dummy_cxx${std} PRIVATE drench::drench)\n"
         "  set_target_properties(dummy_cxx${std} PROPERTIES CXX_STANDARD ${std}\n"
         "    CXX_STANDARD_REQUIRED ON CXX_EXTENSIONS OFF)\n"
         "endforeach()\n"
         "target_compile_definitions(dummy_cxx17 PRIVATE EXPECTED_CPLUSPLUS=201703L)\n"
         "target_compile_definitions(dummy_cxx20 PRIVATE EXPECTED_CPLUSPLUS=202002L)\n"
         "target_compile_options(dummy_c PRIVATE -std=c11 -Wall -Wextra -Werror)\n"
         "target_compile_options(dummy_cxx17 PRIVATE -Wall -Wextra -Werror)\n"
         "target_compile_options(dummy_cxx20 PRIVATE -Wall -Wextra -Werror)\n";
  ASSERT_EQ(run("configure",
                {DRENCH_CMAKE, "-S", src.string(), "-B", build.string(), "-G", DRENCH_CMAKE_GENERATOR,
                 "-DCMAKE_MAKE_PROGRAM=" DRENCH_MAKE_PROGRAM, "-DCMAKE_C_COMPILER=" DRENCH_C_COMPILER,
                 "-DCMAKE_CXX_COMPILER=" DRENCH_CXX_COMPILER, "-DCMAKE_PREFIX_PATH=" + prefix().string()},
                120s),
            0)
      << log();
  ASSERT_EQ(run("build", {DRENCH_CMAKE, "--build", build.string(), "-j1"}, 240s), 0) << log();
  run_dummies("cxx17", build / "dummy_cxx17", build / "dummy_c");
  run_dummies("cxx20", build / "dummy_cxx20", build / "dummy_c");
}

TEST_F(Installed, consumers_with_pkg_config_in_c_and_cxx17_build_and_run_the_dummies) {
  if (std::string(DRENCH_PKG_CONFIG).empty()) GTEST_SKIP() << "pkg-config is not installed";
  Watchdog dog(240s, "pkg-config consumers");
  install();
  if (HasFatalFailure()) return;
  const fs::path examples = prefix() / "share/drench/examples";
  const std::vector<std::string> env = {"PKG_CONFIG_PATH=" + (prefix() / "lib/pkgconfig").string()};
  ASSERT_EQ(run("modversion", {DRENCH_PKG_CONFIG, "--modversion", "drench"}, 10s, env), 0) << log();
  EXPECT_EQ(log(), DRENCH_VERSION_STRING "\n");
  // What a Makefile would write: cc ... $(pkg-config --cflags --libs drench), plus an rpath for the run.
  const std::string flags = "$(" DRENCH_PKG_CONFIG " --cflags --libs drench) -Wl,-rpath,$(" DRENCH_PKG_CONFIG
                            " --variable=libdir drench) -Wall -Wextra -Werror";
  const std::string c = std::string(DRENCH_C_COMPILER) + " -std=c11 " +
                        (examples / "solverdummy.c").string() + " -o " + (dir_ / "dummy_c").string() + " " +
                        flags;
  ASSERT_EQ(run("cc", {"/bin/sh", "-c", c}, 60s, env), 0) << c << "\n" << log();
  std::ofstream(dir_ / "std_check.cpp") << std_check_source();
  const std::string cxx = std::string(DRENCH_CXX_COMPILER) + " -std=c++17 -DEXPECTED_CPLUSPLUS=201703L " +
                          (examples / "solverdummy.cpp").string() + " " + (dir_ / "std_check.cpp").string() +
                          " -o " + (dir_ / "dummy_cxx17").string() + " " + flags;
  ASSERT_EQ(run("cxx", {"/bin/sh", "-c", cxx}, 120s, env), 0) << cxx << "\n" << log();
  run_dummies("pkgconfig", dir_ / "dummy_cxx17", dir_ / "dummy_c");
}

TEST_F(Installed, installed_binaries_answer_version_and_find_their_data_after_the_prefix_moved) {
  Watchdog dog(180s, "moved prefix");
  install();
  if (HasFatalFailure()) return;
  // Moved as a whole: nothing may point back into the build or source tree.
  const fs::path moved = dir_ / "moved";
  fs::rename(prefix(), moved);
  for (const char* b : {"drench", "drench-coupler", "drench-sph", "drench-cloth", "drench-mesh",
                        "drench-solverdummy-cpp", "drench-solverdummy-c"}) {
    ASSERT_EQ(run(std::string("version_") + b, {(moved / "bin" / b).string(), "--version"}, 10s), 0)
        << b << log();
    EXPECT_NE(log().find(b), std::string::npos) << log();
    EXPECT_NE(log().find(DRENCH_VERSION_STRING), std::string::npos) << b << ": " << log();
  }
  // drench run over DDS without CYCLONEDDS_URI: it must take the loopback configuration next to itself.
  const fs::path examples = moved / "share/drench/examples";
  const std::vector<std::string> argv = {(moved / "bin/drench").string(),
                                         "run",
                                         (examples / "dummy_plate.json").string(),
                                         "--transport",
                                         "dds",
                                         "--set",
                                         "time.end=0.005",
                                         "--no-verify",
                                         "--out",
                                         (dir_ / "out").string()};
  // A Child's env adds to the inherited one, so the variable is removed through a shell.
  std::string cmd = "unset CYCLONEDDS_URI; exec";
  for (const auto& a : argv) cmd += " '" + a + "'";
  ASSERT_EQ(run("run_dds", {"/bin/sh", "-c", cmd}, 120s), 0) << log();
  const nlohmann::json sum = nlohmann::json::parse(slurp(dir_ / "out/summary.json"));
  EXPECT_EQ(sum["transport"], "dds");
  EXPECT_EQ(sum["windows"], 5);
  // Without the configuration it refuses (never DDS on every interface) and names the file it looked for.
  fs::remove(moved / "share/drench/cyclonedds-loopback.xml");
  EXPECT_EQ(run("run_dds_without_config", {"/bin/sh", "-c", cmd}, 60s), 5) << log();
  EXPECT_NE(log().find((moved / "share/drench/cyclonedds-loopback.xml").string()), std::string::npos)
      << log();
}

// DRENCH_LIBRARY_ONLY=ON DRENCH_WITH_DDS=OFF: libdrench alone, for a solver that only joins over shared
// memory. It configures without Eigen, CLI11, OpenMP or libpng, links no Cyclone DDS, serves the installed
// dummies against a full installation's coupler to the documented result, and refuses dds:// naming the option.
TEST_F(Installed, a_library_only_build_without_dds_serves_a_shm_solver) {
  Watchdog dog(400s, "library-only build");
  install();  // the full package: its coupler and its example scene
  if (HasFatalFailure()) return;
  const fs::path lib_build = dir_ / "lib-build", lib_prefix = dir_ / "lib-prefix";
  ASSERT_EQ(run("lib_configure",
                {DRENCH_CMAKE, "-S", DRENCH_SOURCE_DIR, "-B", lib_build.string(), "-G", DRENCH_CMAKE_GENERATOR,
                 "-DCMAKE_MAKE_PROGRAM=" DRENCH_MAKE_PROGRAM, "-DCMAKE_C_COMPILER=" DRENCH_C_COMPILER,
                 "-DCMAKE_CXX_COMPILER=" DRENCH_CXX_COMPILER, "-DCMAKE_BUILD_TYPE=Release",
                 "-DDRENCH_LIBRARY_ONLY=ON", "-DDRENCH_WITH_DDS=OFF"},
                120s),
            0)
      << log();
  EXPECT_EQ(log().find("Eigen"), std::string::npos) << log();
  ASSERT_EQ(run("lib_build", {DRENCH_CMAKE, "--build", lib_build.string(), "-j2"}, 300s), 0) << log();
  ASSERT_EQ(run("lib_install", {DRENCH_CMAKE, "--install", lib_build.string(), "--prefix", lib_prefix.string()},
                60s),
            0)
      << log();
  EXPECT_FALSE(fs::exists(lib_prefix / "bin")) << "a library-only install has no binaries";
  ASSERT_EQ(run("lib_needed", {DRENCH_OBJDUMP, "-p", (lib_prefix / "lib/libdrench.so").string()}, 20s), 0)
      << log();
  EXPECT_NE(log().find("NEEDED"), std::string::npos) << log();  // the check below can see a dependency
  EXPECT_EQ(log().find("libddsc"), std::string::npos) << "links Cyclone DDS: " << log();
  // The installed dummies, built against the library-only prefix.
  const fs::path src = dir_ / "consumer", build = dir_ / "consumer-build";
  fs::create_directories(src);
  const fs::path examples = prefix() / "share/drench/examples";
  std::ofstream(src / "CMakeLists.txt")
      << "cmake_minimum_required(VERSION 3.16)\nproject(consumer LANGUAGES C CXX)\n"
         "find_package(drench " DRENCH_VERSION_STRING " CONFIG REQUIRED)\n"
      << "add_executable(dummy_c " << (examples / "solverdummy.c") << ")\n"
      << "add_executable(dummy_cxx " << (examples / "solverdummy.cpp") << ")\n"
      << "target_link_libraries(dummy_c PRIVATE drench::drench)\n"
         "target_link_libraries(dummy_cxx PRIVATE drench::drench)\n"
         "set_target_properties(dummy_cxx PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)\n";
  ASSERT_EQ(run("consumer_configure",
                {DRENCH_CMAKE, "-S", src.string(), "-B", build.string(), "-G", DRENCH_CMAKE_GENERATOR,
                 "-DCMAKE_MAKE_PROGRAM=" DRENCH_MAKE_PROGRAM, "-DCMAKE_C_COMPILER=" DRENCH_C_COMPILER,
                 "-DCMAKE_CXX_COMPILER=" DRENCH_CXX_COMPILER, "-DCMAKE_PREFIX_PATH=" + lib_prefix.string()},
                120s),
            0)
      << log();
  ASSERT_EQ(run("consumer_build", {DRENCH_CMAKE, "--build", build.string(), "-j2"}, 240s), 0) << log();
  run_dummies_with(prefix(), "libonly", build / "dummy_cxx", build / "dummy_c");
  // dds:// is refused by this library, naming why.
  EXPECT_NE(run("dds_refused", {(build / "dummy_c").string(), "plate", "dds://0/libonly"}, 20s), 0) << log();
  EXPECT_NE(log().find("built without DDS (DRENCH_WITH_DDS=OFF)"), std::string::npos) << log();
}

// The API, as drench.h and participant.hpp declare it: the C functions, drench::version(), the members of
// drench::Participant and drench::Error with Error's typeinfo and vtable. Nothing of the transports, Boost
// or the standard library.
TEST(Library, libdrench_exports_only_the_api) {
  Watchdog dog(30s, "exported symbols");
  const fs::path dir = fs::temp_directory_path() / ("drench_symbols_" + std::to_string(getpid()));
  fs::create_directories(dir);
  Child nm({DRENCH_NM, "-D", "-C", "--defined-only", DRENCH_LIBRARY}, dir / "nm.log");
  ASSERT_EQ(nm.wait_for(20s), 0) << nm.log();
  const std::regex api(R"(^(drench_[a-z_]+|drench::version\(\)|drench::(Participant|Error)::.*|)"
                       R"((typeinfo|typeinfo name|vtable) for drench::(Participant|Error))$)");
  std::istringstream lines(nm.log());
  std::set<std::string> exported;
  std::vector<std::string> foreign;
  for (std::string line; std::getline(lines, line);) {
    // "ADDRESS TYPE NAME"
    const size_t a = line.find(' '), b = a == std::string::npos ? a : line.find(' ', a + 1);
    if (b == std::string::npos) continue;
    const std::string name = line.substr(b + 1);
    exported.insert(name);
    if (!std::regex_match(name, api)) foreign.push_back(name);
  }
  std::string list;
  for (const auto& f : foreign) list += "\n  " + f;
  EXPECT_TRUE(foreign.empty()) << foreign.size() << " exported symbols outside the API:" << list;
  // And every function of the C ABI is there.
  const std::string header = slurp(DRENCH_SOURCE_DIR "/adapters/api/include/drench/drench.h");
  const std::regex declared(R"(DRENCH_API [^(]*\b(drench_[a-z_]+)\()");
  size_t functions = 0;
  for (auto it = std::sregex_iterator(header.begin(), header.end(), declared); it != std::sregex_iterator();
       ++it) {
    ++functions;
    EXPECT_TRUE(exported.count((*it)[1])) << (*it)[1] << " is declared in drench.h but not exported";
  }
  EXPECT_GE(functions, 12u);
  EXPECT_TRUE(exported.count("drench::version()"));
  EXPECT_TRUE(exported.count("typeinfo for drench::Error"))
      << "drench::Error must be catchable across the library";
  if (!::testing::Test::HasFailure()) fs::remove_all(dir);
}

}  // namespace
}  // namespace drench::test
