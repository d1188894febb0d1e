#include <gtest/gtest.h>
#include <unistd.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "drench/io/frames.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using drench::Tri;
using drench::Vec3;

namespace {

class Frames : public drench::test::TempDirTest {
 protected:
  Frames() : TempDirTest("frames") {}
};

using drench::test::slurp;
using drench::test::spit;

bool same_bits(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b);
}

// Values that a lossy writer gets wrong: signed zero, subnormals, extremes, non-terminating binary fractions.
std::vector<Vec3> awkward_points(std::size_t n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Vec3> p = {
      Vec3(0.1, -0.0, 1.0 / 3.0), Vec3(std::numeric_limits<double>::denorm_min(), 1e308, -1e-300),
      Vec3(std::numeric_limits<double>::max(), std::numeric_limits<double>::lowest(), std::numbers::pi)};
  while (p.size() < n) p.emplace_back(u(rng), u(rng) * 1e-7, u(rng) * 1e5);
  p.resize(n);
  return p;
}

void expect_bit_exact(const std::vector<Vec3>& got, const std::vector<Vec3>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i)
    for (int c = 0; c < 3; ++c)
      EXPECT_TRUE(same_bits(got[i][c], want[i][c]))
          << "point " << i << " component " << c << ": " << got[i][c] << " != " << want[i][c];
}

// A 2 x 1 grid of quads: 6 vertices, 4 triangles.
void strip(std::vector<Vec3>& v, std::vector<Tri>& f) {
  v = {Vec3(0, 0, 0),   Vec3(0.1, 0, 0),      Vec3(0.2, 0, 1.0 / 3.0),
       Vec3(0, 0.1, 0), Vec3(0.1, 0.1, -0.0), Vec3(0.2, 0.1, 1e-17)};
  f = {{0, 1, 4}, {0, 4, 3}, {1, 2, 5}, {1, 5, 4}};
}

}  // namespace

TEST_F(Frames, particles_round_trip_bit_exact_binary_and_ascii) {
  const auto x = awkward_points(257, 1);
  const auto v = awkward_points(257, 2);
  std::vector<double> speed(x.size()), mass(x.size(), 0.1);
  for (std::size_t i = 0; i < x.size(); ++i) speed[i] = v[i].norm();
  const drench::PointScalars scalars = {{"speed", speed}, {"mass", mass}};

  for (const auto encoding : {drench::VtkEncoding::binary, drench::VtkEncoding::ascii}) {
    const fs::path file = dir_ / "water_00000.vtk";
    drench::write_particles_vtk(file, x, v, scalars, encoding);
    const drench::ParticleFrame back = drench::read_particles_vtk(file);
    expect_bit_exact(back.positions, x);
    expect_bit_exact(back.velocities, v);
    ASSERT_EQ(back.scalars.size(), 2u);
    EXPECT_EQ(back.scalars[0].first, "speed");
    EXPECT_EQ(back.scalars[1].first, "mass");
    for (std::size_t i = 0; i < x.size(); ++i) {
      EXPECT_TRUE(same_bits(back.scalars[0].second[i], speed[i]));
      EXPECT_TRUE(same_bits(back.scalars[1].second[i], mass[i]));
    }
  }
}

TEST_F(Frames, binary_is_big_endian_with_one_vertex_cell_per_point) {
  const fs::path file = dir_ / "p.vtk";
  const std::vector<Vec3> x = {Vec3(1.0, 2.0, -0.5), Vec3(0, 0, 0)};
  const std::vector<Vec3> v(2, Vec3::Zero());
  drench::write_particles_vtk(file, x, v);
  const std::string s = slurp(file);
  EXPECT_EQ(s.rfind("# vtk DataFile Version 3.0\n", 0), 0u);
  EXPECT_NE(s.find("\nBINARY\nDATASET UNSTRUCTURED_GRID\n"), std::string::npos);

  const std::string points = "POINTS 2 double\n";
  const auto at = s.find(points);
  ASSERT_NE(at, std::string::npos);
  // 1.0 is 0x3FF0000000000000; big-endian puts 0x3F first.
  const std::string one("\x3F\xF0\0\0\0\0\0\0", 8);
  EXPECT_EQ(s.substr(at + points.size(), 8), one);

  const std::string verts = "CELLS 2 4\n";
  const auto vat = s.find(verts);
  ASSERT_NE(vat, std::string::npos);
  const std::string cells("\0\0\0\1\0\0\0\0\0\0\0\1\0\0\0\1", 16);  // (1, 0), (1, 1) as big-endian int32
  EXPECT_EQ(s.substr(vat + verts.size(), 16), cells);
  const std::string types("CELL_TYPES 2\n\0\0\0\1\0\0\0\1\n", 22);  // VTK_VERTEX
  EXPECT_NE(s.find(types), std::string::npos);
  EXPECT_NE(s.find("POINT_DATA 2\nVECTORS velocity double\n"), std::string::npos);
}

