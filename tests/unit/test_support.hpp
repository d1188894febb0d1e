#pragma once
// Helpers shared by the unit tests: random vectors, triangle shape, hand-made motions, the CCD query files.
#include <algorithm>
#include <filesystem>
#include <random>
#include <vector>

#include "drench/geometry/point_triangle_ccd.hpp"

namespace drench::test {

inline Vec3 random_vec(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

// Sine of the sharpest angle (up to a factor of at most 2): 1 / how badly the triangle is conditioned.
inline double min_sine(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double area2 = (b - a).cross(c - a).norm();
  const double lmax2 = std::max({(b - a).squaredNorm(), (c - a).squaredNorm(), (c - b).squaredNorm()});
  return area2 / lmax2;
}

// A triangle that does not move, and a point moving from p0 to p1.
inline PointTriangleMotion static_triangle(const Vec3& p0, const Vec3& p1, const Vec3& a, const Vec3& b,
                                           const Vec3& c) {
  return {p0, a, b, c, p1, a, b, c};
}

// The folder of CCD queries with exact answers (../shared/data/ccd-queries), absent in a user's clone.
inline std::filesystem::path ccd_query_folder() {
  return DRENCH_SHARED_DATA "/ccd-queries";
}

// Its *.csv files in name order (the folder also holds README.md and LICENSE).
inline std::vector<std::filesystem::path> ccd_query_files() {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(ccd_query_folder()))
    if (entry.is_regular_file() && entry.path().extension() == ".csv") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace drench::test
