#include "drench/geometry/point_triangle_ccd.hpp"

#include <cmath>

#include "drench/geometry/point_triangle_distance.hpp"

namespace drench {
namespace {

constexpr double u = kUnitRoundoff;

inline Vec3 abs3(const Vec3& v) {
  return v.cwiseAbs();
}

// det[x, y, z] and the permanent of the absolute values, which bounds its rounding error.
inline double triple(const Vec3& x, const Vec3& y, const Vec3& z) {
  return x.cross(y).dot(z);
}
inline double triple_abs(const Vec3& x, const Vec3& y, const Vec3& z) {
  const Vec3 ax = abs3(x), ay = abs3(y), az = abs3(z);
  return (ax[1] * ay[2] + ax[2] * ay[1]) * az[0] + (ax[2] * ay[0] + ax[0] * ay[2]) * az[1] +
         (ax[0] * ay[1] + ax[1] * ay[0]) * az[2];
}

struct Interval {
  double t0, t1;
  double b[4];  // Bernstein coefficients of the coplanarity cubic on [t0, t1]
  int depth;
};

inline void split(const Interval& in, Interval& left, Interval& right) {
  const double* b = in.b;
  const double b01 = 0.5 * (b[0] + b[1]), b12 = 0.5 * (b[1] + b[2]), b23 = 0.5 * (b[2] + b[3]);
  const double b012 = 0.5 * (b01 + b12), b123 = 0.5 * (b12 + b23);
  const double mid = 0.5 * (b012 + b123);
  const double tm = 0.5 * (in.t0 + in.t1);
  left = {in.t0, tm, {b[0], b01, b012, mid}, in.depth + 1};
  right = {tm, in.t1, {mid, b123, b23, b[3]}, in.depth + 1};
}

}  // namespace

double point_triangle_distance_lower_bound(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Two bounds, each valid for any triangle shape; the larger is returned.
  //  (1) The closed triangle is its face plus its edges: the distance is at least the smaller of the
  //      plane distance and the edge distance, and the plane term drops out when the point's projection
  //      is robustly outside one edge.
  //  (2) The triangle lies within its width |n| / longest edge of its edges (thin and zero-area
  //      triangles).
  // A segment distance |p - q(s)| is at least the true one for any s in [0, 1], so only its own rounding
  // counts, whatever the accuracy of s.
  const Vec3 ab = b - a, ac = c - a, bc = c - b, ap = p - a;
  const double scale =
      std::max({ap.lpNorm<Eigen::Infinity>(), ab.lpNorm<Eigen::Infinity>(), ac.lpNorm<Eigen::Infinity>()});
  const Vec3* v[3] = {&a, &b, &c};
  double edges = std::numeric_limits<double>::infinity();
  for (int i = 0; i < 3; ++i) {
    const Vec3& e0 = *v[i];
    const Vec3& e1 = *v[(i + 1) % 3];
    const double s = closest_parameter_on_segment(p, e0, e1);
    edges = std::min(edges, (p - (e0 + s * (e1 - e0))).norm());
  }
  edges -= 16 * u * scale;

  const Vec3 n = ab.cross(ac);
  const double nn = n.norm();
  const double lmax = std::sqrt(std::max({ab.squaredNorm(), ac.squaredNorm(), bc.squaredNorm()}));
  const double thin = lmax > 0 ? edges - nn / lmax * (1 + 8 * u) - 16 * u * scale : edges;
  if (!(nn > 0)) return edges;

  // Edge functions ((e1 - e0) x (p - e0)) . n: negative beyond an edge. The bound covers the rounding
  // of the function and that of n itself (componentwise below 2u times the absolute cross product).
  const Vec3 aa = ab.cwiseAbs(), ca = ac.cwiseAbs();
  const Vec3 n_err =
      4 * u *
      Vec3(aa[1] * ca[2] + aa[2] * ca[1], aa[2] * ca[0] + aa[0] * ca[2], aa[0] * ca[1] + aa[1] * ca[0]);
  bool outside = false;
  for (int i = 0; i < 3 && !outside; ++i) {
    const Vec3& e0 = *v[i];
    const Vec3& e1 = *v[(i + 1) % 3];
    const Vec3 e = e1 - e0, q = p - e0;
    const Vec3 eq = e.cross(q);
    outside = eq.dot(n) < -(32 * u * triple_abs(e, q, n) + 2 * eq.cwiseAbs().dot(n_err));
  }
  const double plane = (std::abs(n.dot(ap)) - 16 * u * triple_abs(ab, ac, ap)) / (nn * (1 + 8 * u));
  const double face_or_edges = outside ? edges : std::min(edges, plane);
  return std::max(face_or_edges, thin);
}

namespace {

// The motion relative to vertex a: translation-invariant and better conditioned.
struct RelativeMotion {
  Vec3 P0, B0, C0, P1, B1, C1;
  double scale;  // largest coordinate of the relative motion
  explicit RelativeMotion(const PointTriangleMotion& m)
      : P0(m.p0 - m.a0), B0(m.b0 - m.a0), C0(m.c0 - m.a0), P1(m.p1 - m.a1), B1(m.b1 - m.a1), C1(m.c1 - m.a1) {
    scale = std::max({P0.lpNorm<Eigen::Infinity>(), P1.lpNorm<Eigen::Infinity>(), B0.lpNorm<Eigen::Infinity>(),
                      B1.lpNorm<Eigen::Infinity>(), C0.lpNorm<Eigen::Infinity>(), C1.lpNorm<Eigen::Infinity>()});
  }
  // Boxes of the relative motion (the point against the triangle that contains the origin at all times),
  // inflated by eta and by rounding, are apart.
  bool boxes_apart(double eta) const {
    Aabb tri;
    tri.add(Vec3::Zero());
    tri.add(B0);
    tri.add(B1);
    tri.add(C0);
    tri.add(C1);
    tri.inflate(eta + 8 * u * scale);
    // Aabb::overlaps's comparisons, combined without a branch per axis: the coupler asks about many pairs,
    // most of them apart on one axis or another, which a branch per axis mispredicts.
    const Aabb p = swept_box(P0, P1);
    return !((tri.lo[0] <= p.hi[0]) & (tri.lo[1] <= p.hi[1]) & (tri.lo[2] <= p.hi[2]) & (p.lo[0] <= tri.hi[0]) &
             (p.lo[1] <= tri.hi[1]) & (p.lo[2] <= tri.hi[2]));
  }
};

}  // namespace

CcdHit point_triangle_ccd(const PointTriangleMotion& m, double eta, int max_depth, int max_intervals) {
  const RelativeMotion rel(m);
  if (rel.boxes_apart(eta)) return {};  // quick rejection
  const Vec3 &P0 = rel.P0, &B0 = rel.B0, &C0 = rel.C0, &P1 = rel.P1, &B1 = rel.B1, &C1 = rel.C1;
  const double scale = rel.scale;

  // Bernstein coefficients of the cubic f(t) = [B(t), C(t), P(t)]: the triple product is trilinear in the
  // three linearly moving vectors, so each coefficient is an average of endpoint triple products.
  const Vec3* Bs[2] = {&B0, &B1};
  const Vec3* Cs[2] = {&C0, &C1};
  const Vec3* Ps[2] = {&P0, &P1};
  double sum[4] = {0, 0, 0, 0};
  double perm_max = 0;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) {
        sum[i + j + k] += triple(*Bs[i], *Cs[j], *Ps[k]);
        perm_max = std::max(perm_max, triple_abs(*Bs[i], *Cs[j], *Ps[k]));
      }
  Interval root{0.0, 1.0, {sum[0], sum[1] / 3, sum[2] / 3, sum[3]}, 0};