TEST_F(Frames, zero_particles_give_a_complete_empty_file) {
  for (const auto encoding : {drench::VtkEncoding::binary, drench::VtkEncoding::ascii}) {
    const fs::path file = dir_ / "empty.vtk";
    const std::vector<double> none;
    drench::write_particles_vtk(file, {}, {}, {{"speed", none}}, encoding);
    const std::string s = slurp(file);
    for (const char* section :
         {"DATASET UNSTRUCTURED_GRID\n", "POINTS 0 double\n", "CELLS 0 0\n", "CELL_TYPES 0\n", "POINT_DATA 0\n",
          "VECTORS velocity double\n", "SCALARS speed double 1\nLOOKUP_TABLE default\n"})
      EXPECT_NE(s.find(section), std::string::npos) << section;
    const drench::ParticleFrame back = drench::read_particles_vtk(file);
    EXPECT_TRUE(back.positions.empty());
    EXPECT_TRUE(back.velocities.empty());
    ASSERT_EQ(back.scalars.size(), 1u);
    EXPECT_TRUE(back.scalars[0].second.empty());
  }
}

TEST_F(Frames, obj_has_one_based_faces_and_exact_vertices) {
  std::vector<Vec3> v;
  std::vector<Tri> f;
  strip(v, f);
  const fs::path file = dir_ / "cloth_00000.obj";
  drench::write_mesh_obj(file, v, f);

  std::ifstream in(file);
  std::string line;
  std::vector<Vec3> vs;
  std::vector<Tri> fs_;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string tag;
    ss >> tag;
    if (tag == "v") {
      std::string a, b, c;
      ss >> a >> b >> c;
      vs.emplace_back(std::strtod(a.c_str(), nullptr), std::strtod(b.c_str(), nullptr),
                      std::strtod(c.c_str(), nullptr));
    } else if (tag == "f") {
      Tri t;
      ss >> t[0] >> t[1] >> t[2];
      ASSERT_TRUE(ss) << line;
      fs_.push_back(t);
    } else {
      EXPECT_TRUE(tag.empty() || tag[0] == '#') << "unexpected line: " << line;
    }
  }
  expect_bit_exact(vs, v);
  ASSERT_EQ(fs_.size(), f.size());
  for (std::size_t t = 0; t < f.size(); ++t)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(fs_[t][k], f[t][k] + 1);
}

TEST_F(Frames, mesh_vtk_has_triangles_and_vertex_scalars) {
  std::vector<Vec3> v;
  std::vector<Tri> f;
  strip(v, f);
  const std::vector<double> wet = {0, 0.5, 1, 0, 0.25, 1};
  const fs::path file = dir_ / "cloth_00000.vtk";
  drench::write_mesh_vtk(file, v, f, {{"saturation", wet}}, drench::VtkEncoding::ascii);
  const std::string s = slurp(file);
  EXPECT_NE(s.find("POINTS 6 double\n"), std::string::npos);
  EXPECT_NE(s.find("POLYGONS 4 16\n3 0 1 4\n3 0 4 3\n3 1 2 5\n3 1 5 4\n"), std::string::npos);
  EXPECT_NE(s.find("POINT_DATA 6\nSCALARS saturation double 1\nLOOKUP_TABLE default\n"), std::string::npos);
  // A mesh is not a particle file, and the reader says so instead of misreading it.
  try {
    drench::read_particles_vtk(file);
    FAIL() << "read a mesh as particles";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("POLYGONS"), std::string::npos) << e.what();
  }
}

