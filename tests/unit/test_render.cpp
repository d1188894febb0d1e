#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "drench/io/frames.hpp"
#include "drench/io/render.hpp"
#include "test_files.hpp"

namespace fs = std::filesystem;
using drench::RenderMesh;
using drench::RenderParticles;
using drench::RenderScene;
using drench::RgbImage;
using drench::speed_colour;
using drench::Tri;
using drench::Vec3;
using drench::View;

namespace {

using Rgb = std::array<uint8_t, 3>;
constexpr Rgb kWhite = {255, 255, 255};
constexpr drench::RenderStyle kBare{.legend = false, .caption = false};

Rgb pixel(const RgbImage& img, int x, int y) {
  const std::size_t i = 3 * (static_cast<std::size_t>(y) * img.width + x);
  return {img.pixels[i], img.pixels[i + 1], img.pixels[i + 2]};
}

// Where colour c is in the picture: its pixel count and their mean position.
struct Blob {
  int count = 0;
  double x = 0, y = 0;
};
Blob find(const RgbImage& img, const Rgb& c) {
  Blob b;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (pixel(img, x, y) == c) {
        ++b.count;
        b.x += x;
        b.y += y;
      }
  if (b.count > 0) b.x /= b.count, b.y /= b.count;
  return b;
}

RenderParticles particles(std::vector<Vec3> positions, const std::vector<double>& speeds) {
  RenderParticles p{"water", std::move(positions), {}, 0.0};
  for (double s : speeds) p.velocities.emplace_back(s, 0.0, 0.0);
  return p;
}

// A triangle in the plane z = 0 much larger than the particles' region around the origin, facing +z.
RenderMesh big_triangle_at_z0() {
  return {"cloth", {{-2, -2, 0}, {2, -2, 0}, {0, 2, 0}}, {Tri{0, 1, 2}}, {}};
}

TEST(Render, ImageHasTheRequestedSize) {
  RenderScene scene;
  scene.particles.push_back(particles({{0, 0, 0}, {1, 1, 1}}, {0, 1}));
  scene.meshes.push_back(big_triangle_at_z0());
  for (View view : {View::side, View::top}) {
    const RgbImage img = drench::render(scene, view, 123, 77);
    EXPECT_EQ(img.width, 123);
    EXPECT_EQ(img.height, 77);
    EXPECT_EQ(img.pixels.size(), 123u * 77u * 3u);
  }
  const RgbImage empty = drench::render(RenderScene{}, View::side, 40, 30);
  EXPECT_EQ(find(empty, kWhite).count, 40 * 30);
}

TEST(Render, ParticlePixelsHaveTheColourOfTheirSpeed) {
  RenderScene scene;
  scene.particles.push_back(particles({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}}, {0.5, 1.5, 2.5}));
  const RgbImage img = drench::render(scene, View::side, 300, 100, kBare);
  const Blob slow = find(img, speed_colour(0.0)), mid = find(img, speed_colour(0.5)),
             fast = find(img, speed_colour(1.0));
  // Discs of 2 px radius: about 12 pixels each, nothing else in the picture.
  for (const Blob& b : {slow, mid, fast}) {
    EXPECT_GE(b.count, 9);
    EXPECT_LE(b.count, 21);
  }
  EXPECT_EQ(slow.count + mid.count + fast.count + find(img, kWhite).count, 300 * 100);
  EXPECT_LT(slow.x, mid.x);
  EXPECT_LT(mid.x, fast.x);
  EXPECT_NEAR(mid.x - slow.x, fast.x - mid.x, 1.0);
  EXPECT_NEAR(slow.y, fast.y, 0.5);
}

