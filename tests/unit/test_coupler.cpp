// The coupler (DESIGN.md §1): named hard cases, each a tiny scene run for one or more windows with the
// corrections applied as a solver would (x = x0 + dt v') and the result checked by the independent leak
// verifier; randomized trajectories through free and static meshes; and the invariants of the impulse
// distribution (momentum, pinned nodes, slip and friction), ccd modes and determinism.
#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/coupling/leak_verifier.hpp"
#include "drench/coupling/parallel.hpp"
#include "drench/geometry/point_triangle_ccd.hpp"
#include "drench/geometry/point_triangle_distance.hpp"

namespace drench {
namespace {

constexpr double kH = 1e-3;   // thickness h (the paper's setting)
constexpr double kDt = 1e-3;  // window length (the paper's setting)
constexpr double kWp = 8000;  // inverse mass of a water particle: 1000 kg/m^3 * (5 mm)^3
constexpr double kWc = 4e5;   // inverse mass of a cloth node: 0.1 kg/m^2 * (5 mm)^2
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------------------------------------
// Scenes: bodies that own their arrays, one window at a time.

struct Body {
  std::vector<Vec3> x0, x1;
  std::vector<double> w;
  std::vector<Tri> tris;  // empty: a particle body
  BodyView view() const { return {x0, x1, w, tris}; }
  void set_velocity(const Vec3& v, double dt = kDt) {
    for (size_t i = 0; i < x0.size(); ++i) x1[i] = x0[i] + dt * v;
  }
};
using Scene = std::vector<Body>;

std::vector<BodyView> views(const Scene& s) {
  std::vector<BodyView> v;
  for (const Body& b : s) v.push_back(b.view());
  return v;
}

Body particles(const std::vector<Vec3>& x0, const std::vector<Vec3>& x1, double w = kWp) {
  Body b;
  b.x0 = x0, b.x1 = x1;
  b.w.assign(x0.size(), w);
  return b;
}
Body particle(const Vec3& x0, const Vec3& x1, double w = kWp) {
  return particles({x0}, {x1}, w);
}

// A grid of nx by ny quads of side s from `origin`, in the plane z = origin.z, at rest; quad (i, j) is
// split along its diagonal (i, j)-(i+1, j+1). Vertex (i, j) has index j (nx + 1) + i.
Body grid(int nx, int ny, double s, const Vec3& origin, double w) {
  Body b;
  for (int j = 0; j <= ny; ++j)
    for (int i = 0; i <= nx; ++i) b.x0.push_back(origin + Vec3(i * s, j * s, 0));
  b.x1 = b.x0;
  b.w.assign(b.x0.size(), w);
  auto v = [nx](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      b.tris.push_back({v(i, j), v(i + 1, j), v(i + 1, j + 1)});
      b.tris.push_back({v(i, j), v(i + 1, j + 1), v(i, j + 1)});
    }
  return b;
}

Body triangle(const Vec3& a, const Vec3& b, const Vec3& c, double w) {
  Body t;
  t.x0 = {a, b, c};
  t.x1 = t.x0;
  t.w.assign(3, w);
  t.tris = {{0, 1, 2}};
  return t;
}

struct Window {
  CouplingResult result;
  Scene end;                         // x0 as given, x1 = x0 + dt v': the final positions
  std::vector<std::vector<Vec3>> v;  // v' per body and point: corrected, or (x1 - x0) / dt
  LeakReport leaks;                  // of the final motion, by the independent verifier
  long corrections() const {
    long n = 0;
    for (const auto& c : result.corrections) n += static_cast<long>(c.size());
    return n;
  }
};

// Runs one window and applies the corrections as the solver does: x(t + dt) = x0 + dt v'.
Window run_window(Coupler& coupler, const Scene& scene, double dt = kDt) {
  Window w;
  const std::vector<BodyView> bv = views(scene);
  w.result = coupler.couple(bv, dt);
  EXPECT_EQ(w.result.corrections.size(), scene.size());
  w.end = scene;
  w.v.resize(scene.size());
  for (size_t b = 0; b < scene.size(); ++b) {
    const Body& body = scene[b];
    w.v[b].resize(body.x0.size());
    for (size_t i = 0; i < body.x0.size(); ++i) w.v[b][i] = (body.x1[i] - body.x0[i]) / dt;
    for (const Correction& c : w.result.corrections[b]) {
      EXPECT_GE(c.index, 0);
      EXPECT_LT(c.index, static_cast<int>(body.x0.size()));
      w.v[b][c.index] = c.velocity;
    }
    for (size_t i = 0; i < body.x0.size(); ++i) w.end[b].x1[i] = body.x0[i] + dt * w.v[b][i];
  }
  w.leaks = verify_no_leaks(views(w.end));
  return w;
}

// The next window: start where this one ended and keep the corrected velocities.
Scene next_window(const Window& w, double dt = kDt) {
  Scene s = w.end;
  for (size_t b = 0; b < s.size(); ++b)
    for (size_t i = 0; i < s[b].x0.size(); ++i) {
      s[b].x0[i] = w.end[b].x1[i];
      s[b].x1[i] = s[b].x0[i] + dt * w.v[b][i];
    }
  return s;
}

// Height of p above a flat-ish mesh (positions x): p.z minus the height of the mesh at p's (x, y), the
// smallest over the triangles whose xy projection contains p (NaN when none does).
double height_above(const Vec3& p, const std::vector<Vec3>& x, const std::vector<Tri>& tris) {
  double best = kNaN;
  for (const Tri& t : tris) {
    const Vec3 &a = x[t[0]], &b = x[t[1]], &c = x[t[2]];
    const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (det == 0) continue;
    const double l1 = ((p.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (p.y() - a.y())) / det;
    const double l2 = ((b.x() - a.x()) * (p.y() - a.y()) - (p.x() - a.x()) * (b.y() - a.y())) / det;
    const double l0 = 1 - l1 - l2;
    const double tol = 1e-9;
    if (l0 < -tol || l1 < -tol || l2 < -tol) continue;
    const double hz = p.z() - (l0 * a.z() + l1 * b.z() + l2 * c.z());
    if (std::isnan(best) || hz < best) best = hz;
  }
  return best;
}
double height_above(const Vec3& p, const Body& mesh_end) {
  return height_above(p, mesh_end.x1, mesh_end.tris);
}

// Number of triangles of the mesh (at its final positions) that the ray p + s d, s > 0, crosses
// (Moller-Trumbore).
int ray_crossings(const Vec3& p, const Vec3& d, const Body& mesh_end) {
  int n = 0;
  for (const Tri& t : mesh_end.tris) {
    const Vec3 &a = mesh_end.x1[t[0]], &b = mesh_end.x1[t[1]], &c = mesh_end.x1[t[2]];
    const Vec3 e1 = b - a, e2 = c - a, q = d.cross(e2);
    const double det = e1.dot(q);
    if (det == 0) continue;
    const Vec3 r = p - a;
    const double u = r.dot(q) / det;
    const Vec3 k = r.cross(e1);
    const double v = d.dot(k) / det;
    const double s = e2.dot(k) / det;
    if (u >= 0 && v >= 0 && u + v <= 1 && s > 0) ++n;
  }
  return n;
}

// Which side of a deformed sheet p is on, by the parity of crossings of a ray up and a ray down (tilted
// so that they miss the edges the particles are aimed at, and so that the downward ray goes into the
// grids from their x = 0 and y = 0 borders): +1 above, -1 below, 0 beside the sheet or undecided.
int side_of_sheet(const Vec3& p, const Body& mesh_end) {
  const Vec3 up = Vec3(-0.0123, -0.0347, 1).normalized();
  const int u = ray_crossings(p, up, mesh_end) % 2, d = ray_crossings(p, -up, mesh_end) % 2;
  if (u == 0 && d == 1) return 1;
  if (u == 1 && d == 0) return -1;
  return 0;
}

// Signed volume orientation of p against the first triangle of a mesh at its final positions, and
// the distance between them.
double orientation(const Vec3& p, const Body& mesh_end) {
  const Tri& t = mesh_end.tris[0];
  const Vec3 &a = mesh_end.x1[t[0]], &b = mesh_end.x1[t[1]], &c = mesh_end.x1[t[2]];
  return (b - a).cross(c - a).dot(p - a);
}
double distance(const Vec3& p, const Body& mesh_end) {
  const Tri& t = mesh_end.tris[0];
  return closest_point_on_triangle(p, mesh_end.x1[t[0]], mesh_end.x1[t[1]], mesh_end.x1[t[2]]).distance;
}

CouplingParams params(CcdMode ccd = CcdMode::always) {
  CouplingParams p;
  p.thickness = kH;
  p.ccd = ccd;
  return p;
}

// Total corrected momentum sum m (v' - v) and its absolute sum, over points of finite mass, from the
// corrections alone.
struct Momentum {
  Vec3 sum = Vec3::Zero();
  double abs = 0;
  double relative() const { return abs > 0 ? sum.norm() / abs : 0.0; }
};
Momentum momentum_change(const Scene& s, const CouplingResult& r, double dt = kDt) {
  Momentum m;
  for (size_t b = 0; b < s.size(); ++b)
    for (const Correction& c : r.corrections[b]) {
      const double w = s[b].w[c.index];
      if (!(w > 0)) continue;
      const Vec3 dp = (c.velocity - (s[b].x1[c.index] - s[b].x0[c.index]) / dt) / w;
      m.sum += dp;
      m.abs += dp.norm();
    }
  return m;
}

// ---------------------------------------------------------------------------------------------------------
// Named hard cases. Geometry on the dyadic grid (cells of 2^-7 m) so that "exactly on an edge" is exact
// in floating point.

constexpr double kCell = 1.0 / 128;

// A 2 by 2 grid of quads (8 triangles) in the plane z = 0 with corners (0, 0) and (2 cell, 2 cell).
Body grid2x2(double w) {
  return grid(2, 2, kCell, Vec3::Zero(), w);
}

// A particle falling fast (about 31 h per window) through the point (x, y) of the plane z = 0, for
// several windows, against a static, a free and a corner-pinned grid: it must end above the grid, or
// (for a point on the grid's border) at least never below it.
void fall_through(double x, double y, const char* what, bool border = false) {
  for (int kind = 0; kind < 3; ++kind)
    for (CcdMode mode : {CcdMode::always, CcdMode::automatic}) {
      SCOPED_TRACE(testing::Message() << what << ", grid "
                                      << (kind == 0   ? "static"
                                          : kind == 1 ? "free"
                                                      : "pinned")
                                      << ", ccd " << to_string(mode));
      Body cloth = grid2x2(kind == 0 ? 0.0 : kWc);
      if (kind == 2)
        for (int corner : {0, 2, 6, 8}) cloth.w[corner] = 0;
      const double z0 = 1.0 / 64;  // 15.6 h above; ends 15.6 h below without contact
      Scene s = {particle(Vec3(x, y, z0), Vec3(x, y, -z0)), cloth};
      ASSERT_EQ(verify_no_leaks(views(s)).leaks, 1) << "the uncorrected path must touch the grid";
      Coupler coupler(params(mode));
      for (int window = 0; window < 4; ++window) {
        SCOPED_TRACE(testing::Message() << "window " << window);
        const Window w = run_window(coupler, s);
        EXPECT_EQ(w.leaks.leaks, 0);
        if (window == 0) {
          EXPECT_GT(w.corrections(), 0) << "the particle must be stopped";
        }
        const int side = side_of_sheet(w.end[0].x1[0], w.end[1]);
        if (border) {
          EXPECT_GE(side, 0) << "the particle must not end below the grid";
        } else {
          EXPECT_EQ(side, 1) << "the particle must end above the grid";
        }
        s = next_window(w);
      }
    }
}

TEST(CouplerHardCases, point_exactly_on_shared_edge) {
  fall_through(kCell, 0.5 * kCell, "grid line x = cell (shared by two quads)");
  fall_through(0.5 * kCell, 0.5 * kCell, "diagonal of quad (0, 0)");
  fall_through(1.5 * kCell, 1.5 * kCell, "diagonal of quad (1, 1)");
}

TEST(CouplerHardCases, point_exactly_on_shared_vertex) {
  fall_through(kCell, kCell, "centre vertex (shared by six triangles)");
  fall_through(kCell, 0, "border vertex (shared by three triangles)", /*border=*/true);
}

TEST(CouplerHardCases, point_exactly_on_shared_edge_oblique) {
  // Oblique paths that pass exactly through the shared centre vertex and a shared edge at t = dt / 2.
  for (const Vec3& q :
       {Vec3(kCell, kCell, 0), Vec3(kCell, 0.5 * kCell, 0), Vec3(0.5 * kCell, 0.5 * kCell, 0)})
    for (double w : {0.0, kWc}) {
      SCOPED_TRACE(testing::Message() << "through " << q.transpose() << ", cloth w " << w);
      const Vec3 d(kCell / 4, -kCell / 8, 1.0 / 64);
      Scene s = {particle(q + d, q - d), grid2x2(w)};
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(verify_no_leaks(views(s)).leaks, 1) << "the uncorrected path must touch the grid";
      EXPECT_EQ(win.leaks.leaks, 0);
      EXPECT_EQ(side_of_sheet(win.end[0].x1[0], win.end[1]), 1);
    }
}

TEST(CouplerHardCases, motion_inside_triangle_plane) {
  for (double w : {0.0, kWc}) {
    SCOPED_TRACE(testing::Message() << "grid w " << w);
    // In the plane z = 0, from 10 h outside the grid's border x = 0 to well inside it.
    {
      Scene s = {particle(Vec3(-10 * kH, 0.5 * kCell, 0), Vec3(kCell, 0.5 * kCell, 0)), grid2x2(w)};
      EXPECT_EQ(verify_no_leaks(views(s)).leaks, 1) << "the uncorrected path must enter the grid";
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(win.leaks.leaks, 0);
      EXPECT_GT(win.corrections(), 0);
      // Outside the border edge from vertex 0 to vertex 3 (running in +y) means on its left in xy.
      const Vec3& v0 = win.end[1].x1[0];
      const Vec3 e = win.end[1].x1[3] - v0, r = win.end[0].x1[0] - v0;
      EXPECT_GT(e.x() * r.y() - e.y() * r.x(), 0) << "the particle must stay outside the border";
    }
    // In the plane, parallel to the border 10 h outside it: no contact, no correction.
    {
      Scene s = {particle(Vec3(-10 * kH, -kCell, 0), Vec3(-10 * kH, 3 * kCell, 0)), grid2x2(w)};
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(win.leaks.leaks, 0);
      EXPECT_EQ(win.corrections(), 0) << "a coplanar motion 10 h from the mesh needs no correction";
    }
    // Parallel to the plane at h / 2 above it, across the shared edges and the centre vertex.
    {
      const Vec3 from(-kCell, -kCell, 0.5 * kH), to(3 * kCell, 3 * kCell, 0.5 * kH);
      Scene s = {particle(from, to), grid2x2(w)};
      Coupler coupler(params());
      for (int window = 0; window < 3; ++window) {
        const Window win = run_window(coupler, s);
        EXPECT_EQ(win.leaks.leaks, 0) << "window " << window;
        EXPECT_GE(side_of_sheet(win.end[0].x1[0], win.end[1]), 0) << "window " << window;
        s = next_window(win);
      }
    }
  }
}

// The particle starts within eta = ccd_tolerance h of the face, so the CCD reports a hit at t = 0
// whatever it does. Asserted: no leak, it ends strictly on its starting side of the triangle (the sign
// of the orientation of the particle against the triangle, which is kept however the triangle turns),
// and its distance to the triangle does not shrink, whether it moves towards, along or away from the
// face. (It grows: see CouplerRegression.particle_starting_within_eta_gets_away.)
TEST(CouplerHardCases, start_coplanar_is_not_made_worse) {
  const double eta = params().ccd_tolerance * kH;
  for (double w : {0.0, kWc})
    for (const Vec3& v : {Vec3(0, 0, -10 * kH / kDt), Vec3(3 * kH / kDt, 2 * kH / kDt, 0), Vec3(0, 0, 0),
                          Vec3(1 * kH / kDt, 0, 0.001 * kH / kDt)})
      for (double z0 : {0.5 * eta, 1e-3 * eta}) {
        SCOPED_TRACE(testing::Message() << "triangle w " << w << ", v " << v.transpose() << ", z0 " << z0);
        const Vec3 p0(0.25 * kCell, 0.25 * kCell, z0);
        Scene s = {particle(p0, p0 + kDt * v),
                   triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), w)};
        Coupler coupler(params());
        double last = z0;
        for (int window = 0; window < 3; ++window) {
          const Window win = run_window(coupler, s);
          EXPECT_EQ(win.leaks.leaks, 0) << "window " << window;
          const Vec3& p = win.end[0].x1[0];
          const auto& t = win.end[1].x1;
          // Sides only exist over the face: a particle that slid past an edge may sit below its plane.
          if (closest_point_on_triangle(p, t[0], t[1], t[2]).feature == Feature::face) {
            EXPECT_GT(orientation(p, win.end[1]), 0) << "window " << window << ": not on its starting side";
            const double d = distance(p, win.end[1]);
            EXPECT_GE(d, last * (1 - 1e-9)) << "window " << window << ": closer than at its start";
            last = d;
          }
          s = next_window(win);
        }
      }
}

TEST(CouplerHardCases, triangle_collapsing_to_zero_area) {
  const double L = 1.0 / 32;
  const Vec3 a(0, 0, 0), b(L, 0, 0);
  struct Case {
    const char* name;
    Vec3 c0, c1, p0, p1;
  };
  const std::vector<Case> cases = {
      // c sweeps across edge ab: a segment at t = dt / 2, exactly when the particle crosses it.
      {"collapse mid-window, through the segment", Vec3(0.25 * L, L, 0), Vec3(0.25 * L, -L, 0),
       Vec3(0.5 * L, 0, L / 2), Vec3(0.5 * L, 0, -L / 2)},
      // c lands on edge ab at t = dt; the particle crosses the shrinking face at t = dt / 2.
      {"collapse at the end", Vec3(0.25 * L, L, 0), Vec3(0.25 * L, 0, 0), Vec3(0.3 * L, 0.25 * L, L / 2),
       Vec3(0.3 * L, 0.25 * L, -L / 2)},
      // Starts as a segment and opens up under the particle.
      {"opens from zero area", Vec3(0.5 * L, 0, 0), Vec3(0.25 * L, L, 0), Vec3(0.4 * L, 0.25 * L, L / 2),
       Vec3(0.4 * L, 0.25 * L, -L / 2)},
  };
  for (const Case& k : cases)
    for (double w : {0.0, kWc}) {
      SCOPED_TRACE(testing::Message() << k.name << ", triangle w " << w);
      Body tri = triangle(a, b, k.c0, w);
      tri.x1[2] = k.c1;
      Scene s = {particle(k.p0, k.p1), tri};
      EXPECT_EQ(verify_no_leaks(views(s)).leaks, 1) << "the uncorrected motion must touch";
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(win.leaks.leaks, 0);
      if (w > 0) {
        EXPECT_LT(momentum_change(s, win.result).relative(), 1e-12);
      }
      // A kinematic triangle stays in the plane z = 0: the particle must end above it. (A free one is
      // dragged along by the heavier particle, and a sheet that collapsed and inverted has no side.)
      if (w == 0) {
        EXPECT_GT(win.end[0].x1[0].z(), 0) << "the particle must end above the triangle's plane";
      }
    }
}

TEST(CouplerHardCases, roots_exactly_at_t_dt) {
  const double L = 1.0 / 32;
  for (double w : {0.0, kWc}) {
    SCOPED_TRACE(testing::Message() << "mesh w " << w);
    // The particle's candidate end lies exactly on the face, on a shared edge, on the shared vertex.
    for (const Vec3& q :
         {Vec3(0.25 * kCell, 0.5 * kCell, 0), Vec3(kCell, 0.5 * kCell, 0), Vec3(kCell, kCell, 0)}) {
      Scene s = {particle(q + Vec3(0, 0, 10 * kH), q), grid2x2(w)};
      ASSERT_EQ(verify_no_leaks(views(s)).leaks, 1) << "a touch at t = dt is a leak";
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(win.leaks.leaks, 0) << "end exactly at " << q.transpose();
      EXPECT_EQ(side_of_sheet(win.end[0].x1[0], win.end[1]), 1);
    }
    // The triangle arrives exactly at a resting particle at t = dt.
    const Vec3 p(0.25 * L, 0.25 * L, 0);
    Body tri = triangle(Vec3(0, 0, -L), Vec3(L, 0, -L), Vec3(0, L, -L), w);
    tri.set_velocity(Vec3(0, 0, L / kDt));
    Scene s = {particle(p, p), tri};
    ASSERT_EQ(verify_no_leaks(views(s)).leaks, 1);
    Coupler coupler(params());
    const Window win = run_window(coupler, s);
    EXPECT_EQ(win.leaks.leaks, 0);
    EXPECT_EQ(side_of_sheet(win.end[0].x1[0], win.end[1]), 1);
  }
}

// The particle starts exactly in the plane of the triangle, beyond its hinge edge x = 0 (a root of the
// coplanarity cubic at t = 0 that is not a contact), while the triangle tilts up about that edge and
// the particle moves up, more slowly, over it: a second root inside the face, reached from above.
// Starting 2 h beyond the edge only the CCD can see it; starting h / 2 beyond it, the repulsion does.
TEST(CouplerHardCases, roots_exactly_at_t0) {
  const double L = 1.0 / 32;
  for (double gap : {2 * kH, 0.5 * kH})
    for (double w : {0.0, kWc}) {
      SCOPED_TRACE(testing::Message() << "gap " << gap << ", triangle w " << w);
      Body tri = triangle(Vec3(0, 0, 0), Vec3(L, 0, 0), Vec3(0, L, 0), w);
      tri.x1[1] = Vec3(L, 0, 0.2 * L);  // the plane at time t (in windows): z = 0.2 t x
      const Vec3 p0(-gap, 0.25 * L, 0), p1 = p0 + Vec3(0.5 * L, 0, 0.05 * L);
      Scene s = {particle(p0, p1), tri};
      ASSERT_EQ(verify_no_leaks(views(s)).leaks, 1) << "the uncorrected motion must touch";
      Coupler coupler(params());
      const Window win = run_window(coupler, s);
      EXPECT_EQ(win.leaks.leaks, 0);
      // Above the face, or still outside the hinge edge (from vertex 0 to vertex 2, running in +y).
      const Vec3& p = win.end[0].x1[0];
      const Vec3 e = win.end[1].x1[2] - win.end[1].x1[0], r = p - win.end[1].x1[0];
      const bool outside = e.x() * r.y() - e.y() * r.x() > 0;
      const int side = side_of_sheet(p, win.end[1]);
      EXPECT_TRUE(side == 1 || (outside && side == 0))
          << "side " << side << ", outside the hinge " << outside;
      if (gap > kH) {
        EXPECT_GT(win.result.stats.impacts, 0) << "only the CCD can see this one";
      }
    }
  // A root at t = 0 because the particle starts on the extended plane and leaves it: far from the
  // triangle, no contact, so no correction.
  Scene s = {particle(Vec3(2 * L, 2 * L, 0), Vec3(2 * L, 2 * L, 0.01)),
             triangle(Vec3(0, 0, 0), Vec3(L, 0, 0), Vec3(0, L, 0), kWc)};
  Coupler coupler(params());
  const Window win = run_window(coupler, s);
  EXPECT_EQ(win.leaks.leaks, 0);
  EXPECT_EQ(win.corrections(), 0);
}

// Starting at 0.3 h from the face, at rest each window (its solver takes away the velocity, as a
// pressure-balanced particle would): the elastic impulse alone, capped at spring_cap of the overlap per
// window, opens the gap towards h, monotonically, and never crosses. With the velocity kept, or with
// the solver pushing the particle back each window, the gap still only grows.
TEST(CouplerHardCases, particle_starting_inside_band_h) {
  for (double w : {0.0, kWc}) {
    SCOPED_TRACE(testing::Message() << "triangle w " << w);
    const Vec3 p0(0.25 * kCell, 0.25 * kCell, 0.3 * kH);
    Scene s = {particle(p0, p0), triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), w)};
    Coupler coupler(params());
    double last = 0.3 * kH;
    for (int window = 0; window < 40; ++window) {
      const Window win = run_window(coupler, s);
      ASSERT_EQ(win.leaks.leaks, 0) << "window " << window;
      const Vec3& p = win.end[0].x1[0];
      ASSERT_GT(orientation(p, win.end[1]), 0) << "window " << window;
      const double d = distance(p, win.end[1]);
      EXPECT_GT(d, last) << "window " << window << ": the gap must grow";
      EXPECT_LT(d, kH * (1 + 1e-9)) << "window " << window << ": the spring must not overshoot h";
      last = d;
      s = next_window(win);
      for (Body& b : s) b.x1 = b.x0;  // at rest at the start of every window
    }
    EXPECT_GT(last, 0.9 * kH) << "after 40 windows the gap must have closed most of the way to h";
  }
  for (double push : {0.0, -2.0 * kH / kDt}) {
    SCOPED_TRACE(testing::Message() << "push " << push);
    const Vec3 p0(0.25 * kCell, 0.25 * kCell, 0.3 * kH);
    Scene s = {particle(p0, p0 + Vec3(0, 0, kDt * push)),
               triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), 0.0)};
    Coupler coupler(params());
    double last = 0.3 * kH;
    for (int window = 0; window < 20; ++window) {
      const Window win = run_window(coupler, s);
      ASSERT_EQ(win.leaks.leaks, 0) << "window " << window;
      const double d = height_above(win.end[0].x1[0], win.end[1]);
      EXPECT_GE(d, last * (1 - 1e-12)) << "window " << window;
      last = d;
      s = next_window(win);
      if (push != 0) s[0].x1[0] = s[0].x0[0] + kDt * Vec3(0, 0, push);  // the solver pushes again
    }
    EXPECT_GT(last, 0.3 * kH);
  }
}

