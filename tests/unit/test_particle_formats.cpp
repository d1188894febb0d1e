// Particle ids in VTK frames, PLY particle frames, the VTK variants other tools write, frame sequences.
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "drench/io/frame_pattern.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/ply.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using drench::Vec3;

namespace {

class ParticleFormats : public drench::test::TempDirTest {
 protected:
  ParticleFormats() : TempDirTest("formats") {}
};

using drench::test::slurp;
using drench::test::spit;

const std::vector<Vec3> kX = {Vec3(0.1, -0.0, 1.0 / 3.0), Vec3(1e-300, 2, -3), Vec3(4, 5, 6.25)};
const std::vector<Vec3> kV = {Vec3(1, 0, 0), Vec3(0, -1.5, 0), Vec3(0, 0, 1e-9)};
const std::vector<std::uint64_t> kIds = {7, 3, 2147483647};

}  // namespace

TEST_F(ParticleFormats, vtk_ids_round_trip_as_an_int_scalars_array) {
  const std::vector<double> mass = {1, 2, 3};
  for (const auto encoding : {drench::VtkEncoding::binary, drench::VtkEncoding::ascii}) {
    const fs::path file = dir_ / "water.vtk";
    drench::write_particles_vtk(file, kX, kV, {{"mass", mass}}, encoding, kIds);
    EXPECT_NE(slurp(file).find("SCALARS id int 1\nLOOKUP_TABLE default\n"), std::string::npos);
    const drench::ParticleFrame back = drench::read_particles_vtk(file);
    EXPECT_EQ(back.positions, kX);
    EXPECT_EQ(back.velocities, kV);
    EXPECT_EQ(back.ids, std::vector<std::int64_t>(kIds.begin(), kIds.end()));
    ASSERT_EQ(back.scalars.size(), 1u);  // the ids are not also a scalar
    EXPECT_EQ(back.scalars[0].first, "mass");
  }
  const std::vector<std::uint64_t> too_big = {1, 2, 2147483648ull};
  EXPECT_THROW(
      drench::write_particles_vtk(dir_ / "big.vtk", kX, kV, {}, drench::VtkEncoding::binary, too_big),
      std::invalid_argument);
  EXPECT_THROW(drench::write_particles_ply(dir_ / "big.ply", kX, kV, {}, too_big), std::invalid_argument);
}

