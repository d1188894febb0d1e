#pragma once
// Exact orientation predicates: the sign of a determinant of coordinate differences, correct for every
// finite double input (no epsilon, no "almost zero"). Every exact geometric decision in drench rests on
// these two.
#include <Eigen/Core>

#include "drench/geometry/vec.hpp"

namespace drench {

// Sign of det[b - a, c - a, d - a] = ((b - a) x (c - a)) . (d - a): +1 when d lies on the side of the
// plane (a, b, c) that its normal (b - a) x (c - a) points to (a, b, c counterclockwise seen from d),
// -1 on the other side, 0 exactly when the four points are coplanar. Like any determinant it is
// alternating: swapping two arguments flips the sign.
//
// A semi-static floating-point filter (Shewchuk 1997, "Adaptive precision floating-point arithmetic and
// fast robust geometric predicates", bound o3derrboundA, widened for gradual underflow) decides almost
// every call; the rest are evaluated exactly in integer arithmetic. Inputs must be finite.
int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Sign of det[b - a, c - a]: +1 when (a, b, c) turn counterclockwise, -1 clockwise, 0 exactly when the
// three points are collinear (or coincide). Same filter-then-exact scheme as orient3d (bound
// ccwerrboundA). Inputs must be finite.
int orient2d(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c);

// The exact stages alone, without the filter: slow references for tests and benchmarks.
int orient3d_exact(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);
int orient2d_exact(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c);

}  // namespace drench