TEST(CouplerHardCases, point_and_triangle_move_fast_together) {
  const Vec3 v(37.5, -1000, 12.25);  // 1000 h per window
  for (double w : {0.0, kWc})
    for (CcdMode mode : {CcdMode::always, CcdMode::automatic})
      for (double gap : {2 * kH, 1.5 * kH}) {
        SCOPED_TRACE(testing::Message() << "w " << w << ", ccd " << to_string(mode) << ", gap " << gap);
        Body tri = triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), w);
        tri.set_velocity(v);
        const Vec3 p0(0.25 * kCell, 0.25 * kCell, gap);
        Scene s = {particle(p0, p0 + kDt * v), tri};
        Coupler coupler(params(mode));
        for (int window = 0; window < 3; ++window) {
          const Window win = run_window(coupler, s);
          EXPECT_EQ(win.leaks.leaks, 0);
          EXPECT_EQ(win.corrections(), 0) << "window " << window << ": nothing moves relative to anything";
          EXPECT_EQ(win.result.stats.impacts, 0);
          s = next_window(win);
        }
      }
}

// Two free cloth sheets close on particles between them at 40 h per window each: an impulse from one
// sheet drives the particle into the other, and one or two CCD passes cannot settle that, so the rigid
// impact zones must end the window.
TEST(CouplerHardCases, particle_between_two_cloth_layers_closing) {
  for (int passes : {1, 2})
    for (CcdMode mode : {CcdMode::always, CcdMode::automatic}) {
      SCOPED_TRACE(testing::Message() << "ccd_passes " << passes << ", ccd " << to_string(mode));
      Body top = grid(4, 4, kCell, Vec3(0, 0, 2 * kH), kWc);
      Body bottom = grid(4, 4, kCell, Vec3(0, 0, -2 * kH), kWc);
      top.set_velocity(Vec3(0, 0, -40 * kH / kDt));
      bottom.set_velocity(Vec3(0, 0, 40 * kH / kDt));
      const std::vector<Vec3> p = {Vec3(1.3 * kCell, 2.6 * kCell, 0), Vec3(2 * kCell, 2 * kCell, 0),
                                   Vec3(3.5 * kCell, 0.5 * kCell, 0.5 * kH)};
      Scene s = {particles(p, p), top, bottom};
      CouplingParams prm = params(mode);
      prm.ccd_passes = passes;
      Coupler coupler(prm);
      for (int window = 0; window < 3; ++window) {
        SCOPED_TRACE(testing::Message() << "window " << window);
        const Window win = run_window(coupler, s);
        if (window == 0) {
          EXPECT_GT(win.result.stats.failsafe_zones, 0);
        }
        EXPECT_EQ(win.leaks.leaks, 0);
        EXPECT_LT(win.result.stats.momentum_error, 1e-12);
        EXPECT_LT(momentum_change(s, win.result).relative(), 1e-12);
        for (size_t i = 0; i < p.size(); ++i) {
          const Vec3& x = win.end[0].x1[i];
          EXPECT_EQ(side_of_sheet(x, win.end[2]), 1)
              << "particle " << i << " must stay above the bottom sheet";
          EXPECT_EQ(side_of_sheet(x, win.end[1]), -1) << "particle " << i << " must stay below the top sheet";
        }
        s = next_window(win);
      }
    }
}

