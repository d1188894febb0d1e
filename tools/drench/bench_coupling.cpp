// drench bench-coupling: the coupling library alone, in-process, on a synthetic scene at the paper's
// sizes (Figure 3: ~15K particles onto a pinned cloth of ~6,300 faces, dt = h = 0.001). Particles are
// ballistic between contacts; the cloth follows a prescribed sagging, breathing motion as its candidate
// positions, while the coupler's impulses act on its nodes. Every window is checked by the independent
// leak verifier.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <omp.h>

#include <random>

#include "commands.hpp"
#include "drench/coupling/coupler.hpp"
#include "drench/coupling/leak_verifier.hpp"
#include "drench/coupling/run_stats.hpp"
#include "drench/io/frames.hpp"
#include "legacy_coupler.hpp"

namespace drench::cli {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

struct Sheet {
  int n;        // cells per side
  double size;  // side length (m)
  double sag;   // mean sag depth at the centre (m)
  std::vector<Tri> triangles;
  std::vector<double> inv_mass;

  bool is_corner(int i) const {
    const int m = n + 1;
    return i == 0 || i == n || i == m * n || i == m * m - 1;
  }
  Vec3 target(int i, double t) const {
    const int ix = i % (n + 1), iz = i / (n + 1);
    const double x = size * (double(ix) / n - 0.5), z = size * (double(iz) / n - 0.5);
    const double s = (1 - 4 * x * x / (size * size)) * (1 - 4 * z * z / (size * size));
    const double depth = sag * (1 + 0.25 * std::sin(2 * M_PI * 4.0 * t));  // breathing at 4 Hz
    return Vec3(x, -depth * s, z);
  }
};

Sheet make_sheet(int faces, double areal_density) {
  Sheet s;
  s.n = std::max(1, static_cast<int>(std::lround(std::sqrt(faces / 2.0))));
  s.size = 0.3;
  s.sag = 0.03;
  const int m = s.n + 1;
  for (int iz = 0; iz < s.n; ++iz)
    for (int ix = 0; ix < s.n; ++ix) {
      const int a = iz * m + ix, b = a + 1, c = a + m, d = c + 1;
      s.triangles.push_back({a, b, d});
      s.triangles.push_back({a, d, c});
    }
  // areal_density 0: a kinematic sheet (inverse mass 0) that follows its prescribed motion exactly.
  const double node_mass = areal_density * s.size * s.size / (m * m);
  s.inv_mass.assign(m * m, areal_density > 0 ? 1.0 / node_mass : 0.0);
  for (int corner : {0, s.n, m * s.n, m * m - 1}) s.inv_mass[corner] = 0;  // pinned corners
  return s;
}

}  // namespace