TEST(Render, ParticleBehindOpaqueTriangleIsHidden) {
  RenderScene scene;
  // Side view looks along -z: z = -0.5 is behind the triangle, z = +0.5 in front of it.
  scene.particles.push_back(particles({{0, 0, -0.5}, {0.3, 0, 0.5}}, {2.0, 0.0}));
  scene.meshes.push_back(big_triangle_at_z0());
  const Rgb behind = speed_colour(1.0), in_front = speed_colour(0.0);

  const RgbImage img = drench::render(scene, View::side, 200, 200, kBare);
  EXPECT_EQ(find(img, behind).count, 0);
  EXPECT_GT(find(img, in_front).count, 0);
  const int cx = img.width / 2, cy = img.height / 2;  // (0, 0) projects near the centre
  EXPECT_NE(pixel(img, cx, cy), kWhite) << "the triangle covers the hidden particle's place";

  // The same particle without the triangle, or seen from the top (the triangle is then edge-on), shows.
  RenderScene open = scene;
  open.meshes.clear();
  EXPECT_GT(find(drench::render(open, View::side, 200, 200, kBare), behind).count, 0);
  EXPECT_GT(find(drench::render(scene, View::top, 200, 200, kBare), behind).count, 0);
}

TEST(Render, TopViewDiffersFromSideViewAsGeometrySays) {
  RenderScene scene;
  // a at the origin, b one metre along +x and +z, c one metre above a.
  scene.particles.push_back(particles({{0, 0, 0}, {1, 0, 1}, {0, 1, 0}}, {0.0, 2.0, 1.0}));
  const Rgb a_colour = speed_colour(0.0), b_colour = speed_colour(1.0), c_colour = speed_colour(0.5);

  const RgbImage side = drench::render(scene, View::side, 200, 200, kBare);
  const Blob a = find(side, a_colour), b = find(side, b_colour), c = find(side, c_colour);
  ASSERT_GT(a.count, 0);
  ASSERT_GT(b.count, 0);
  ASSERT_GT(c.count, 0);
  EXPECT_GT(b.x, a.x + 50);  // x right
  EXPECT_NEAR(b.y, a.y, 0.5);
  EXPECT_NEAR(c.x, a.x, 0.5);
  EXPECT_LT(c.y, a.y - 50);  // y up

  const RgbImage top = drench::render(scene, View::top, 200, 200, kBare);
  const Blob ta = find(top, a_colour), tb = find(top, b_colour), tc = find(top, c_colour);
  EXPECT_EQ(ta.count, 0) << "c is straight above a and hides it";
  ASSERT_GT(tb.count, 0);
  ASSERT_GT(tc.count, 0);
  EXPECT_GT(tb.x, tc.x + 50);  // x right
  EXPECT_GT(tb.y, tc.y + 50);  // z down
}

TEST(Render, SheetSeenEdgeOnIsStillDrawn) {
  RenderScene scene;  // a horizontal square: in the side view its triangles have no area
  scene.meshes.push_back(
      {"cloth", {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}}, {Tri{0, 1, 2}, Tri{0, 2, 3}}, {}});
  scene.particles.push_back(particles({{0, 0.5, 0}, {0, -0.5, 0}}, {0, 1}));
  const RgbImage img = drench::render(scene, View::side, 200, 200, kBare);
  const int sheet_row = img.height / 2;
  EXPECT_NE(pixel(img, img.width / 2, sheet_row), kWhite);
  EXPECT_NE(pixel(img, img.width / 4, sheet_row), kWhite);
  EXPECT_GT(find(img, speed_colour(0.0)).count, 0);
  EXPECT_GT(find(img, speed_colour(1.0)).count, 0);
}

int brightness(const Rgb& c) {
  return c[0] + c[1] + c[2];
}