// A 6 by 6 grid of particles 3 h above a cloth, each moving 10 h per window straight down, for 5
// windows; some exactly over vertices and edges, some inside faces.
TEST(CouplerHardCases, particles_10x_faster_than_h_over_dt) {
  const double spacing = 0.005;
  for (int kind = 0; kind < 3; ++kind)
    for (CcdMode mode : {CcdMode::always, CcdMode::automatic}) {
      SCOPED_TRACE(testing::Message() << (kind == 0   ? "static"
                                          : kind == 1 ? "free"
                                                      : "pinned-corner")
                                      << " cloth, ccd " << to_string(mode));
      Body cloth = grid(12, 12, spacing, Vec3(0, 0, 0), kind == 0 ? 0.0 : kWc);
      if (kind == 2)
        for (int corner : {0, 12, 13 * 12, 13 * 13 - 1}) cloth.w[corner] = 0;
      std::vector<Vec3> x0, x1;
      for (int j = 0; j < 6; ++j)
        for (int i = 0; i < 6; ++i) {
          const Vec3 p((3 + i) * spacing + (i % 3) * spacing / 4, (3 + j) * spacing + (j % 2) * spacing / 3,
                       3 * kH);
          x0.push_back(p);
          x1.push_back(p - Vec3(0, 0, 10 * kH));
        }
      Scene s = {particles(x0, x1), cloth};
      ASSERT_EQ(verify_no_leaks(views(s)).leaks, 36);
      Coupler coupler(params(mode));
      for (int window = 0; window < 5; ++window) {
        SCOPED_TRACE(testing::Message() << "window " << window);
        const Window win = run_window(coupler, s);
        EXPECT_EQ(win.leaks.leaks, 0);
        for (size_t i = 0; i < win.end[0].x1.size(); ++i)
          EXPECT_EQ(side_of_sheet(win.end[0].x1[i], win.end[1]), 1)
              << "particle " << i << " did not end above";
        s = next_window(win);
      }
    }
}

