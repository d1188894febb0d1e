#include "drench/coupling/leak_verifier.hpp"

#include <algorithm>
#include <boost/multiprecision/cpp_int.hpp>
#include <cmath>

#include "drench/coupling/parallel.hpp"

namespace drench {
namespace {

using Int = boost::multiprecision::cpp_int;
using IVec = std::array<Int, 3>;

// ---- exact integer geometry --------------------------------------------------------------------

IVec sub(const IVec& a, const IVec& b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
IVec cross(const IVec& a, const IVec& b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
Int dot(const IVec& a, const IVec& b) {
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// A polynomial on the current interval in scaled Bernstein form: the true coefficients are c_k / s for
// one positive s, so the signs of c_k bound the polynomial's sign (convex hull property).
using Poly = std::vector<Int>;

// Midpoint de Casteljau without division: both halves come out scaled by 2^degree.
void split(const Poly& c, Poly& left, Poly& right) {
  const size_t n = c.size() - 1;
  std::vector<Int> row = c;
  left.assign(n + 1, 0);
  right.assign(n + 1, 0);
  left[0] = row[0] << n;
  right[n] = row[n] << n;
  for (size_t level = 1; level <= n; ++level) {
    for (size_t i = 0; i + level <= n; ++i) row[i] = row[i] + row[i + 1];  // 2^level * true value
    left[level] = row[0] << (n - level);
    right[n - level] = row[n - level] << (n - level);
  }
}

bool all_positive(const Poly& c) {
  return std::all_of(c.begin(), c.end(), [](const Int& x) { return x > 0; });
}
bool all_negative(const Poly& c) {
  return std::all_of(c.begin(), c.end(), [](const Int& x) { return x < 0; });
}

// Scaled Bernstein coefficients of products of linear vector functions, each given by its values at the
// interval ends: a multilinear form of them is a polynomial whose coefficient k averages the form over
// the endpoint choices with k ends at t1.
Poly bernstein_cubic(const IVec* B, const IVec* C, const IVec* P) {
  // [B, C, P] is trilinear: coefficient k averages the C(3,k) endpoint products with k ones; scaled by 3.
  Poly c(4, 0);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) c[i + j + k] += dot(cross(B[i], C[j]), P[k]);
  c[0] *= 3;
  c[3] *= 3;
  return c;
}

Poly bernstein_quartic(const IVec* X, const IVec* Y, const IVec* B, const IVec* C) {
  // (X x Y) . (B x C), multilinear in four linear functions; coefficient k averages C(4,k) products:
  // scaled by 12 the weights are 12, 3, 2, 3, 12.
  static const int weight[5] = {12, 3, 2, 3, 12};
  Poly c(5, 0);
  IVec xy[2][2], bc[2][2];
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j) xy[i][j] = cross(X[i], Y[j]), bc[i][j] = cross(B[i], C[j]);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int l = 0; l < 2; ++l)
        for (int m = 0; m < 2; ++m) c[i + j + l + m] += dot(xy[i][j], bc[l][m]);
  for (int k = 0; k < 5; ++k) c[k] *= weight[k];
  return c;
}

struct Interval {
  IVec P[2], B[2], C[2];  // relative positions at both ends, all scaled by 2^scale
  Poly f, g[3];
  int depth;
};

// The point box and the triangle box over the interval never meet: the triangle at any time of the
// interval lies in the convex hull of its vertices at both ends (vertices move linearly).
bool boxes_apart(const Interval& iv) {
  for (int axis = 0; axis < 3; ++axis) {
    const Int& p0 = iv.P[0][axis];
    const Int& p1 = iv.P[1][axis];
    const Int plo = std::min(p0, p1), phi = std::max(p0, p1);
    Int tlo = 0, thi = 0;  // vertex a is the origin
    for (int k = 0; k < 2; ++k)
      for (const Int* v : {&iv.B[k][axis], &iv.C[k][axis]}) tlo = std::min(tlo, *v), thi = std::max(thi, *v);
    if (phi < tlo || plo > thi) return true;
  }
  return false;
}

bool excluded(const Interval& iv) {
  if (all_positive(iv.f) || all_negative(iv.f)) return true;  // never coplanar
  for (const Poly& g : iv.g)
    if (all_negative(g)) return true;  // whenever coplanar, strictly outside one edge
  return boxes_apart(iv);
}

void fill_polys(Interval& iv) {
  IVec negP[2] = {{-iv.P[0][0], -iv.P[0][1], -iv.P[0][2]}, {-iv.P[1][0], -iv.P[1][1], -iv.P[1][2]}};
  IVec BP[2] = {sub(iv.B[0], iv.P[0]), sub(iv.B[1], iv.P[1])};
  IVec CP[2] = {sub(iv.C[0], iv.P[0]), sub(iv.C[1], iv.P[1])};
  iv.f = bernstein_cubic(iv.B, iv.C, iv.P);
  iv.g[0] = bernstein_quartic(BP, CP, iv.B, iv.C);
  iv.g[1] = bernstein_quartic(CP, negP, iv.B, iv.C);
  iv.g[2] = bernstein_quartic(negP, BP, iv.B, iv.C);
}

// Doubles to integers with one common binary exponent: exact.
void to_integers(const Vec3* v, int count, IVec* out) {
  int emin = INT32_MAX;
  for (int i = 0; i < count; ++i)
    for (int k = 0; k < 3; ++k)
      if (v[i][k] != 0) {
        int e;
        std::frexp(v[i][k], &e);
        emin = std::min(emin, e - 53);
      }
  for (int i = 0; i < count; ++i)
    for (int k = 0; k < 3; ++k) {
      if (v[i][k] == 0) {
        out[i][k] = 0;
        continue;
      }
      int e;
      const double m = std::frexp(v[i][k], &e);
      Int mant = static_cast<long long>(std::ldexp(m, 53));  // exact: |m| in [0.5, 1)
      out[i][k] = mant << (e - 53 - emin);
    }
}

// ---- floating-point filters, rigorous under the standard rounding model ------------------------

constexpr double u = std::numeric_limits<double>::epsilon() / 2;

double segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  const double s = l2 > 0 ? std::clamp((p - a).dot(ab) / l2, 0.0, 1.0) : 0.0;
  return (p - (a + s * ab)).norm();
}

// Permanent of |X|, |Y|, |Z|: bounds the rounding error of the triple product (X x Y) . Z.
double permanent(const Vec3& X, const Vec3& Y, const Vec3& Z) {
  const Vec3 x = X.cwiseAbs(), y = Y.cwiseAbs(), z = Z.cwiseAbs();
  return (x[1] * y[2] + x[2] * y[1]) * z[0] + (x[2] * y[0] + x[0] * y[2]) * z[1] +
         (x[0] * y[1] + x[1] * y[0]) * z[2];
}

// The pair cannot touch: the coplanarity cubic keeps one sign with margin, or the start distance exceeds
// all the relative motion of the window.
bool float_filter_clears(const Vec3& p0, const Vec3& a0, const Vec3& b0, const Vec3& c0, const Vec3& p1,
                         const Vec3& a1, const Vec3& b1, const Vec3& c1) {
  const Vec3 P[2] = {p0 - a0, p1 - a1}, B[2] = {b0 - a0, b1 - a1}, C[2] = {c0 - a0, c1 - a1};
  double coef[4] = {0, 0, 0, 0}, bound = 0;
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 2; ++j)
      for (int k = 0; k < 2; ++k) {
        coef[i + j + k] += B[i].cross(C[j]).dot(P[k]);
        bound += permanent(B[i], C[j], P[k]);
      }
  // Each coefficient is a sum of at most 3 triple products of inputs carrying one rounding each.
  const double margin = 64 * u * bound;
  if ((coef[0] > margin && coef[1] > margin && coef[2] > margin && coef[3] > margin) ||
      (coef[0] < -margin && coef[1] < -margin && coef[2] < -margin && coef[3] < -margin))
    return true;
  // Distance from the start point to the start triangle's edges, or its plane inside the triangle, is at
  // least the smaller of the edge distances and the plane distance; motion is bounded by endpoint moves.
  // The plane distance |n . P| / |n| carries the rounding of the triple product, which on a thin
  // triangle (small |n|) is large next to it: its bound is taken off before dividing.
  const Vec3 n = B[0].cross(C[0]);
  const double nn = n.norm();
  double d = std::min({segment_distance(P[0], Vec3::Zero(), B[0]), segment_distance(P[0], B[0], C[0]),
                       segment_distance(P[0], C[0], Vec3::Zero())});
  if (nn > 0) {
    d = std::min(d, (std::abs(n.dot(P[0])) - 16 * u * permanent(B[0], C[0], P[0])) / (nn * (1 + 8 * u)));
  }
  const double reach = (P[1] - P[0]).norm() + std::max((B[1] - B[0]).norm(), (C[1] - C[0]).norm());
  const double scale =
      std::max({P[0].norm(), B[0].norm(), C[0].norm(), P[1].norm(), B[1].norm(), C[1].norm()});
  return d - reach > 1e3 * u * scale;
}

}  // namespace