TEST_F(Frames, series_lists_frames_in_order_and_is_valid_after_every_frame) {
  const fs::path frames = dir_ / "out" / "frames";  // created by FrameSeries
  drench::FrameSeries water(frames, "water");
  EXPECT_EQ(water.series_file(), frames / "water.vtk.series");
  const auto x = awkward_points(10, 3);
  const std::vector<Vec3> v(10, Vec3(0, -1, 0));

  const std::vector<std::pair<int, double>> written = {{0, 0.0}, {10, 0.01}, {30, 0.03}, {20, 0.02}};
  for (std::size_t k = 0; k < written.size(); ++k) {
    water.write_particles(written[k].first, written[k].second, x, v);
    // What a crash right now would leave behind: a parseable series of complete frames.
    const auto j = nlohmann::json::parse(slurp(water.series_file()));
    EXPECT_EQ(j.at("file-series-version"), "1.0");
    ASSERT_EQ(j.at("files").size(), k + 1);
    for (const auto& e : j.at("files"))
      EXPECT_NO_THROW(drench::read_particles_vtk(frames / e.at("name").get<std::string>()));
  }
  water.write_particles(10, 0.01, x, v);  // a frame written again is replaced, not repeated

  const auto j = nlohmann::json::parse(slurp(water.series_file()));
  const std::vector<std::string> names = {"water_00000.vtk", "water_00010.vtk", "water_00020.vtk",
                                          "water_00030.vtk"};
  const std::vector<double> times = {0.0, 0.01, 0.02, 0.03};
  ASSERT_EQ(j.at("files").size(), names.size());
  for (std::size_t i = 0; i < names.size(); ++i) {
    EXPECT_EQ(j["files"][i].at("name"), names[i]);
    EXPECT_EQ(j["files"][i].at("time").get<double>(), times[i]);
    EXPECT_TRUE(fs::exists(frames / names[i]));
  }
  for (const auto& entry : fs::directory_iterator(frames))
    EXPECT_NE(entry.path().extension(), ".tmp") << "left behind: " << entry.path();
}

TEST_F(Frames, mesh_series_lists_vtk_and_writes_obj_beside_it) {
  std::vector<Vec3> v;
  std::vector<Tri> f;
  strip(v, f);
  drench::FrameSeries cloth(dir_ / "frames", "cloth");
  cloth.write_mesh(0, 0.0, v, f);
  cloth.write_mesh(1, 0.5, v, f);
  EXPECT_TRUE(fs::exists(dir_ / "frames" / "cloth_00000.obj"));
  EXPECT_TRUE(fs::exists(dir_ / "frames" / "cloth_00001.obj"));
  const auto j = nlohmann::json::parse(slurp(dir_ / "frames" / "cloth.vtk.series"));
  ASSERT_EQ(j.at("files").size(), 2u);
  EXPECT_EQ(j["files"][1].at("name"), "cloth_00001.vtk");
  EXPECT_EQ(j["files"][1].at("time").get<double>(), 0.5);
  EXPECT_NE(slurp(dir_ / "frames" / "cloth_00001.vtk").find("POLYGONS 4 16\n"), std::string::npos);
}

TEST_F(Frames, a_new_series_drops_the_stale_one_of_an_earlier_run) {
  spit(dir_ / "water.vtk.series", R"({"file-series-version":"1.0","files":[{"name":"old.vtk","time":9}]})");
  drench::FrameSeries water(dir_, "water");
  EXPECT_FALSE(fs::exists(water.series_file()));
}

TEST_F(Frames, unwritable_paths_throw_naming_the_path) {
  const fs::path missing = dir_ / "no" / "such" / "dir" / "water_00000.vtk";
  const std::vector<Vec3> x(3, Vec3::Ones());
  std::vector<Vec3> v;
  std::vector<Tri> f;
  strip(v, f);
  auto expect_names = [](const auto& write, const fs::path& path) {
    try {
      write();
      ADD_FAILURE() << "no exception for " << path;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
    }
  };
  expect_names([&] { drench::write_particles_vtk(missing, x, x); }, missing);
  expect_names([&] { drench::write_mesh_obj(missing.parent_path() / "c.obj", v, f); },
               missing.parent_path() / "c.obj");
  expect_names([&] { drench::write_mesh_vtk(missing.parent_path() / "c.vtk", v, f); },
               missing.parent_path() / "c.vtk");
  // A frames directory under a plain file cannot be created, even by root.
  spit(dir_ / "blocker", "x");
  expect_names([&] { drench::FrameSeries s(dir_ / "blocker" / "frames", "water"); },
               dir_ / "blocker" / "frames");
}