TEST_F(ParticleFormats, ply_particles_round_trip_exactly) {
  const std::vector<double> mass = {0.5, 0.25, 0.125};
  const fs::path file = dir_ / "water_00000.ply";
  drench::write_particles_ply(file, kX, kV, {{"mass", mass}}, kIds);
  const std::string s = slurp(file);
  EXPECT_EQ(s.rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
  EXPECT_NE(s.find("element vertex 3\nproperty double x\nproperty double y\nproperty double z\n"),
            std::string::npos);
  EXPECT_NE(s.find("property int id\nproperty double mass\nend_header\n"), std::string::npos);
  EXPECT_EQ(s.size() - s.find("end_header\n") - 11, 3u * (6 * 8 + 4 + 8));  // the binary body, nothing more
  const drench::ParticleFrame back = drench::read_particles(file);
  EXPECT_EQ(back.positions, kX);
  EXPECT_EQ(back.velocities, kV);
  EXPECT_EQ(back.ids, std::vector<std::int64_t>(kIds.begin(), kIds.end()));
  ASSERT_EQ(back.scalars.size(), 1u);
  EXPECT_EQ(back.scalars[0].second, mass);
}

TEST_F(ParticleFormats, ply_ascii_points_without_velocity_read) {
  const fs::path file = dir_ / "points.ply";
  spit(file,
       "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
       "property uchar red\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n"
       "0 0.5 1 255\n2 3 4 0\n");
  const drench::ParticleFrame back = drench::read_particles(file);
  ASSERT_EQ(back.positions.size(), 2u);
  EXPECT_EQ(back.positions[1], Vec3(2, 3, 4));
  EXPECT_TRUE(back.velocities.empty());
  EXPECT_TRUE(back.ids.empty());
  ASSERT_EQ(back.scalars.size(), 1u);
  EXPECT_EQ(back.scalars[0].second[0], 255.0);
}

// What VTK 9's vtkPolyDataWriter writes by default: version 5.1, OFFSETS/CONNECTIVITY, arrays as FIELD.
TEST_F(ParticleFormats, vtk_5_1_with_field_arrays_and_metadata) {
  const fs::path file = dir_ / "vtk9.vtk";
  spit(
      file,
      "# vtk DataFile Version 5.1\nvtk output\nASCII\nDATASET POLYDATA\nFIELD FieldData 1\nTimeValue 1 1 "
      "double\n"
      "0.25\nPOINTS 3 double\n0 0 0 0.1 0.2 0.3 1 2 3\nMETADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION "
      "vtkDataArray\nDATA 2 0 3.7\n\nVERTICES 4 3\nOFFSETS vtktypeint64\n0 1 2 3\nCONNECTIVITY vtktypeint64\n"
      "0 1 2\nPOINT_DATA 3\nFIELD FieldData 3\nvelocity 3 3 float\n1 0 0 0 1 0 0 0 "
      "1\nMETADATA\nCOMPONENT_NAMES\n"
      "X\nY\nZ\n\nid 1 3 vtktypeint64\n5 7 9\nrho 1 3 double\n1000 1001 1002\n");
  const drench::ParticleFrame back = drench::read_particles_vtk(file);
  ASSERT_EQ(back.positions.size(), 3u);
  EXPECT_EQ(back.positions[2], Vec3(1, 2, 3));
  ASSERT_EQ(back.velocities.size(), 3u);
  EXPECT_EQ(back.velocities[1], Vec3(0, 1, 0));
  EXPECT_EQ(back.ids, (std::vector<std::int64_t>{5, 7, 9}));
  ASSERT_EQ(back.scalars.size(), 1u);
  EXPECT_EQ(back.scalars[0].first, "rho");
  EXPECT_EQ(back.scalars[0].second[2], 1002.0);
}

// What SPlisHSPlasH writes: UNSTRUCTURED_GRID, vertex cells, FIELD arrays with an unsigned_int id.
TEST_F(ParticleFormats, splishsplash_like_unstructured_grid_without_velocity) {
  const fs::path file = dir_ / "ParticleData_Fluid_1.vtk";
  spit(file,
       "# vtk DataFile Version 4.1\nSPlisHSPlasH particle data\nASCII\nDATASET UNSTRUCTURED_GRID\n"
       "POINTS 2 float\n0 0.5 1 2 3 4\nCELLS 2 4\n1 0\n1 1\nCELL_TYPES 2\n1\n1\nPOINT_DATA 2\n"
       "FIELD FieldData 1\nid 1 2 unsigned_int\n4 1\n");
  const drench::ParticleFrame back = drench::read_particles_vtk(file);
  ASSERT_EQ(back.positions.size(), 2u);
  EXPECT_EQ(back.positions[1], Vec3(2, 3, 4));
  EXPECT_TRUE(back.velocities.empty());
  EXPECT_EQ(back.ids, (std::vector<std::int64_t>{4, 1}));
}

TEST_F(ParticleFormats, series_both_formats_and_ply_only) {
  drench::FrameSeries both(dir_ / "a", "water", drench::ParticleFormat::both);
  both.write_particles(0, 0.0, kX, kV, {}, kIds);
  both.write_particles(1, 0.5, kX, kV, {}, kIds);
  for (const char* f : {"water_00001.vtk", "water_00001.ply", "water.vtk.series", "water.ply.series"})
    EXPECT_TRUE(fs::exists(dir_ / "a" / f)) << f;
  const auto ply = drench::read_series(dir_ / "a" / "water.ply.series");
  ASSERT_EQ(ply.size(), 2u);
  EXPECT_EQ(ply[1].name, "water_00001.ply");
  EXPECT_EQ(ply[1].time, 0.5);
  EXPECT_EQ(drench::read_series(dir_ / "a" / "water.vtk.series")[1].name, "water_00001.vtk");

  drench::FrameSeries only(dir_ / "b", "water", drench::ParticleFormat::ply);
  only.write_particles(0, 0.0, kX, kV);
  EXPECT_TRUE(fs::exists(dir_ / "b" / "water_00000.ply"));
  EXPECT_FALSE(fs::exists(dir_ / "b" / "water_00000.vtk"));
  EXPECT_FALSE(fs::exists(dir_ / "b" / "water.vtk.series"));
  EXPECT_EQ(only.series_file(), dir_ / "b" / "water.ply.series");
}

TEST_F(ParticleFormats, frame_patterns_match_numbered_files_in_numeric_order) {
  for (const char* f : {"water_10.vtk", "water_9.vtk", "water_00002.vtk", "water_x.vtk", "water_.vtk",
                        "water_3.vtk.tmp", "other_1.vtk"})
    spit(dir_ / f, "");
  const auto m = drench::match_frame_pattern((dir_ / "water_{}.vtk").string());
  ASSERT_EQ(m.size(), 3u);
  EXPECT_EQ(m[0].number, "00002");
  EXPECT_EQ(m[1].number, "9");
  EXPECT_EQ(m[2].file, dir_ / "water_10.vtk");
  EXPECT_EQ(drench::fill_frame_pattern("surf/water_{}.obj", "00002"), fs::path("surf/water_00002.obj"));
  EXPECT_EQ(drench::frame_pattern_series("surf/water_{}.obj"), fs::path("surf/water.obj.series"));
  EXPECT_THROW(drench::match_frame_pattern("a_{}_{}.vtk"), std::invalid_argument);
  EXPECT_THROW(drench::match_frame_pattern("dir{}/a.vtk"), std::invalid_argument);
}