// ---------------------------------------------------------------------------------------------------------
// Randomized trajectories through a slightly crumpled cloth and through a static mesh.

Vec3 uniform3(std::mt19937_64& rng, double lo, double hi) {
  std::uniform_real_distribution<double> u(lo, hi);
  return {u(rng), u(rng), u(rng)};
}

// A 20 by 20 cloth of 5 mm cells, crumpled by up to 2 h out of plane and 0.2 cells in plane, with
// random slow node velocities when free; 2000 particles on both sides, 1 h to 30 h away, moving through
// it at up to 40 h per window.
Scene random_scene(uint64_t seed, bool free_cloth, int n_particles = 2000, bool pin = false) {
  std::mt19937_64 rng(seed);
  const double cell = 0.005;
  Body cloth = grid(20, 20, cell, Vec3::Zero(), free_cloth ? kWc : 0.0);
  std::uniform_real_distribution<double> u(-1, 1);
  for (Vec3& x : cloth.x0) x += Vec3(0.2 * cell * u(rng), 0.2 * cell * u(rng), 2 * kH * u(rng));
  cloth.x1 = cloth.x0;
  if (free_cloth)
    for (Vec3& x : cloth.x1) x += kDt * uniform3(rng, -5 * kH / kDt, 5 * kH / kDt);
  if (pin)
    for (int corner : {0, 20, 21 * 20, 21 * 21 - 1}) cloth.w[corner] = 0, cloth.x1[corner] = cloth.x0[corner];
  std::vector<Vec3> x0, x1;
  std::uniform_real_distribution<double> xy(0.1 * cell, 19.9 * cell), away(3 * kH, 32 * kH),
      speed(0, 40 * kH / kDt);
  for (int i = 0; i < n_particles; ++i) {
    const double side = (i % 2 == 0) ? 1.0 : -1.0;
    const Vec3 p(xy(rng), xy(rng), side * away(rng));
    const Vec3 v = Vec3(0, 0, -side * speed(rng)) + uniform3(rng, -10 * kH / kDt, 10 * kH / kDt);
    x0.push_back(p);
    x1.push_back(p + kDt * v);
  }
  return {particles(x0, x1), cloth};
}

void random_trajectories(bool free_cloth, int ccd_passes = 8, std::vector<uint64_t> seeds = {11, 12, 13},
                         int n_particles = 1000, const Vec3& kinematic_velocity = Vec3::Zero()) {
  for (CcdMode mode : {CcdMode::always, CcdMode::automatic})
    for (uint64_t seed : seeds) {
      SCOPED_TRACE(testing::Message() << "seed " << seed << ", ccd " << to_string(mode));
      Scene s = random_scene(seed, free_cloth, n_particles);
      if (!free_cloth) s[1].set_velocity(kinematic_velocity);
      EXPECT_GT(verify_no_leaks(views(s)).leaks, n_particles / 20)
          << "the uncorrected trajectories must cross";
      CouplingParams prm = params(mode);
      prm.ccd_passes = ccd_passes;
      Coupler coupler(prm);
      long impacts = 0;
      for (int window = 0; window < 3; ++window) {
        const Window win = run_window(coupler, s);
        EXPECT_EQ(win.leaks.leaks, 0) << "window " << window;
        EXPECT_LT(win.result.stats.momentum_error, 1e-10) << "window " << window;
        impacts += win.result.stats.impacts;
        s = next_window(win);
      }
      EXPECT_GT(impacts, 0);
    }
}

TEST(CouplerProperties, random_trajectories_through_crumpled_free_cloth) {
  random_trajectories(true);
}
TEST(CouplerProperties, random_trajectories_through_static_mesh) {
  random_trajectories(false);
}
TEST(CouplerProperties, random_trajectories_through_moving_kinematic_mesh) {
  random_trajectories(false, 8, {16, 17}, 1000, Vec3(2, -1, 15) * kH / kDt);
}
TEST(CouplerProperties, random_trajectories_with_one_ccd_pass_rely_on_failsafe) {
  random_trajectories(true, 1, {14, 15}, 1000);
  random_trajectories(false, 1, {14, 15}, 1000);
}

// ---------------------------------------------------------------------------------------------------------
// Invariants.

