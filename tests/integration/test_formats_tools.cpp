// Files other tools write, read by `drench reconstruct`, and drench's particle frames read by other tools:
// VTK 9 (Debian's python3-vtk9) writes legacy VTK 5.1 and 4.2, POLYDATA and UNSTRUCTURED_GRID, with and
// without velocity; a SPlisHSPlasH-like ASCII file; meshio (python3-meshio) reads drench's VTK and PLY
// frames. The tests that need Python skip, saying so, where /usr/bin/python3 lacks vtk, meshio or numpy.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../unit/test_surface_support.hpp"
#include "child_process.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"
#include "drench/io/ply.hpp"

namespace drench::test {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const std::string kPython = "/usr/bin/python3";
const std::string kScript = std::string(DRENCH_SOURCE_DIR) + "/tests/integration/formats_tools.py";

class FormatsTools : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        fs::temp_directory_path() / ("drench_formats_tools_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(dir_);
  }
  // Runs argv (stdout and stderr to `log`), returns the exit code and the output.
  int run(const std::vector<std::string>& argv, std::string& output, const std::string& log) const {
    Child c(argv, dir_ / log);
    const auto rc = c.wait_for(60s);
    output = c.log();
    return rc ? *rc : -1;
  }
  // Empty when Debian's python has vtk, meshio and numpy; else why not.
  std::string python_missing() const {
    if (!fs::exists(kPython)) return kPython + " is absent";
    std::string out;
    if (run({kPython, "-c", "import vtk, meshio, numpy"}, out, "python_check.log") != 0)
      return kPython +
             " lacks vtk, meshio or numpy (Debian packages python3-vtk9 python3-meshio python3-numpy): " +
             out;
    return {};
  }
  fs::path dir_;
};

std::vector<Vec3> json_points(const nlohmann::json& j) {
  std::vector<Vec3> out;
  for (const auto& p : j) out.emplace_back(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  return out;
}

// SPlisHSPlasH's VTK export: UNSTRUCTURED_GRID of vertex cells, arrays as FIELD data, an unsigned_int id.
void write_splishsplash_like(const fs::path& file, const std::vector<Vec3>& x) {
  std::ofstream f(file);
  f << "# vtk DataFile Version 4.1\nSPlisHSPlasH particle data\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS "
    << x.size() << " double\n";
  f.precision(17);
  for (const Vec3& p : x) f << p[0] << " " << p[1] << " " << p[2] << "\n";
  f << "CELLS " << x.size() << " " << 2 * x.size() << "\n";
  for (std::size_t i = 0; i < x.size(); ++i) f << "1 " << i << "\n";
  f << "CELL_TYPES " << x.size() << "\n";
  for (std::size_t i = 0; i < x.size(); ++i) f << "1\n";
  f << "POINT_DATA " << x.size() << "\nFIELD FieldData 2\nid 1 " << x.size() << " unsigned_int\n";
  for (std::size_t i = 0; i < x.size(); ++i) f << i << "\n";
  f << "velocity 3 " << x.size() << " float\n";
  for (std::size_t i = 0; i < x.size(); ++i) f << "0 -1 0\n";
}

}  // namespace

TEST_F(FormatsTools, reconstruct_reads_what_vtk9_and_splishsplash_write) {
  if (const std::string why = python_missing(); !why.empty()) GTEST_SKIP() << why;
  Watchdog dog(120s, "drench reconstruct on VTK 9 files");
  std::string out;
  ASSERT_EQ(run({kPython, kScript, "write", dir_.string()}, out, "write.log"), 0) << out;
  const std::vector<Vec3> written =
      json_points(nlohmann::json::parse(std::ifstream(dir_ / "positions.json")).at("points"));
  ASSERT_EQ(written.size(), 216u);
  write_splishsplash_like(dir_ / "splishsplash_ascii.vtk", written);
  int files = 0;
  for (const char* name :
       {"vtk9_polydata_51_ascii.vtk", "vtk9_polydata_51_binary.vtk", "vtk9_polydata_42_binary.vtk",
        "vtk9_points_only_42_ascii.vtk", "vtk9_unstructured_51_binary.vtk", "vtk9_unstructured_42_ascii.vtk",
        "splishsplash_ascii.vtk"}) {
    SCOPED_TRACE(name);
    const fs::path file = dir_ / name;
    const ParticleFrame f = read_particles_vtk(file);  // what drench reconstruct reads
    // Binary files carry the doubles exactly; VTK's ASCII writer prints about 11 significant digits.
    const bool ascii = std::string(name).find("ascii") != std::string::npos;
    ASSERT_EQ(f.positions.size(), written.size());
    double worst = 0;
    for (std::size_t i = 0; i < written.size(); ++i)
      worst = std::max(worst, (f.positions[i] - written[i]).norm());
    EXPECT_LE(worst, ascii ? 1e-12 : 0.0) << "positions differ from what was written";
    const bool no_velocity = std::string(name).find("points_only") != std::string::npos;
    EXPECT_EQ(f.velocities.size(), no_velocity ? 0u : written.size());
    const fs::path surface = dir_ / (file.stem().string() + ".obj");
    ASSERT_EQ(
        run({kBin + "/drench", "reconstruct", file.string(), "-o", surface.string(), "-r", "0.005", "--json"},
            out, file.stem().string() + ".log"),
        0)
        << out;
    EXPECT_EQ(nlohmann::json::parse(out).at("particles"), 216) << out;
    const ObjMesh m = read_mesh_obj(surface);
    const MeshCheck c = check_mesh(SurfaceMesh{m.vertices, m.triangles});
    EXPECT_GT(m.triangles.size(), 100u);
    EXPECT_TRUE(c.closed_oriented) << "the surface is not closed";
    EXPECT_EQ(c.components, 1);
    ++files;
  }
  EXPECT_EQ(files, 7);
}