bool exact_point_triangle_touch(const Vec3& p0, const Vec3& a0, const Vec3& b0, const Vec3& c0,
                                const Vec3& p1, const Vec3& a1, const Vec3& b1, const Vec3& c1) {
  const Vec3 in[8] = {p0, a0, b0, c0, p1, a1, b1, c1};
  IVec I[8];
  to_integers(in, 8, I);
  Interval root;
  root.P[0] = sub(I[0], I[1]), root.B[0] = sub(I[2], I[1]), root.C[0] = sub(I[3], I[1]);
  root.P[1] = sub(I[4], I[5]), root.B[1] = sub(I[6], I[5]), root.C[1] = sub(I[7], I[5]);
  root.depth = 0;
  fill_polys(root);
  constexpr int kMaxDepth = 30;
  std::vector<Interval> stack{root};
  while (!stack.empty()) {
    Interval iv = std::move(stack.back());
    stack.pop_back();
    if (excluded(iv)) continue;
    if (iv.depth >= kMaxDepth) return true;
    // Child ends scaled by 2 so they stay integral: the parent's ends doubled, or the sum of both ends
    // (the midpoint).
    Interval left, right;
    IVec midP, midB, midC;
    for (int a = 0; a < 3; ++a) {
      midP[a] = iv.P[0][a] + iv.P[1][a];
      midB[a] = iv.B[0][a] + iv.B[1][a];
      midC[a] = iv.C[0][a] + iv.C[1][a];
    }
    auto twice = [](const IVec& v) { return IVec{v[0] << 1, v[1] << 1, v[2] << 1}; };
    left.P[0] = twice(iv.P[0]), left.B[0] = twice(iv.B[0]), left.C[0] = twice(iv.C[0]);
    left.P[1] = midP, left.B[1] = midB, left.C[1] = midC;
    right.P[0] = midP, right.B[0] = midB, right.C[0] = midC;
    right.P[1] = twice(iv.P[1]), right.B[1] = twice(iv.B[1]), right.C[1] = twice(iv.C[1]);
    split(iv.f, left.f, right.f);
    for (int k = 0; k < 3; ++k) split(iv.g[k], left.g[k], right.g[k]);
    left.depth = right.depth = iv.depth + 1;
    stack.push_back(std::move(right));
    stack.push_back(std::move(left));
  }
  return false;
}