  // |f| <= eta |B x C| is the band where the point is within eta of the triangle's plane; |B x C| is
  // bounded by the product of the largest edge lengths over the window.
  const double nmax = std::max(B0.norm(), B1.norm()) * std::max(C0.norm(), C1.norm());
  const double band = eta * nmax * (1 + 4 * u) + 32 * u * perm_max;

  // Relative speeds bound how fast the point-triangle distance can change (it is 1-Lipschitz in each
  // relative position): |d(t) - d(s)| <= |t - s| * lipschitz.
  const double lipschitz = (P1 - P0).norm() + std::max((B1 - B0).norm(), (C1 - C0).norm());

  Interval stack[128];
  int top = 0;
  stack[top++] = root;
  int examined = 0;
  while (top > 0) {
    const Interval iv = stack[--top];
    if (++examined > max_intervals) return {true, iv.t0};
    const double margin = band + iv.depth * 4 * u * perm_max;
    const double* b = iv.b;
    if ((b[0] > margin && b[1] > margin && b[2] > margin && b[3] > margin) ||
        (b[0] < -margin && b[1] < -margin && b[2] < -margin && b[3] < -margin))
      continue;  // stays off the band on this interval
    const double tm = 0.5 * (iv.t0 + iv.t1);
    const Vec3 P = P0 + tm * (P1 - P0), B = B0 + tm * (B1 - B0), C = C0 + tm * (C1 - C0);
    const double d = point_triangle_distance_lower_bound(P, Vec3::Zero(), B, C);
    if (d - 0.5 * (iv.t1 - iv.t0) * lipschitz > eta + 16 * u * scale) continue;  // separated throughout
    if (iv.depth >= max_depth) return {true, iv.t0};
    Interval left, right;
    split(iv, left, right);
    stack[top++] = right;  // left on top: the earliest contact is found first
    stack[top++] = left;
  }
  return {};
}

}  // namespace drench