TEST_F(FormatsTools, meshio_reads_drench_vtk_and_ply_frames_with_positions_and_ids) {
  if (const std::string why = python_missing(); !why.empty()) GTEST_SKIP() << why;
  Watchdog dog(60s, "meshio reads drench frames");
  const std::vector<Vec3> x = {Vec3(0.1, -0.0, 1.0 / 3.0), Vec3(1e-300, 2, -3), Vec3(4, 5, 6.25),
                               Vec3(-7, 8e5, 9)};
  const std::vector<Vec3> v(x.size(), Vec3(0, -1, 0));
  const std::vector<std::uint64_t> ids = {12, 0, 2147483647, 5};
  const std::vector<double> mass(x.size(), 0.001);
  FrameSeries series(dir_, "water", ParticleFormat::both);
  series.write_particles(3, 0.03, x, v, {{"mass", mass}}, ids);
  write_particles_vtk(dir_ / "ascii.vtk", x, v, {}, VtkEncoding::ascii, ids);
  const std::vector<fs::path> files = {series.frame_file(3, ".vtk"), series.frame_file(3, ".ply"),
                                       dir_ / "ascii.vtk"};
  std::vector<std::string> argv = {kPython, kScript, "read"};
  for (const fs::path& f : files) argv.push_back(f.string());
  std::string out;
  ASSERT_EQ(run(argv, out, "read.log"), 0) << out;
  const nlohmann::json j = nlohmann::json::parse(out);
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    const auto& r = j.at(f.string());
    EXPECT_EQ(json_points(r.at("points")), x);
    EXPECT_EQ(r.at("id").get<std::vector<std::uint64_t>>(), ids);
  }
}

TEST_F(FormatsTools, reconstruct_takes_a_frame_sequence_and_writes_a_series) {
  Watchdog dog(60s, "drench reconstruct on a sequence");
  std::vector<Vec3> x;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) x.emplace_back(0.01 * i, 0.01 * j, 0.01 * k);
  const std::vector<Vec3> v(x.size(), Vec3::Zero());
  FrameSeries water(dir_ / "frames", "water");
  for (int f : {0, 10, 20}) water.write_particles(f, 0.001 * f, x, v);
  std::string out;
  const std::string in = (dir_ / "frames" / "water_{}.vtk").string();
  const std::string surf = (dir_ / "surf" / "water_{}.obj").string();
  ASSERT_EQ(run({kBin + "/drench", "reconstruct", in, "-o", surf, "-r", "0.005"}, out, "seq.log"), 0) << out;
  EXPECT_NE(out.find("3 frames; series: " + (dir_ / "surf" / "water.obj.series").string()), std::string::npos)
      << out;
  const auto listed = read_series(dir_ / "surf" / "water.obj.series");
  ASSERT_EQ(listed.size(), 3u);
  EXPECT_EQ(listed[2].name, "water_00020.obj");
  EXPECT_EQ(listed[2].time, 0.02);  // from frames/water.vtk.series
  for (const auto& e : listed)
    EXPECT_GT(read_mesh_obj(dir_ / "surf" / e.name).triangles.size(), 0u) << e.name;
  // Bad input: a pattern on one side only, nothing matching, a broken file naming itself: exit 2.
  EXPECT_EQ(run({kBin + "/drench", "reconstruct", in, "-o", (dir_ / "one.obj").string(), "-r", "0.005"}, out,
                "b1.log"),
            2);
  EXPECT_NE(out.find("needs '{}' in both"), std::string::npos) << out;
  EXPECT_EQ(run({kBin + "/drench", "reconstruct", (dir_ / "none_{}.vtk").string(), "-o", surf, "-r", "0.005"},
                out, "b2.log"),
            2);
  EXPECT_NE(out.find("no particle file matches"), std::string::npos) << out;
  EXPECT_EQ(run({kBin + "/drench", "reconstruct", in, "-o", surf, "-r", "0.005", "--cloth",
                 (dir_ / "cloth_{}.obj").string()},
                out, "b4.log"),
            2);
  EXPECT_NE(out.find("cloth_00000.obj: no such file"), std::string::npos) << out;
  std::ofstream(dir_ / "frames" / "water_00030.vtk")
      << "# vtk DataFile Version 5.1\nx\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0\n";
  EXPECT_EQ(run({kBin + "/drench", "reconstruct", in, "-o", surf, "-r", "0.005"}, out, "b3.log"), 2);
  EXPECT_NE(out.find("water_00030.vtk: POINTS"), std::string::npos) << out;
}

}  // namespace drench::test