LeakReport verify_no_leaks(std::span<const BodyView> bodies) {
  return LeakVerifier().verify(bodies);
}

LeakReport LeakVerifier::verify(std::span<const BodyView> bodies) {
  std::vector<Item>&particles = particles_, &triangles = triangles_;
  particles.clear(), triangles.clear();
  Aabb mesh;  // a particle whose swept box misses every triangle's box touches none
  for (size_t b = 0; b < bodies.size(); ++b) {
    const BodyView& body = bodies[b];
    for (size_t t = 0; t < body.triangles.size(); ++t) {
      Aabb box;
      for (int v : body.triangles[t]) box.add(body.x0[v]), box.add(body.x1[v]);
      triangles.push_back({box, int(b), int(t)});
      mesh.add(box.lo), mesh.add(box.hi);
    }
  }
  for (size_t b = 0; b < bodies.size(); ++b) {
    const BodyView& body = bodies[b];
    if (!body.triangles.empty()) continue;
    for (size_t i = 0; i < body.x0.size(); ++i) {
      const Aabb box = swept_box(body.x0[i], body.x1[i]);
      if (box.overlaps(mesh)) particles.push_back({box, int(b), int(i)});
    }
  }
  LeakReport report;
  if (particles.empty() || triangles.empty()) return report;

  // A uniform grid over the two axes on which the triangles spread most, about one triangle per cell:
  // each triangle is listed in every cell its box covers, and a particle keeps a triangle only in the
  // first cell both boxes cover, so that each overlapping pair is tested once.
  const Vec3 extent = mesh.hi - mesh.lo;
  int thin;
  extent.minCoeff(&thin);
  const int u = (thin + 1) % 3, w = (thin + 2) % 3;
  const double area = std::max(extent[u], 1e-300) * std::max(extent[w], 1e-300);
  const double cell = std::sqrt(area / static_cast<double>(triangles.size()));
  auto cells_along = [&](int axis) {
    return static_cast<int>(std::clamp(std::ceil(extent[axis] / cell), 1.0, 4096.0));
  };
  const int nu = cells_along(u), nw = cells_along(w);
  auto cell_of = [&](double x, int axis, int n) {
    if (!(extent[axis] > 0)) return 0;  // triangles without extent along this axis: one cell across
    return static_cast<int>(std::clamp(std::floor((x - mesh.lo[axis]) / extent[axis] * n), 0.0, n - 1.0));
  };
  auto range_of = [&](const Aabb& box) {
    return Range{cell_of(box.lo[u], u, nu), cell_of(box.hi[u], u, nu), cell_of(box.lo[w], w, nw),
                 cell_of(box.hi[w], w, nw)};
  };
  std::vector<Range>& tri_range = tri_range_;
  std::vector<uint32_t>&start = start_, &listed = listed_, &fill = fill_;
  tri_range.resize(triangles.size());
  start.assign(static_cast<size_t>(nu) * nw + 1, 0);
  for (size_t t = 0; t < triangles.size(); ++t) {
    const Range r = tri_range[t] = range_of(triangles[t].box);
    for (int i = r.u0; i <= r.u1; ++i)
      for (int j = r.w0; j <= r.w1; ++j) ++start[size_t(i) * nw + j + 1];
  }
  for (size_t c = 0; c + 1 < start.size(); ++c) start[c + 1] += start[c];
  listed.resize(start.back());
  fill.assign(start.begin(), start.end() - 1);
  for (size_t t = 0; t < triangles.size(); ++t) {
    const Range& r = tri_range[t];
    for (int i = r.u0; i <= r.u1; ++i)
      for (int j = r.w0; j <= r.w1; ++j) listed[fill[size_t(i) * nw + j]++] = static_cast<uint32_t>(t);
  }

  std::vector<char>& leaked = leaked_;
  std::vector<long>&tested = tested_, &exact = exact_;
  leaked.assign(particles.size(), 0);
  tested.assign(particles.size(), 0), exact.assign(particles.size(), 0);
  parallel::for_each_index(
      particles.size(),
      [&](size_t pi) {
        const Item& p = particles[pi];
        const BodyView& pb = bodies[p.body];
        const Vec3 &p0 = pb.x0[p.index], &p1 = pb.x1[p.index];
        const Range r = range_of(p.box);
        for (int i = r.u0; i <= r.u1 && !leaked[pi]; ++i)
          for (int j = r.w0; j <= r.w1 && !leaked[pi]; ++j) {
            const size_t c = size_t(i) * nw + j;
            for (uint32_t k = start[c]; k < start[c + 1] && !leaked[pi]; ++k) {
              const Item& tri = triangles[listed[k]];
              const Range& tr = tri_range[listed[k]];
              // Met in an earlier cell, or not at all.
              if (std::max(tr.u0, r.u0) != i || std::max(tr.w0, r.w0) != j) continue;
              if (!tri.box.overlaps(p.box)) continue;
              ++tested[pi];
              const BodyView& mb = bodies[tri.body];
              const Tri& v = mb.triangles[tri.index];
              const Vec3 &a0 = mb.x0[v[0]], &b0 = mb.x0[v[1]], &c0 = mb.x0[v[2]];
              const Vec3 &a1 = mb.x1[v[0]], &b1 = mb.x1[v[1]], &c1 = mb.x1[v[2]];
              if (float_filter_clears(p0, a0, b0, c0, p1, a1, b1, c1)) continue;
              ++exact[pi];
              if (exact_point_triangle_touch(p0, a0, b0, c0, p1, a1, b1, c1)) leaked[pi] = 1;
            }
          }
      },
      64);
  for (size_t pi = 0; pi < particles.size(); ++pi) {
    report.pairs_tested += tested[pi];
    report.exact_tests += exact[pi];
    if (!leaked[pi]) continue;
    ++report.leaks;
    report.leaking.push_back({particles[pi].body, particles[pi].index});
  }
  return report;
}

}  // namespace drench