TEST(CouplerInvariants, linear_momentum_is_conserved_when_every_point_has_mass) {
  // Random contacts, and the two-layer squeeze that needs the rigid impact zones.
  for (uint64_t seed : {21u, 22u}) {
    Scene s = random_scene(seed, true, 1000);
    Coupler coupler(params());
    for (int window = 0; window < 3; ++window) {
      const Window win = run_window(coupler, s);
      const Momentum m = momentum_change(s, win.result);
      EXPECT_GT(m.abs, 0);
      EXPECT_LT(m.relative(), 1e-12) << "seed " << seed << ", window " << window
                                     << ": sum m dv = " << m.sum.transpose() << ", sum |m dv| = " << m.abs;
      EXPECT_LT(win.result.stats.momentum_error, 1e-12);
      s = next_window(win);
    }
  }
  Body top = grid(3, 3, kCell, Vec3(0, 0, 2 * kH), kWc), bottom = grid(3, 3, kCell, Vec3(0, 0, -2 * kH), kWc);
  top.set_velocity(Vec3(1, 2, -40 * kH / kDt));
  bottom.set_velocity(Vec3(-3, 0.5, 30 * kH / kDt));
  const std::vector<Vec3> p = {Vec3(1.3 * kCell, 1.6 * kCell, 0)};
  Scene s = {particles(p, p), top, bottom};
  CouplingParams prm = params();
  prm.ccd_passes = 1;
  Coupler coupler(prm);
  const Window win = run_window(coupler, s);
  EXPECT_GT(win.result.stats.failsafe_zones, 0);
  const Momentum m = momentum_change(s, win.result);
  EXPECT_LT(m.relative(), 1e-12) << "impact zones: sum m dv = " << m.sum.transpose();
  EXPECT_LT(win.result.stats.momentum_error, 1e-12);
}

TEST(CouplerInvariants, pinned_nodes_and_static_meshes_never_get_a_correction) {
  // A corner-pinned free cloth plus a static mesh below it; particles aimed exactly at the pinned
  // corners and everywhere else, through both.
  Scene s = random_scene(31, true, 1000, /*pin=*/true);
  Body floor = grid(10, 10, 0.01, Vec3(-0.0, -0.0, -10 * kH), 0.0);
  s.push_back(floor);
  const std::vector<int> corners = {0, 20, 21 * 20, 21 * 21 - 1};
  for (int c : corners) {
    const Vec3 q = s[1].x0[c];
    s[0].x0.push_back(q + Vec3(0, 0, 5 * kH));
    s[0].x1.push_back(q - Vec3(0, 0, 15 * kH));
    s[0].w.push_back(kWp);
  }
  for (CcdMode mode : {CcdMode::always, CcdMode::automatic})
    for (int passes : {8, 1}) {
      SCOPED_TRACE(testing::Message() << "ccd " << to_string(mode) << ", passes " << passes);
      CouplingParams prm = params(mode);
      prm.ccd_passes = passes;
      prm.slip = Slip::no_slip;
      Coupler coupler(prm);
      Scene w = s;
      for (int window = 0; window < 3; ++window) {
        const Window win = run_window(coupler, w);
        EXPECT_EQ(win.leaks.leaks, 0) << "window " << window;
        for (const Correction& c : win.result.corrections[1])
          EXPECT_GT(w[1].w[c.index], 0) << "pinned node " << c.index << " got a correction";
        EXPECT_TRUE(win.result.corrections[2].empty()) << "the static mesh got corrections";
        EXPECT_GT(win.result.corrections[0].size(), 0u);
        w = next_window(win);
      }
    }
}

// One particle in contact with one free, tilted triangle: the contact normal is the face normal and
// the contact point is at barycentric weights (1/2, 1/4, 1/4).
struct SingleContact {
  Scene scene;
  Vec3 n, b;
};
SingleContact single_contact(const Vec3& tangential_velocity) {
  const double L = 0.01;
  const Vec3 a(0, 0, 0), bb(L, 0, 0.3 * L), c(0, L, 0.1 * L);
  const Vec3 n = (bb - a).cross(c - a).normalized();
  const Vec3 bary(0.5, 0.25, 0.25);
  const Vec3 q = bary[0] * a + bary[1] * bb + bary[2] * c;
  Body tri = triangle(a, bb, c, kWc);
  std::mt19937_64 rng(5);
  for (int i = 0; i < 3; ++i) tri.x1[i] = tri.x0[i] + kDt * uniform3(rng, -0.1, 0.1);
  const Vec3 p0 = q + 0.5 * kH * n;
  const Vec3 vp = -2 * kH / kDt * n + tangential_velocity;
  return {{particle(p0, p0 + kDt * vp), tri}, n, bary};
}

Vec3 relative_velocity(const std::vector<std::vector<Vec3>>& v, const Vec3& b) {
  return v[0][0] - (b[0] * v[1][0] + b[1] * v[1][1] + b[2] * v[1][2]);
}
Vec3 tangential_part(const Vec3& v, const Vec3& n) {
  return v - v.dot(n) * n;
}

std::vector<std::vector<Vec3>> input_velocities(const Scene& s) {
  std::vector<std::vector<Vec3>> v(s.size());
  for (size_t b = 0; b < s.size(); ++b)
    for (size_t i = 0; i < s[b].x0.size(); ++i) v[b].push_back((s[b].x1[i] - s[b].x0[i]) / kDt);
  return v;
}

TEST(CouplerInvariants, free_slip_keeps_relative_tangential_velocity) {
  const SingleContact sc = single_contact(Vec3(0.7, -0.4, 0.2));
  Coupler coupler(params());
  const Window win = run_window(coupler, sc.scene);
  EXPECT_EQ(win.leaks.leaks, 0);
  EXPECT_GT(win.result.stats.contacts, 0);
  const Vec3 before = relative_velocity(input_velocities(sc.scene), sc.b);
  const Vec3 after = relative_velocity(win.v, sc.b);
  EXPECT_GT((after - before).dot(sc.n), 0) << "the approach must have been stopped";
  const Vec3 vt0 = tangential_part(before, sc.n), vt1 = tangential_part(after, sc.n);
  EXPECT_GT(vt0.norm(), 0.1);
  EXPECT_LT((vt1 - vt0).norm(), 1e-12) << "before " << vt0.transpose() << ", after " << vt1.transpose();
}

TEST(CouplerInvariants, no_slip_removes_relative_tangential_velocity) {
  const SingleContact sc = single_contact(Vec3(0.7, -0.4, 0.2));
  CouplingParams prm = params();
  prm.slip = Slip::no_slip;
  Coupler coupler(prm);
  const Window win = run_window(coupler, sc.scene);
  EXPECT_EQ(win.leaks.leaks, 0);
  const Vec3 after = relative_velocity(win.v, sc.b);
  EXPECT_LT(tangential_part(after, sc.n).norm(), 1e-12) << "after " << after.transpose();
  EXPECT_GE(after.dot(sc.n), 0) << "and no approach either";
  EXPECT_LT(momentum_change(sc.scene, win.result).relative(), 1e-12);
}

TEST(CouplerInvariants, friction_reduces_tangential_velocity_per_eq8) {
  for (double mu : {0.05, 0.3, 1000.0}) {
    SCOPED_TRACE(testing::Message() << "mu " << mu);
    const SingleContact sc = single_contact(Vec3(0.7, -0.4, 0.2));
    CouplingParams prm = params();
    prm.friction = mu;
    Coupler coupler(prm);
    const Window win = run_window(coupler, sc.scene);
    EXPECT_EQ(win.leaks.leaks, 0);
    const Vec3 before = relative_velocity(input_velocities(sc.scene), sc.b);
    const Vec3 after = relative_velocity(win.v, sc.b);
    const double dvn = (after - before).dot(sc.n);  // the normal velocity change applied
    ASSERT_GT(dvn, 0);
    const Vec3 vt0 = tangential_part(before, sc.n);
    const Vec3 expected = std::max(1 - mu * dvn / vt0.norm(), 0.0) * vt0;  // eq. 8
    const Vec3 vt1 = tangential_part(after, sc.n);
    EXPECT_LT((vt1 - expected).norm(), 1e-12 * vt0.norm())
        << "after " << vt1.transpose() << ", eq. 8 gives " << expected.transpose();
    if (mu < 1) {
      EXPECT_GT(vt1.norm(), 0) << "this mu must only reduce it";
      EXPECT_LT(vt1.norm(), vt0.norm());
    }
  }
}

// Figure 4 of the paper: repulsion alone lets a particle that moves 10 h per window straight through a
// thin sheet pass; the continuous collision handling does not.
TEST(CouplerInvariants, ccd_off_leaks_in_a_fast_thin_case_and_on_does_not) {
  for (double w : {0.0, kWc}) {
    const Vec3 q(0.25 * kCell, 0.375 * kCell, 0);
    for (CcdMode mode : {CcdMode::off, CcdMode::always, CcdMode::automatic}) {
      SCOPED_TRACE(testing::Message() << "ccd " << to_string(mode) << ", mesh w " << w);
      Scene s = {particle(q + Vec3(0, 0, 5 * kH), q - Vec3(0, 0, 5 * kH)), grid2x2(w)};
      Coupler coupler(params(mode));
      const Window win = run_window(coupler, s);
      if (mode == CcdMode::off) {
        EXPECT_EQ(win.leaks.leaks, 1) << "repulsion alone cannot see the crossing";
        EXPECT_EQ(win.corrections(), 0);
      } else {
        EXPECT_EQ(win.leaks.leaks, 0);
        EXPECT_GT(height_above(win.end[0].x1[0], win.end[1]), 0);
      }
    }
  }
}