TEST(Render, WetClothIsDarker) {
  RenderScene scene;  // two equal squares side by side facing +z; the right one soaked
  scene.meshes.push_back(
      {"dry", {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}, {Tri{0, 1, 2}, Tri{0, 2, 3}}, {}});
  scene.meshes.push_back({"wet",
                          {{2, 0, 0}, {3, 0, 0}, {3, 1, 0}, {2, 1, 0}},
                          {Tri{0, 1, 2}, Tri{0, 2, 3}},
                          {1.0, 1.0, 1.0, 1.0}});
  const RgbImage img = drench::render(scene, View::side, 300, 100, kBare);
  const Rgb dry = pixel(img, img.width / 2 - 75, img.height / 2);
  const Rgb wet = pixel(img, img.width / 2 + 75, img.height / 2);
  EXPECT_NE(dry, kWhite);
  EXPECT_NE(wet, kWhite);
  EXPECT_LT(brightness(wet), brightness(dry) - 100);

  scene.meshes[1].saturation.clear();  // without saturation both look alike
  const RgbImage plain = drench::render(scene, View::side, 300, 100, kBare);
  EXPECT_EQ(pixel(plain, plain.width / 2 + 75, plain.height / 2), dry);
}

TEST(Render, LegendShowsTheColourRampBesideThePicture) {
  RenderScene scene;
  scene.particles.push_back(particles({{0, 0, 0}, {1, 0, 0}}, {0.0, 3.0}));
  // Both particles lie on the middle row; the bar's ends are its top and bottom rows.
  const auto fast_particle_x = [](const RgbImage& img) {
    double sum = 0;
    int n = 0;
    for (int y = img.height / 2 - 5; y < img.height / 2 + 5; ++y)
      for (int x = 0; x < img.width; ++x)
        if (pixel(img, x, y) == speed_colour(1.0)) sum += x, ++n;
    return n > 0 ? sum / n : -1.0;
  };
  const auto ramp_ends_right_of = [](const RgbImage& img, double x0) {
    int n = 0;
    for (int y = 0; y < img.height; ++y)
      for (int x = static_cast<int>(x0) + 4; x < img.width; ++x)
        n += pixel(img, x, y) == speed_colour(0.0) || pixel(img, x, y) == speed_colour(1.0);
    return n;
  };
  const RgbImage bare = drench::render(scene, View::side, 400, 300, kBare);
  const RgbImage with = drench::render(scene, View::side, 400, 300);
  ASSERT_GT(fast_particle_x(bare), 0);
  ASSERT_GT(fast_particle_x(with), 0);
  EXPECT_EQ(ramp_ends_right_of(bare, fast_particle_x(bare)), 0);
  EXPECT_GT(ramp_ends_right_of(with, fast_particle_x(with)), 10);
}

// `load` throws std::runtime_error whose message contains `name`.
void expect_error_naming(const std::function<void()>& load, const std::string& name) {
  try {
    load();
    ADD_FAILURE() << "no exception; expected one naming " << name;
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
  }
}

class LoadFrame : public drench::test::TempDirTest {
 protected:
  LoadFrame() : TempDirTest("render") {}
};

const std::vector<Vec3> kSquare = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
const std::vector<Tri> kSquareTris = {Tri{0, 1, 2}, Tri{0, 2, 3}};

TEST_F(LoadFrame, MissingDirectoryThrowsNamingIt) {
  const fs::path missing = dir_ / "no_such_run";
  expect_error_naming([&] { drench::load_frame(missing, -1); }, missing.string());
  EXPECT_THROW(drench::load_frame(dir_, -1), std::runtime_error);  // exists, but holds no frames
}