int bench_coupling(const BenchCouplingOptions& o) {
  const double h = o.thickness, dt = o.dt;
  CouplingParams params;
  params.thickness = h;
  params.ccd = parse_ccd_mode(o.ccd);
  params.slip = parse_slip(o.slip);
  if (!(h > 0) || !(dt > 0) || o.particles < 0 || o.faces < 2 || o.windows < 1)
    throw std::invalid_argument("bench-coupling: sizes must be positive");
  const Vec3 gravity(0, -9.81, 0);

  Sheet sheet = make_sheet(o.faces, o.areal_density);
  const int nodes = (sheet.n + 1) * (sheet.n + 1);
  std::vector<Vec3> cloth_x(nodes), cloth_x1(nodes);
  for (int i = 0; i < nodes; ++i) cloth_x[i] = sheet.target(i, 0);

  // A rain column over the sheet's centre, tall enough that particles arrive during the whole run.
  const double spacing = 0.005, particle_mass = 1000 * spacing * spacing * spacing;
  const double speed = 3.0, run = o.windows * dt;
  const double column = speed * run + 0.5 * 9.81 * run * run;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> across(-0.1, 0.1), along(0.0, 1.0);
  std::vector<Vec3> px(o.particles), pv(o.particles, Vec3(0, -speed, 0)), px1(o.particles);
  for (auto& x : px) x = Vec3(across(rng), 2 * h + 0.002 + column * along(rng), across(rng));
  std::vector<double> pw(o.particles, 1.0 / particle_mass);

  Coupler coupler(params);
  LegacyCoupler legacy(params);
  const char* path = o.legacy ? "legacy" : "new";
  RunStats stats;
  double verify_s = 0;
  LeakVerifier verifier;  // its buffers kept from window to window, as in drench-coupler
  std::vector<Vec3> cloth_v(nodes), deviation(nodes);

  std::unique_ptr<FrameSeries> water_frames, cloth_frames;
  if (!o.out.empty()) {
    const auto dir = std::filesystem::path(o.out) / "frames";
    water_frames = std::make_unique<FrameSeries>(dir, "water");
    cloth_frames = std::make_unique<FrameSeries>(dir, "cloth");
  }
  auto write_frame = [&](int frame, double time) {
    if (!water_frames) return;
    water_frames->write_particles(frame, time, px, pv);
    cloth_frames->write_mesh(frame, time, cloth_x, sheet.triangles);
  };
  write_frame(0, 0.0);

  for (int w = 0; w < o.windows; ++w) {
    const double t = w * dt;
    for (int i = 0; i < o.particles; ++i) px1[i] = px[i] + dt * pv[i] + dt * dt * gravity;
    // The cloth's candidate motion: the prescribed shape plus what is left of the impulses' deviation,
    // spread to the neighbours and relaxed, a stand-in for the stretch forces of a cloth solver.
    for (int i = 0; i < nodes; ++i) deviation[i] = cloth_x[i] - sheet.target(i, t);
    for (int i = 0; i < nodes; ++i) {
      if (!(sheet.inv_mass[i] > 0)) {
        cloth_x1[i] = sheet.is_corner(i) ? cloth_x[i] : sheet.target(i, t + dt);
        continue;
      }
      const int m = sheet.n + 1, ix = i % m, iz = i / m;
      Vec3 sum = Vec3::Zero();
      int count = 0;
      for (int k :
           {ix > 0 ? i - 1 : -1, ix < sheet.n ? i + 1 : -1, iz > 0 ? i - m : -1, iz < sheet.n ? i + m : -1})
        if (k >= 0) sum += deviation[k], ++count;
      cloth_x1[i] = sheet.target(i, t + dt) + 0.8 * (0.5 * deviation[i] + 0.5 * sum / count);
    }
    const BodyView bodies[2] = {{px, px1, pw, {}}, {cloth_x, cloth_x1, sheet.inv_mass, sheet.triangles}};

    const auto t0 = Clock::now();
    const CouplingResult r = o.legacy ? legacy.couple(bodies, dt) : coupler.couple(bodies, dt);
    const double couple_s = since(t0);

    // Apply: untouched points keep their candidate motion.
    for (int i = 0; i < o.particles; ++i) pv[i] = (px1[i] - px[i]) / dt;
    for (const Correction& c : r.corrections[0]) pv[c.index] = c.velocity;
    for (int i = 0; i < nodes; ++i) cloth_v[i] = (cloth_x1[i] - cloth_x[i]) / dt;
    for (const Correction& c : r.corrections[1]) cloth_v[c.index] = c.velocity;
    for (int i = 0; i < o.particles; ++i) px1[i] = px[i] + dt * pv[i];
    for (int i = 0; i < nodes; ++i) cloth_x1[i] = cloth_x[i] + dt * cloth_v[i];

    const auto t1 = Clock::now();
    const BodyView final_bodies[2] = {{px, px1, pw, {}},
                                      {cloth_x, cloth_x1, sheet.inv_mass, sheet.triangles}};
    const long leaks = verifier.verify(final_bodies).leaks;
    verify_s += since(t1);
    stats.add(r, couple_s, leaks);

    px.swap(px1);
    cloth_x.swap(cloth_x1);
    if (o.frame_every > 0 && (w + 1) % o.frame_every == 0) write_frame((w + 1) / o.frame_every, t + dt);

  }

  nlohmann::json j = stats.json(h);
  j["scene"] = "bench-coupling";
  j["windows"] = o.windows;
  j["simulated_time"] = o.windows * dt;
  j["dt"] = dt;
  j["thickness"] = h;
  j["ccd"] = to_string(params.ccd);
  j["slip"] = to_string(params.slip);
  j["particles_max"] = o.particles;
  j["cloth_triangles"] = sheet.triangles.size();
  j["verifier_seconds_total"] = verify_s;
  j["coupler"] = path;
  j["threads"] = omp_get_max_threads();
  const long leaks = stats.leaks();
  const double momentum_error = j["momentum_error"];
  auto pct = [&](double q) { return stats.percentile_ms(q); };
  const long impacts = j["coupling"]["impacts"], zones = j["coupling"]["failsafe_zones"];
  if (!o.out.empty()) {
    std::filesystem::create_directories(o.out);
    std::ofstream(std::filesystem::path(o.out) / "summary.json") << j.dump(2) << "\n";
  }
  if (o.row) {
    // One Markdown table row: the bench script collects these.
    const auto& c = j["coupling"];
    const auto& ph = c["phases_seconds"];
    auto ms = [&](const char* phase) { return 1e3 * ph[phase].get<double>() / o.windows; };
    std::printf(
        "| %s | %d | %d | %zu | %g | %g | %s | %s | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %ld | %.3f | %.1e "
        "| %ld | %ld |\n",
        path, omp_get_max_threads(), o.particles, sheet.triangles.size(), h, dt, to_string(params.ccd), to_string(params.slip),
        c["ms_per_window_median"].get<double>(), c["ms_per_window_p99"].get<double>(), ms("broadphase"),
        ms("repulsion"), ms("ccd"), ms("friction"), ms("failsafe"), leaks,
        j["min_distance_over_thickness"].is_number() ? j["min_distance_over_thickness"].get<double>() : NAN, momentum_error, impacts, zones);
  } else if (o.json) {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << "bench-coupling: " << o.particles << " particles, " << sheet.triangles.size()
              << " cloth triangles, " << o.windows << " windows of dt = " << dt << ", h = " << h << ", ccd "
              << to_string(params.ccd) << ", slip " << to_string(params.slip) << ", " << path << " coupler, "
              << omp_get_max_threads() << " threads\n"
              << "  leaks: " << leaks << "\n"
              << "  coupling ms per window: median " << pct(0.5) << ", p99 " << pct(0.99) << "\n"
              << "  min distance / h: " << j["min_distance_over_thickness"] << "\n"
              << "  momentum error: " << momentum_error << "\n"
              << "  noslip residual: " << j["noslip_residual"] << "\n"
              << "  impacts: " << impacts << ", fail-safe zones: " << zones << "\n";
  }
  return leaks == 0 ? 0 : 1;
}

}  // namespace drench::cli