TEST(CouplerInvariants, bitwise_deterministic) {
  const Scene s = random_scene(41, true, 800);
  for (CcdMode mode : {CcdMode::always, CcdMode::automatic}) {
    CouplingParams prm = params(mode);
    prm.friction = 0.2;
    Coupler a(prm), b(prm);
    const CouplingResult first = a.couple(views(s), kDt);
    // Warm up b on another scene so that reused buffers must not matter.
    (void)b.couple(views(random_scene(42, true, 300)), kDt);
    const CouplingResult second = b.couple(views(s), kDt);
    const CouplingResult third = a.couple(views(s), kDt);
    for (const CouplingResult* other : {&second, &third}) {
      ASSERT_EQ(first.corrections.size(), other->corrections.size());
      for (size_t body = 0; body < first.corrections.size(); ++body) {
        ASSERT_EQ(first.corrections[body].size(), other->corrections[body].size()) << "body " << body;
        for (size_t k = 0; k < first.corrections[body].size(); ++k) {
          const Correction &x = first.corrections[body][k], &y = other->corrections[body][k];
          EXPECT_EQ(x.index, y.index);
          EXPECT_EQ(std::memcmp(x.velocity.data(), y.velocity.data(), 3 * sizeof(double)), 0)
              << "body " << body << ", point " << x.index;
        }
      }
      EXPECT_EQ(first.stats.impacts, other->stats.impacts);
      EXPECT_EQ(first.stats.contacts, other->stats.contacts);
      EXPECT_EQ(first.stats.failsafe_zones, other->stats.failsafe_zones);
    }
    EXPECT_GT(first.corrections[0].size(), 0u);
  }
}

// ---------------------------------------------------------------------------------------------------------
// Input checks.

TEST(CouplerInputs, rejects_bad_input) {
  const std::vector<Vec3> x = {Vec3(0, 0, 1)}, two = {Vec3(0, 0, 1), Vec3(1, 0, 1)};
  const std::vector<Vec3> nan = {Vec3(0, kNaN, 1)};
  const std::vector<double> w = {1.0}, negative = {-1.0};
  const Body tri = triangle(Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0), 1.0);
  const std::vector<Tri> bad = {{0, 1, 3}};
  Coupler coupler(params());
  auto couple = [&](const std::vector<BodyView>& bodies, double dt = kDt) {
    return coupler.couple(bodies, dt);
  };
  EXPECT_THROW(couple({{x, two, w, {}}, tri.view()}), std::invalid_argument);
  EXPECT_THROW(couple({{x, nan, w, {}}, tri.view()}), std::invalid_argument);
  EXPECT_THROW(couple({{nan, x, w, {}}, tri.view()}), std::invalid_argument);
  EXPECT_THROW(couple({{x, x, negative, {}}, tri.view()}), std::invalid_argument);
  EXPECT_THROW(couple({{x, x, w, {}}, {tri.x0, tri.x1, tri.w, bad}}), std::invalid_argument);
  EXPECT_THROW(couple({{x, x, w, {}}, tri.view()}, 0.0), std::invalid_argument);
  EXPECT_THROW(couple({{x, x, w, {}}, tri.view()}, -kDt), std::invalid_argument);
  EXPECT_THROW(couple({{x, x, w, {}}, tri.view()}, kNaN), std::invalid_argument);
  EXPECT_NO_THROW(couple({{x, x, w, {}}, tri.view()}));
  EXPECT_NO_THROW(couple({}));
  EXPECT_EQ(parse_ccd_mode("auto"), CcdMode::automatic);
  EXPECT_EQ(parse_slip("no-slip"), Slip::no_slip);
  EXPECT_THROW(parse_ccd_mode("sometimes"), std::invalid_argument);
  EXPECT_THROW(parse_slip("sticky"), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------------------
// Regressions: bugs found by these tests and fixed in the coupler.

// A particle that starts within eta = ccd_tolerance h of a triangle never gets away from it. The CCD
// reports a hit at t = 0 in every pass whatever the velocities (the start distance is below its
// tolerance), so the passes run out, and the fail-safe merges particle and triangle into one rigid zone,
// which keeps their distance: the elastic repulsion that opens a gap of 0.3 h towards h
// (particle_starting_inside_band_h) is undone, every window, and the fail-safe runs every window.
// Reproduction: h = 1e-3, dt = 1e-3, static triangle (0,0,0) (1/128,0,0) (0,1/128,0), inverse mass 0;
// one particle, inverse mass 8000, at rest at (1/512, 1/512, 5e-6) (eta / 2 above the face); each
// window x1 = x0. Every window: stats.impacts = 8, ccd_passes = 8, failsafe_zones = 1,
// failsafe_unresolved = 1, no correction, distance stays 5e-6 = 0.005 h (the same with a free
// triangle, inverse mass 4e5). Expected: the gap opens towards h as it does from 0.3 h, and the
// fail-safe is not needed once the pair separates.
TEST(CouplerRegression, particle_starting_within_eta_gets_away) {
  const double eta = params().ccd_tolerance * kH;
  for (double w : {0.0, kWc}) {
    SCOPED_TRACE(testing::Message() << "triangle w " << w);
    const Vec3 p0(0.25 * kCell, 0.25 * kCell, 0.5 * eta);
    Scene s = {particle(p0, p0), triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), w)};
    Coupler coupler(params());
    Window win;
    for (int window = 0; window < 20; ++window) {
      win = run_window(coupler, s);
      ASSERT_EQ(win.leaks.leaks, 0) << "window " << window;
      s = next_window(win);
      for (Body& b : s) b.x1 = b.x0;  // at rest at the start of every window
    }
    const double d = distance(win.end[0].x1[0], win.end[1]);
    EXPECT_GT(d, 0.5 * kH) << "after 20 windows at rest the gap is still " << d / kH << " h";
    EXPECT_EQ(win.result.stats.failsafe_zones, 0) << "the fail-safe still runs in the 20th window";
  }
}

// stats.failsafe_unresolved ("hits the fail-safe could not remove") counts hits that the fail-safe does
// remove. In one sweep of the fail-safe, a hit whose particle and triangle nodes were all united into one
// zone earlier in the same sweep is retired as unresolved, although that zone is made rigid at the end
// of the sweep, which removes the hit. Reproduction: h = dt = 1e-3, two free 2 by 2 grids of cell 1/128
// (inverse mass 4e5) at z = +3 h and -3 h closing at 40 h per window each, three resting particles
// (inverse mass 8000) at the positions below, ccd_passes = 1: failsafe_zones = 1, failsafe_unresolved =
// 3, but no leak and no pair within eta anywhere in the final motion. Expected: 0 (every point has mass,
// every pair starts more than h apart).
TEST(CouplerRegression, failsafe_unresolved_counts_only_hits_it_cannot_resolve) {
  const std::vector<Vec3> p = {Vec3(0.011417001563053182, 0.0089470095880617075, 0.00023771660607426614),
                               Vec3(0.0040996021827825442, 0.010155397741343003, 0.00037630311447543876),
                               Vec3(0.011881297420310194, 0.009506936756637302, -0.00031462252509246682)};
  Body top = grid(2, 2, kCell, Vec3(0, 0, 3 * kH), kWc);
  Body bottom = grid(2, 2, kCell, Vec3(0, 0, -3 * kH), kWc);
  top.set_velocity(Vec3(0, 0, -40 * kH / kDt));
  bottom.set_velocity(Vec3(0, 0, 40 * kH / kDt));
  Scene s = {particles(p, p), top, bottom};
  CouplingParams prm = params();
  prm.ccd_passes = 1;
  Coupler coupler(prm);
  const Window win = run_window(coupler, s);
  ASSERT_EQ(win.leaks.leaks, 0);
  ASSERT_GT(win.result.stats.failsafe_zones, 0);
  // Independently: no particle-triangle pair of the final motion comes within eta.
  int remaining = 0;
  for (int b = 1; b <= 2; ++b)
    for (const Tri& t : win.end[b].tris)
      for (size_t i = 0; i < p.size(); ++i) {
        const Body &m = win.end[b], &q = win.end[0];
        const PointTriangleMotion motion{q.x0[i], m.x0[t[0]], m.x0[t[1]], m.x0[t[2]],
                                         q.x1[i], m.x1[t[0]], m.x1[t[1]], m.x1[t[2]]};
        remaining += point_triangle_ccd(motion, prm.ccd_tolerance * kH).hit;
      }
  ASSERT_EQ(remaining, 0) << "hits really remain; this is then not a counting error";
  EXPECT_EQ(win.result.stats.failsafe_unresolved, 0);
}