TEST_F(LoadFrame, LastFrameIsTheLastEveryParticipantHas) {
  drench::FrameSeries water(dir_ / "frames", "water"), cloth(dir_ / "frames", "cloth");
  const std::vector<Vec3> p = {{0, 0, 0}, {0.01, 0, 0}, {0, 0.02, 0}}, v = {{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};
  const std::vector<double> saturation = {0.0, 0.25, 0.5, 1.0};
  for (int f = 0; f < 3; ++f) water.write_particles(f, 0.01 * f, p, v);
  cloth.write_mesh(0, 0.0, kSquare, kSquareTris);
  cloth.write_mesh(1, 0.01, kSquare, kSquareTris, {{"mass", saturation}, {"saturation", saturation}});

  const RenderScene last = drench::load_frame(dir_, -1);  // water has frame 2, the cloth does not
  EXPECT_EQ(last.frame, 1);
  EXPECT_DOUBLE_EQ(last.time, 0.01);
  ASSERT_EQ(last.particles.size(), 1u);
  EXPECT_EQ(last.particles[0].name, "water");
  EXPECT_EQ(last.particles[0].positions, p);
  EXPECT_EQ(last.particles[0].velocities, v);
  EXPECT_NEAR(last.particles[0].spacing, 0.01, 1e-12);
  ASSERT_EQ(last.meshes.size(), 1u);
  EXPECT_EQ(last.meshes[0].vertices, kSquare);
  EXPECT_EQ(last.meshes[0].triangles, kSquareTris);
  EXPECT_EQ(last.meshes[0].saturation, saturation);

  EXPECT_TRUE(drench::load_frame(dir_, 0).meshes[0].saturation.empty());
  EXPECT_EQ(drench::load_frame(dir_ / "frames", 0).frame, 0) << "the frames folder itself also works";
  expect_error_naming([&] { drench::load_frame(dir_, 2); }, "cloth_00002.obj");
  EXPECT_THROW(drench::load_frame(dir_, -2), std::invalid_argument);
}

// A run with `output.particles: ply` has no particle .vtk: its .ply frames (and .ply.series times) are drawn.
TEST_F(LoadFrame, PlyOnlyParticleFramesAreDrawn) {
  drench::FrameSeries water(dir_ / "frames", "water", drench::ParticleFormat::ply), cloth(dir_ / "frames", "cloth");
  const std::vector<Vec3> p = {{0, 0, 0}, {0.01, 0, 0}, {0, 0.02, 0}}, v = {{1, 0, 0}, {0, 2, 0}, {0, 0, 3}};
  for (int f = 0; f < 2; ++f) {
    water.write_particles(f, 0.02 * f, p, v);
    cloth.write_mesh(f, 0.02 * f, kSquare, kSquareTris);
  }
  ASSERT_FALSE(fs::exists(water.frame_file(1, ".vtk")));
  const RenderScene last = drench::load_frame(dir_, -1);
  EXPECT_EQ(last.frame, 1);
  EXPECT_DOUBLE_EQ(last.time, 0.02);
  ASSERT_EQ(last.particles.size(), 1u);
  EXPECT_EQ(last.particles[0].positions, p);
  EXPECT_EQ(last.particles[0].velocities, v);
  ASSERT_EQ(last.meshes.size(), 1u);
}

TEST_F(LoadFrame, SaturationReadsFromAsciiVtkToo) {
  drench::FrameSeries cloth(dir_, "cloth");
  const std::vector<double> saturation = {0.1, 1.0 / 3.0, 0.7, 1.0};
  cloth.write_mesh(0, 0.0, kSquare, kSquareTris);
  drench::write_mesh_vtk(cloth.frame_file(0, ".vtk"), kSquare, kSquareTris, {{"saturation", saturation}},
                         drench::VtkEncoding::ascii);
  EXPECT_EQ(drench::load_frame(dir_, 0).meshes[0].saturation, saturation);
}

TEST_F(LoadFrame, MalformedFilesThrowNamingThem) {
  drench::FrameSeries cloth(dir_, "cloth");
  const std::vector<double> saturation = {0.1, 0.2, 0.3, 0.4};
  cloth.write_mesh(0, 0.0, kSquare, kSquareTris, {{"saturation", saturation}});
  const fs::path vtk = cloth.frame_file(0, ".vtk");
  fs::resize_file(vtk, fs::file_size(vtk) - 9);  // cut into the saturation values
  expect_error_naming([&] { drench::load_frame(dir_, 0); }, vtk.string());

  cloth.write_mesh(0, 0.0, kSquare, kSquareTris, {{"saturation", saturation}});  // whole again
  const fs::path particles = dir_ / "water_00000.vtk";
  std::ofstream(particles) << "# vtk DataFile Version 3.0\nbroken\n";
  expect_error_naming([&] { drench::load_frame(dir_, 0); }, particles.string());
}

}  // namespace