TEST_F(Frames, programmer_errors_are_refused_before_writing) {
  const fs::path file = dir_ / "bad.vtk";
  const std::vector<Vec3> x(3, Vec3::Ones());
  const std::vector<Vec3> v(2, Vec3::Ones());
  const std::vector<double> two = {1, 2};
  const std::vector<double> three = {1, 2, 3};
  EXPECT_THROW(drench::write_particles_vtk(file, x, v), std::invalid_argument);
  EXPECT_THROW(drench::write_particles_vtk(file, x, x, {{"speed", two}}), std::invalid_argument);
  EXPECT_THROW(drench::write_particles_vtk(file, x, x, {{"has space", three}}), std::invalid_argument);
  const std::vector<Tri> out_of_range = {{0, 1, 3}};
  EXPECT_THROW(drench::write_mesh_obj(dir_ / "bad.obj", x, out_of_range), std::invalid_argument);
  EXPECT_THROW(drench::FrameSeries(dir_, "../escape"), std::invalid_argument);
  EXPECT_THROW(drench::FrameSeries(dir_, ""), std::invalid_argument);
  EXPECT_FALSE(fs::exists(file));
}

TEST_F(Frames, malformed_files_are_refused_with_the_path_and_the_section) {
  const fs::path good = dir_ / "good.vtk";
  drench::write_particles_vtk(good, awkward_points(50, 4), awkward_points(50, 5));
  const std::string bytes = slurp(good);

  auto expect_refused = [&](const std::string& text, const std::string& what) {
    const fs::path file = dir_ / "bad.vtk";
    spit(file, text);
    try {
      drench::read_particles_vtk(file);
      ADD_FAILURE() << "accepted a file with " << what;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find(file.string()), std::string::npos) << msg;
      EXPECT_NE(msg.find(what), std::string::npos) << msg;
    }
  };
  expect_refused(bytes.substr(0, bytes.size() / 2), "binary data");  // truncated mid-block
  expect_refused("solid cube\n", "not a legacy VTK file");
  expect_refused("# vtk DataFile Version 3.0\nt\nASCII\nDATASET STRUCTURED_POINTS\n", "POLYDATA or UNSTRUCTURED_GRID");
  expect_refused("# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 double\n0 0 0 1 1 x\n",
                 "'x' is not a number");
  expect_refused(
      "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 double\n0 0 0\n"
      "POINT_DATA 2\n",
      "POINT_DATA 2 for 1 points");
  expect_refused(
      "# vtk DataFile Version 4.2\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\n"
      "CELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n",
      "CELL_TYPES: cell 0 has type 10");
  expect_refused(
      "# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 2 float\n0 0 0 1 0 0\n"
      "VERTICES 3 2\nOFFSETS vtktypeint64\n0 1 3\nCONNECTIVITY vtktypeint64\n0 1\n",
      "OFFSETS do not span");
  expect_refused(
      "# vtk DataFile Version 5.1\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\nPOINT_DATA 1\n"
      "FIELD FieldData 1\nvelocity 3 2 float\n0 0 0 0 0 0\n",
      "FIELD array velocity: 2 tuples");
  expect_refused(
      "# vtk DataFile Version 3.0\nt\nASCII\nDATASET POLYDATA\nPOINTS 1 double\n0 0 0\n"
      "VERTICES 1 2\n1 5\n",
      "VERTICES");
  expect_refused("# vtk DataFile Version 3.0\nt\nBINARY\nDATASET POLYDATA\nPOINTS 1000000000000 double\n",
                 "binary data");
  try {
    drench::read_particles_vtk(dir_ / "absent.vtk");
    ADD_FAILURE() << "read a missing file";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("absent.vtk"), std::string::npos) << e.what();
  }
}

TEST_F(Frames, reads_float_ascii_written_by_other_tools) {
  const fs::path file = dir_ / "other.vtk";
  spit(file,
       "# vtk DataFile Version 4.2\nfrom elsewhere\nascii\ndataset polydata\npoints 2 float\n0 0.5 1\n2 3 4\n"
       "POINT_DATA 2\nSCALARS rho float\nLOOKUP_TABLE default\n1000 1001\nVECTORS velocity float\n"
       "1 0 0 0 1 0\n");
  const auto back = drench::read_particles_vtk(file);
  ASSERT_EQ(back.positions.size(), 2u);
  EXPECT_EQ(back.positions[1], Vec3(2, 3, 4));
  EXPECT_EQ(back.velocities[1], Vec3(0, 1, 0));
  ASSERT_EQ(back.scalars.size(), 1u);
  EXPECT_EQ(back.scalars[0].second[1], 1001.0);
}