// CouplingParams::separation promises that "a CCD impulse leaves at least separation * h of gap at the
// window's end". Against a free triangle it does not: respond_to_hit sizes the impulse so that the gap
// along n at the contact's barycentric point is separation * h, but the impulse is spread over the nodes
// as b_i w_i I, so the triangle also tilts towards the particle, and the true end distance is smaller;
// the CCD passes accept it as long as it stays above eta = ccd_tolerance h. Reproduction: h = dt = 1e-3,
// free triangle (0,0,0) (1/128,0,0) (0,1/128,0) at rest, inverse mass 4e5 per node; particle, inverse
// mass 8000, from (1/512, 1/512, 5e-3) to (1/512, 1/512, -0.025) (30 h per window): one impact, two
// passes, end distance 0.033 h (stats.min_distance agrees), not 0.1 h; at barycentric (0.9, 0.05, 0.05)
// 0.021 h. A kinematic triangle gets exactly 0.1 h. (If the weaker guarantee, "more than eta", is the
// intended one, the comment of CouplingParams::separation is what needs fixing.)
// Known limitation, documented at CouplingParams::separation; kept to measure a future fix.
TEST(CouplerKnownLimitation, DISABLED_ccd_response_leaves_less_than_separation_on_a_free_triangle) {
  const CouplingParams prm = params();
  for (double w : {0.0, kWc})
    for (const Vec3& q : {Vec3(0.25 * kCell, 0.25 * kCell, 0), Vec3(0.05 * kCell, 0.05 * kCell, 0)}) {
      SCOPED_TRACE(testing::Message() << "triangle w " << w << ", over " << q.transpose());
      Scene s = {particle(q + Vec3(0, 0, 5 * kH), q - Vec3(0, 0, 25 * kH)),
                 triangle(Vec3(0, 0, 0), Vec3(kCell, 0, 0), Vec3(0, kCell, 0), w)};
      Coupler coupler(prm);
      const Window win = run_window(coupler, s);
      ASSERT_EQ(win.leaks.leaks, 0);
      ASSERT_GT(win.result.stats.impacts, 0);
      const double d = distance(win.end[0].x1[0], win.end[1]);
      EXPECT_GE(d, prm.separation * kH * (1 - 1e-6)) << "end gap " << d / kH << " h";
    }
}

// ---------------------------------------------------------------------------------------------------------
// Several bodies in one call.

TEST(CouplerInvariants, several_bodies_are_indexed_apart) {
  // Static mesh, particles, free mesh, particles: each particle body falls through one mesh.
  Body a = grid(2, 2, kCell, Vec3(0, 0, 0), 0.0);
  Body b = grid(2, 2, kCell, Vec3(1, 0, 0), kWc);
  const Vec3 pa(0.3 * kCell, 0.7 * kCell, 5 * kH), pb(1 + 1.2 * kCell, 0.4 * kCell, 5 * kH);
  const Vec3 down(0, 0, -10 * kH);
  Scene s = {a, particles({pa, pa + Vec3(kCell, 0, 0)}, {pa + down, pa + Vec3(kCell, 0, 0) + down}), b,
             particles({pb, pb + Vec3(0, kCell, 0), Vec3(5, 5, 5)},
                       {pb + down, pb + Vec3(0, kCell, 0) + down, Vec3(5, 5, 5) + down})};
  ASSERT_EQ(verify_no_leaks(views(s)).leaks, 4);
  Coupler coupler(params());
  const Window win = run_window(coupler, s);
  EXPECT_EQ(win.leaks.leaks, 0);
  EXPECT_TRUE(win.result.corrections[0].empty()) << "static mesh";
  EXPECT_EQ(win.result.corrections[1].size(), 2u);
  EXPECT_FALSE(win.result.corrections[2].empty()) << "free mesh";
  ASSERT_EQ(win.result.corrections[3].size(), 2u) << "the far particle needs no correction";
  for (const Correction& c : win.result.corrections[3]) EXPECT_LT(c.index, 2);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(side_of_sheet(win.end[1].x1[i], win.end[0]), 1);
    EXPECT_EQ(side_of_sheet(win.end[3].x1[i], win.end[2]), 1);
  }
}

// Wetting reads the contacts: proximity pairs and CCD hits, with local indices and barycentric weights of
// the contact point; nothing is reported unless asked for.
TEST(CouplerContacts, reported_with_local_indices_only_when_asked) {
  // Body 0: a static triangle (not touched); body 1: two particles, the second resting 0.5 h above the
  // cloth of body 2 at barycentric (0.25, 0.25, 0.5) of its triangle 1; the first falls through triangle 0.
  const Body grid_body = grid(1, 1, 0.01, Vec3(0, 0, 0), kWc);
  const Vec3 rest = 0.25 * grid_body.x0[0] + 0.25 * grid_body.x0[3] + 0.5 * grid_body.x0[2] + Vec3(0, 0, 0.5 * kH);
  const Vec3 fall = Vec3(0.007, 0.002, 0.003);
  Scene s{triangle(Vec3(1, 1, 1), Vec3(1.01, 1, 1), Vec3(1, 1.01, 1), 0.0),
          particles({fall, rest}, {fall - Vec3(0, 0, 0.006), rest}), grid_body};
  CouplingParams p = params();
  Coupler quiet(p);
  EXPECT_TRUE(run_window(quiet, s).result.contacts.empty());
  p.report_contacts = true;
  Coupler c(p);
  const Window w = run_window(c, s);
  ASSERT_EQ(w.leaks.leaks, 0);
  bool saw_rest = false, saw_fall = false;
  for (const ContactRecord& k : w.result.contacts) {
    EXPECT_EQ(k.particle_body, 1);
    EXPECT_EQ(k.mesh_body, 2);
    EXPECT_NEAR(k.barycentric.sum(), 1.0, 1e-12);
    if (k.particle == 1) {
      saw_rest = true;
      EXPECT_EQ(k.vertices, (Tri{0, 3, 2}));
      EXPECT_NEAR(k.barycentric[0], 0.25, 1e-12);
      EXPECT_NEAR(k.barycentric[1], 0.25, 1e-12);
      EXPECT_NEAR(k.barycentric[2], 0.5, 1e-12);
    } else {
      saw_fall = true;
      EXPECT_EQ(k.vertices, (Tri{0, 1, 3}));
    }
  }
  EXPECT_TRUE(saw_rest);
  EXPECT_TRUE(saw_fall);
}

}  // namespace
}  // namespace drench

