#include "drench/geometry/orient.hpp"

#include <array>
#include <boost/multiprecision/cpp_int.hpp>
#include <cassert>
#include <cmath>
#include <cstdint>

namespace drench {
namespace {

using boost::multiprecision::cpp_int;

constexpr double u = kUnitRoundoff;

// Relative error bounds of the filters: Shewchuk's ccwerrboundA = (3 + 16u) u and o3derrboundA =
// (7 + 56u) u, each rounded up to the next integer multiple of u. The extra (1 - 16u) u and (1 - 56u) u
// cover the one rounding of the final addition of the absolute term below, so the bound as computed is
// still an upper bound on the error.
constexpr double kOrient2dRelative = 4 * u;
constexpr double kOrient3dRelative = 8 * u;

// Shewchuk's bounds assume that every product is correct to a relative u. With gradual underflow a
// product below 2^-1022 may instead be off by up to 2^-1075 absolutely (sums and differences of doubles
// that underflow are exact). orient2d rounds two products (error <= 2^-1074); orient3d rounds six
// degree-2 products, each later multiplied by a difference of magnitude <= M, and three degree-3 ones
// (error <= (1 + u)^4 2^-1074 (3M + 1.5) < 2^-1072 (M + 1)). The terms below take a further factor 2^12
// to absorb second-order terms and the rounding of the bound's own evaluation. They are far below any
// determinant of normal-range input, so they only matter when the input is (nearly) subnormal.
constexpr double kOrient2dAbsolute = 0x1p-1060;
constexpr double kOrient3dAbsolutePerMagnitude = 0x1p-1060;  // times (M + 1)

// x = mantissa * 2^exponent exactly, |mantissa| < 2^53. frexp is exact and so is scaling its fraction
// in [0.5, 1) by 2^53, so the integer conversion loses nothing (subnormals included).
struct Dyadic {
  std::int64_t mantissa;
  int exponent;
};

Dyadic to_dyadic(double x) {
  assert(std::isfinite(x) && "orientation predicates need finite coordinates");
  int e = 0;
  const double fraction = std::frexp(x, &e);
  return {static_cast<std::int64_t>(std::ldexp(fraction, 53)), e - 53};
}

// One coordinate of N points as integers on a common scale 2^e, e the smallest exponent among them.
// Scaling one coordinate axis of every point by the same positive factor scales the determinant by that
// factor (it multiplies one column), so the sign survives, and the integers stay as short as possible.
template <std::size_t N>
std::array<cpp_int, N> to_common_scale(const std::array<double, N>& xs) {
  std::array<Dyadic, N> d;
  int lowest = 0;
  for (std::size_t i = 0; i < N; ++i) {
    d[i] = to_dyadic(xs[i]);
    if (i == 0 || d[i].exponent < lowest) lowest = d[i].exponent;
  }
  std::array<cpp_int, N> out;
  for (std::size_t i = 0; i < N; ++i) {
    // Shift the magnitude, then restore the sign: cpp_int is sign-magnitude, which keeps this obvious.
    cpp_int m = d[i].mantissa < 0 ? -d[i].mantissa : d[i].mantissa;
    m <<= static_cast<unsigned>(d[i].exponent - lowest);
    out[i] = d[i].mantissa < 0 ? cpp_int(-m) : m;
  }
  return out;
}

// Cases the filter cannot certify but that are exactly zero and common in practice (shared vertices,
// points in one axis-aligned plane): a repeated point, or one coordinate equal in all points (then a
// column of the determinant vanishes). They spare the big-integer stage.
bool obviously_zero(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return a == b || a == c || b == c || (a.x() == b.x() && a.x() == c.x()) ||
         (a.y() == b.y() && a.y() == c.y());
}

bool obviously_zero(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  if (a == b || a == c || a == d || b == c || b == d || c == d) return true;
  for (int k = 0; k < 3; ++k) {
    if (a[k] == b[k] && a[k] == c[k] && a[k] == d[k]) return true;
  }
  return false;
}

}  // namespace

int orient2d_exact(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const auto x = to_common_scale<3>({a.x(), b.x(), c.x()});
  const auto y = to_common_scale<3>({a.y(), b.y(), c.y()});
  const cpp_int det = (x[1] - x[0]) * (y[2] - y[0]) - (y[1] - y[0]) * (x[2] - x[0]);
  return det.sign();
}

int orient3d_exact(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  std::array<cpp_int, 3> ux, vx, wx;  // b - a, c - a, d - a, indexed by axis
  for (int k = 0; k < 3; ++k) {
    const auto s = to_common_scale<4>({a[k], b[k], c[k], d[k]});
    ux[k] = s[1] - s[0];
    vx[k] = s[2] - s[0];
    wx[k] = s[3] - s[0];
  }
  const cpp_int det = ux[0] * (vx[1] * wx[2] - vx[2] * wx[1]) - ux[1] * (vx[0] * wx[2] - vx[2] * wx[0]) +
                      ux[2] * (vx[0] * wx[1] - vx[1] * wx[0]);
  return det.sign();
}

int orient2d(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  const double ux = b.x() - a.x(), uy = b.y() - a.y();
  const double vx = c.x() - a.x(), vy = c.y() - a.y();
  const double left = ux * vy, right = uy * vx;
  const double det = left - right;
  const double bound = kOrient2dRelative * (std::abs(left) + std::abs(right)) + kOrient2dAbsolute;
  // Written so that NaN (from overflow, inf - inf) fails both tests and goes to the exact stage.
  if (det > bound) return 1;
  if (-det > bound) return -1;
  if (obviously_zero(a, b, c)) return 0;
  return orient2d_exact(a, b, c);
}

int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  const Vec3 ua = b - a, va = c - a, wa = d - a;
  // Shewchuk's evaluation order, with (u, v, w) in the roles of his (a - d, b - d, c - d): the bound is
  // proven for exactly this expression.
  const double vxwy = va.x() * wa.y(), wxvy = wa.x() * va.y();
  const double wxuy = wa.x() * ua.y(), uxwy = ua.x() * wa.y();
  const double uxvy = ua.x() * va.y(), vxuy = va.x() * ua.y();
  const double det = ua.z() * (vxwy - wxvy) + va.z() * (wxuy - uxwy) + wa.z() * (uxvy - vxuy);
  const double permanent = (std::abs(vxwy) + std::abs(wxvy)) * std::abs(ua.z()) +
                           (std::abs(wxuy) + std::abs(uxwy)) * std::abs(va.z()) +
                           (std::abs(uxvy) + std::abs(vxuy)) * std::abs(wa.z());
  const double magnitude =
      std::max({ua.cwiseAbs().maxCoeff(), va.cwiseAbs().maxCoeff(), wa.cwiseAbs().maxCoeff()});
  const double bound = kOrient3dRelative * permanent + kOrient3dAbsolutePerMagnitude * (magnitude + 1.0);
  // An overflow makes the bound inf or NaN, and either fails both tests.
  if (det > bound) return 1;
  if (-det > bound) return -1;
  if (obviously_zero(a, b, c, d)) return 0;
  return orient3d_exact(a, b, c, d);
}

}  // namespace drench
