// plot_loglog: points land where log-log axes put them, unplaceable points are left out, bad sizes refused.
#include <gtest/gtest.h>

#include <array>

#include "drench/io/plot.hpp"

namespace {

using drench::PlotSeries;
using drench::PlotSpec;
using drench::RgbImage;

// Mean position and count of the pixels of colour c.
struct Blob {
  int count = 0;
  double x = 0, y = 0;
};
Blob find(const RgbImage& img, const std::array<uint8_t, 3>& c) {
  Blob b;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      const std::size_t i = 3 * (static_cast<std::size_t>(y) * img.width + x);
      if (img.pixels[i] == c[0] && img.pixels[i + 1] == c[1] && img.pixels[i + 2] == c[2])
        ++b.count, b.x += x, b.y += y;
    }
  if (b.count > 0) b.x /= b.count, b.y /= b.count;
  return b;
}

constexpr std::array<uint8_t, 3> kFirst = {31, 119, 180}, kSecond = {214, 39, 40}, kThird = {44, 160, 44};

TEST(PlotLogLog, ten_lies_halfway_between_one_and_a_hundred_on_both_axes) {
  PlotSpec spec{"t", "x", "y", {{"a", {1}, {1}}, {"b", {100}, {100}}, {"c", {10}, {10}}}, false};
  const RgbImage img = drench::plot_loglog(spec, 600, 400);
  const Blob a = find(img, kFirst), b = find(img, kSecond), c = find(img, kThird);
  ASSERT_GT(a.count, 0);
  ASSERT_GT(b.count, 0);
  ASSERT_GT(c.count, 0);
  EXPECT_GT(b.x, a.x + 100);                 // right
  EXPECT_LT(b.y, a.y - 100);                 // and up
  EXPECT_NEAR(c.x, 0.5 * (a.x + b.x), 1.0);  // a linear axis would put 10 at 9/99 of the way
  EXPECT_NEAR(c.y, 0.5 * (a.y + b.y), 1.0);
}

TEST(PlotLogLog, points_that_log_axes_cannot_hold_are_left_out) {
  PlotSpec spec{"t", "x", "y", {{"a", {1, 2}, {0.0, -1.0}}, {"b", {1, 10}, {1, 10}}}, false};
  const RgbImage img = drench::plot_loglog(spec, 300, 200);
  EXPECT_EQ(find(img, kFirst).count, 0);   // y = 0 and y < 0: nothing drawn
  EXPECT_GT(find(img, kSecond).count, 0);  // positive control: the other series is there
  spec.series.pop_back();
  EXPECT_EQ(find(drench::plot_loglog(spec, 300, 200), kFirst).count, 0);  // nothing to place: a frame only
}

TEST(PlotLogLog, too_small_a_picture_or_unequal_lengths_are_refused) {
  EXPECT_THROW(drench::plot_loglog(PlotSpec{}, 100, 400), std::invalid_argument);
  EXPECT_THROW(drench::plot_loglog(PlotSpec{"t", "x", "y", {{"a", {1, 2}, {1}}}}, 300, 200),
               std::invalid_argument);
}

}  // namespace