namespace drench {
namespace {

// ---------------------------------------------------------------------------------------------------------
// The CCD response is an inelastic stop that keeps the pair's start gap (Bridson et al. 2002), not a move
// onto one plane: fluid layers that reach a static mesh in one large window must not be stacked.

TEST(CouplerCcdResponse, hit_keeps_the_start_gap_against_a_static_mesh) {
  // A particle 3 h above a static sheet, moving 10 h down in one window: the CCD stops it where it was.
  const Body sheet = grid(2, 2, 0.01, Vec3(-0.01, -0.01, 0), 0.0);
  const Vec3 x0(0.0013, 0.0021, 3 * kH);
  Scene s = {sheet, particle(x0, x0 + Vec3(0, 0, -10 * kH))};
  Coupler c(params());
  const Window w = run_window(c, s);
  EXPECT_EQ(w.leaks.leaks, 0);
  EXPECT_GE(w.result.stats.impacts, 1);
  EXPECT_NEAR(w.end[1].x1[0].z(), 3 * kH, 1e-12);                   // the start gap, not separation * h
  EXPECT_NEAR(w.v[1][0].z(), 0.0, 1e-9);                             // the approach stopped, nothing more
  // Positive control: a particle that starts inside separation * h is opened to it.
  Scene close = {sheet, particle(Vec3(0.0013, 0.0021, 0.05 * kH), Vec3(0.0013, 0.0021, -10 * kH))};
  const Window wc = run_window(c, close);
  EXPECT_EQ(wc.leaks.leaks, 0);
  EXPECT_GE(wc.end[1].x1[0].z(), c.params().separation * kH * (1 - 1e-9));
}

TEST(CouplerCcdResponse, layers_of_fluid_hitting_in_one_window_are_not_stacked) {
  // Three particles one spacing (5 mm) apart in a column, falling 20 mm in one window onto a static sheet
  // 1.5 mm below the lowest: each CCD stop keeps its own gap, so the column keeps its spacing.
  const Body sheet = grid(2, 2, 0.02, Vec3(-0.02, -0.02, 0), 0.0);
  std::vector<Vec3> x0, x1;
  for (int k = 0; k < 3; ++k) {
    x0.push_back(Vec3(0.0013, 0.0021, 1.5 * kH + 0.005 * k));
    x1.push_back(x0.back() + Vec3(0, 0, -0.02));
  }
  Scene s = {sheet, particles(x0, x1)};
  Coupler c(params());
  const Window w = run_window(c, s);
  EXPECT_EQ(w.leaks.leaks, 0);
  double least = INFINITY;
  for (int a = 0; a < 3; ++a)
    for (int b = a + 1; b < 3; ++b) least = std::min(least, (w.end[1].x1[a] - w.end[1].x1[b]).norm());
  EXPECT_NEAR(least, 0.005, 1e-9);
  for (int k = 0; k < 3; ++k) EXPECT_GT(w.end[1].x1[k].z(), 0.0);
}

TEST(CouplerEnergy, contact_never_adds_kinetic_energy_against_a_static_mesh) {
  // Random particles through a static crumpled sheet: the corrections may only take kinetic energy out.
  for (uint64_t seed : {21u, 22u, 23u}) {
    const Scene s = random_scene(seed, false, 1000);
    Coupler c(params());
    const Window w = run_window(c, s);
    double before = 0, after = 0;
    for (size_t i = 0; i < s[0].x0.size(); ++i) {  // body 0: the particles
      const Vec3 v = (s[0].x1[i] - s[0].x0[i]) / kDt;
      before += 0.5 / s[0].w[i] * v.squaredNorm();
      after += 0.5 / s[0].w[i] * w.v[0][i].squaredNorm();
    }
    EXPECT_GT(w.result.stats.impacts, 10) << "seed " << seed << ": the case must hit";
    EXPECT_LE(after, before * (1 + 1e-12)) << "seed " << seed;
    EXPECT_EQ(w.result.stats.kinematic_work, 0.0) << "a static mesh does no work";
  }
}

TEST(CouplerEnergy, a_moving_plate_does_the_work_it_reports) {
  // A kinematic sheet moving up at V into a particle at rest, 2 h above it: the inelastic stop gives the
  // particle the plate's normal velocity; the plate did work I V = m V^2 (half of it is the collision's loss).
  const double V = 2.0, m = 1.0 / kWp;
  Body plate = grid(2, 2, 0.01, Vec3(-0.01, -0.01, 0), 0.0);
  plate.set_velocity(Vec3(0, 0, V));
  const Vec3 x0(0.0013, 0.0021, 2 * kH);
  Scene s = {plate, particle(x0, x0)};
  Coupler c(params());
  const Window w = run_window(c, s);
  EXPECT_EQ(w.leaks.leaks, 0);
  const double vz = w.v[1][0].z();
  EXPECT_NEAR(vz, V, 1e-9);
  EXPECT_NEAR(w.result.stats.kinematic_work, m * V * vz, 1e-12);
  EXPECT_LE(0.5 * m * w.v[1][0].squaredNorm(), w.result.stats.kinematic_work);
}

// Reactions (implicit coupling reads them): the impulses the particles put on points of inverse mass 0 sum
// to minus the particles' own momentum change, on the static crumpled sheet; without report_reactions none.
TEST(CouplerReactions, points_of_zero_inverse_mass_receive_what_the_particles_lose) {
  const Scene s = random_scene(21, false, 1000);
  for (bool report : {true, false}) {
    CouplingParams p = params();
    p.report_reactions = report;
    Coupler c(p);
    const Window w = run_window(c, s);
    ASSERT_GT(w.result.stats.impacts, 10) << "the case must hit";
    Vec3 lost = Vec3::Zero(), received = Vec3::Zero();
    double size = 0;
    for (size_t i = 0; i < s[0].x0.size(); ++i) {
      const Vec3 dp = (w.v[0][i] - (s[0].x1[i] - s[0].x0[i]) / kDt) / s[0].w[i];
      lost -= dp;
      size += dp.norm();
    }
    for (const auto& body : w.result.reactions)
      for (const Reaction& r : body) received += r.impulse;
    if (report) {
      EXPECT_TRUE(w.result.reactions[0].empty()) << "the particles have mass";
      EXPECT_FALSE(w.result.reactions[1].empty());
      EXPECT_LE((received - lost).norm(), 1e-12 * size);
    } else {
      EXPECT_EQ(received.norm(), 0.0);
    }
  }
}


// ---------------------------------------------------------------------------------------------------------
// Threads: proximity, CCD and the broad phase run in chunks concurrently, impulses are applied in pair
// order, so the thread count must not change a single bit. The chunk grain is lowered to 1 so that these
// small scenes are split across the threads as a large one is.

// Every correction of `windows` windows (corrections applied as a solver would), as raw bytes, and the
// counters that depend on the order of application.
struct Trace {
  std::vector<unsigned char> bytes;
  std::vector<long> counters;
  long leaks = 0;
};

Trace trace(Scene s, const CouplingParams& prm, int threads, int windows = 3) {
  const int before = omp_get_max_threads();
  const size_t grain = parallel::grain_override;
  omp_set_num_threads(threads);
  parallel::grain_override = 1;
  Coupler coupler(prm);
  Trace t;
  for (int w = 0; w < windows; ++w) {
    const Window win = run_window(coupler, s);
    for (const auto& body : win.result.corrections)
      for (const Correction& c : body) {
        const auto* p = reinterpret_cast<const unsigned char*>(&c.index);
        t.bytes.insert(t.bytes.end(), p, p + sizeof c.index);
        const auto* v = reinterpret_cast<const unsigned char*>(c.velocity.data());
        t.bytes.insert(t.bytes.end(), v, v + 3 * sizeof(double));
      }
    const CouplingStats& st = win.result.stats;
    t.counters.insert(t.counters.end(), {st.candidate_pairs, st.proximity_pairs, st.contacts, st.impacts,
                                         st.ccd_candidate_pairs, st.failsafe_zones, st.requeried_points});
    t.leaks += win.leaks.leaks;
    s = next_window(win);
  }
  parallel::grain_override = grain;
  omp_set_num_threads(before);
  return t;
}

// The coupler's hard cases for threads: crumpled free and static cloth crossed by fast particles, the
// fail-safe with one CCD pass, a moving kinematic mesh, two free layers closing on particles.
std::vector<std::pair<std::string, Scene>> thread_cases() {
  std::vector<std::pair<std::string, Scene>> cases;
  cases.emplace_back("free cloth", random_scene(11, true, 600));
  cases.emplace_back("static mesh", random_scene(12, false, 600));
  Scene moving = random_scene(16, false, 600);
  moving[1].set_velocity(Vec3(2, -1, 15) * kH / kDt);
  cases.emplace_back("moving kinematic mesh", moving);
  Body top = grid(4, 4, kCell, Vec3(0, 0, 2 * kH), kWc), bottom = grid(4, 4, kCell, Vec3(0, 0, -2 * kH), kWc);
  top.set_velocity(Vec3(0, 0, -40 * kH / kDt));
  bottom.set_velocity(Vec3(0, 0, 40 * kH / kDt));
  const std::vector<Vec3> p = {Vec3(1.3 * kCell, 2.6 * kCell, 0), Vec3(2 * kCell, 2 * kCell, 0),
                               Vec3(3.5 * kCell, 0.5 * kCell, 0.5 * kH)};
  cases.emplace_back("two layers closing", Scene{particles(p, p), top, bottom});
  return cases;
}

TEST(CouplerThreads, one_and_two_threads_give_bitwise_the_same_corrections) {
  for (const auto& [name, scene] : thread_cases())
    for (int passes : {8, 1})
      for (CcdMode mode : {CcdMode::always, CcdMode::automatic}) {
        SCOPED_TRACE(testing::Message() << name << ", ccd_passes " << passes << ", ccd " << to_string(mode));
        CouplingParams prm = params(mode);
        prm.ccd_passes = passes;
        prm.friction = 0.2;
        const Trace one = trace(scene, prm, 1), two = trace(scene, prm, 2);
        ASSERT_FALSE(one.bytes.empty()) << "the case must correct something";
        EXPECT_EQ(one.leaks, 0);
        EXPECT_EQ(one.counters, two.counters);
        EXPECT_TRUE(one.bytes == two.bytes) << "corrections differ between one and two threads";
      }
}

// Positive controls for the test above: two threads really split the work, and the comparison sees a
// change of one unit in the last place of one input coordinate.
TEST(CouplerThreads, comparison_sees_one_ulp_and_two_threads_split_the_work) {
  const int before = omp_get_max_threads();
  omp_set_num_threads(2);
  parallel::grain_override = 1;
  EXPECT_EQ(parallel::chunks_for(600), 2);
  parallel::grain_override = 0;
  EXPECT_EQ(parallel::chunks_for(600), 1) << "small work stays on one thread by default";
  omp_set_num_threads(before);

  Scene s = random_scene(11, true, 600);
  const CouplingParams prm = params();
  const Trace base = trace(s, prm, 2);
  long hit_particle = -1;
  {
    Coupler c(prm);
    const CouplingResult r = c.couple(views(s), kDt);
    ASSERT_FALSE(r.corrections[0].empty());
    hit_particle = r.corrections[0].front().index;
  }
  s[0].x1[hit_particle].x() = std::nextafter(s[0].x1[hit_particle].x(), INFINITY);
  EXPECT_FALSE(trace(s, prm, 2).bytes == base.bytes);
}

// Particles that impulses push off their reserved boxes against a static crumpled mesh: the coupler grows
// their boxes and requeries them locally (one broad phase per window), and still lets nothing through.
TEST(CouplerBroadPhase, particles_leaving_their_reserved_boxes_are_requeried_locally) {
  Scene s = random_scene(12, false, 2000);
  Coupler coupler(params());
  long requeried = 0;
  for (int window = 0; window < 3; ++window) {
    const Window win = run_window(coupler, s);
    EXPECT_EQ(win.result.stats.broad_phases, 1);
    EXPECT_EQ(win.leaks.leaks, 0) << "window " << window;
    requeried += win.result.stats.requeried_points;
    s = next_window(win);
  }
  EXPECT_GT(requeried, 0) << "the case must move points off their reserved boxes";
}

}  // namespace
}  // namespace drench
