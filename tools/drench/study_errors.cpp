// Error measures of `drench study` (study_errors.hpp).
#include "study_errors.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <stdexcept>

#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"

namespace drench::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

Vec3 down(const Vec3& gravity) {
  return gravity.norm() > 0 ? Vec3(gravity.normalized()) : Vec3(0, -1, 0);
}

// (file name, time) of every frame listed in <frames>/<participant>.vtk.series.
std::vector<std::pair<std::string, double>> read_series(const fs::path& frames,
                                                        const std::string& participant) {
  const fs::path file = frames / (participant + ".vtk.series");
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file.string() + ": cannot open the frame series");
  std::vector<std::pair<std::string, double>> out;
  try {
    const json j = json::parse(in);
    for (const auto& e : j.at("files"))
      out.emplace_back(e.at("name").get<std::string>(), e.at("time").get<double>());
  } catch (const json::exception& e) {
    throw std::runtime_error(file.string() + ": malformed series file: " + e.what());
  }
  return out;
}

std::vector<double> lumped_masses(const ObjMesh& m, double areal_density) {
  std::vector<double> out(m.vertices.size(), 0.0);
  for (const Tri& t : m.triangles) {
    const Vec3& a = m.vertices[t[0]];
    const double area = 0.5 * (m.vertices[t[1]] - a).cross(m.vertices[t[2]] - a).norm();
    for (int v : t) out[v] += areal_density * area / 3.0;
  }
  return out;
}

Track::Cloth load_cloth(const fs::path& frames, const scene::ParticipantSpec& p) {
  Track::Cloth c;
  for (const auto& [name, time] : read_series(frames, p.name)) {
    const fs::path obj = frames / (fs::path(name).stem().string() + ".obj");
    ObjMesh m = read_mesh_obj(obj);
    if (c.frames.empty())
      c.masses = lumped_masses(m, p.cloth()->areal_density);
    else if (m.vertices.size() != c.masses.size())
      throw std::runtime_error(obj.string() + ": " + std::to_string(m.vertices.size()) +
                               " vertices, the first frame had " + std::to_string(c.masses.size()));
    c.times.push_back(time);
    c.frames.push_back(std::move(m.vertices));
  }
  return c;
}

Track::Fluid load_fluid(const fs::path& frames, const scene::ParticipantSpec& p, const Vec3& g) {
  Track::Fluid f;
  for (const auto& [name, time] : read_series(frames, p.name)) {
    const ParticleFrame pf = read_particles_vtk(frames / name);
    if (pf.positions.empty()) continue;
    Vec3 sum = Vec3::Zero();
    double front = -std::numeric_limits<double>::infinity();
    for (const Vec3& x : pf.positions) sum += x, front = std::max(front, x.dot(g));
    f.times.push_back(time);
    f.centroid.push_back(sum / static_cast<double>(pf.positions.size()));
    f.front.push_back(front);
  }
  return f;
}

// Where t falls among `times`: frame i and weight w of frame i + 1 (0 when t is frame i's time, to 1e-9).
std::optional<std::pair<std::size_t, double>> locate(const std::vector<double>& times, double t) {
  const double tol = 1e-9 * std::max(1.0, std::abs(t));
  for (std::size_t i = 0; i < times.size(); ++i) {
    if (std::abs(times[i] - t) <= tol) return std::pair{i, 0.0};
    if (i + 1 < times.size() && times[i] < t && t < times[i + 1])
      return std::pair{i, (t - times[i]) / (times[i + 1] - times[i])};
  }
  return std::nullopt;
}

template <class T>
std::optional<T> sample(const std::vector<double>& times, const std::vector<T>& values, double t) {
  const auto at = locate(times, t);
  if (!at) return std::nullopt;
  const auto [i, w] = *at;
  if (w == 0.0) return values[i];
  return T((1 - w) * values[i] + w * values[i + 1]);
}

std::optional<std::vector<Vec3>> sample_cloth(const Track::Cloth& c, double t) {
  const auto at = locate(c.times, t);
  if (!at) return std::nullopt;
  const auto [i, w] = *at;
  if (w == 0.0) return c.frames[i];
  std::vector<Vec3> out(c.frames[i].size());
  for (std::size_t v = 0; v < out.size(); ++v) out[v] = (1 - w) * c.frames[i][v] + w * c.frames[i + 1][v];
  return out;
}

// Σ m (x(t1) - x(t0)) / (t1 - t0): the cloth's momentum between two samples (kg m/s).
Vec3 momentum(const std::vector<double>& m, const std::vector<Vec3>& x0, const std::vector<Vec3>& x1,
              double dt) {
  Vec3 p = Vec3::Zero();
  for (std::size_t v = 0; v < m.size(); ++v) p += m[v] * (x1[v] - x0[v]);
  return p / dt;
}

json relative(double value, const json& scale) {
  if (!scale.is_number() || scale.get<double>() <= 0) return nullptr;
  return value / scale.get<double>();
}

struct Largest {
  std::optional<double> value;
  void add(double x) { value = std::max(value.value_or(x), x); }
  json get() const { return value ? json(*value) : json(nullptr); }
};

struct ClothErrors {
  Largest rms, max, momentum;
  long times = 0;
  double t_max = 0;
};

void compare_cloth(const Track::Cloth& run, const Track::Cloth& ref, ClothErrors& e) {
  for (std::size_t k = 0; k < run.times.size(); ++k) {
    const auto r = sample_cloth(ref, run.times[k]);
    if (!r) continue;
    if (r->size() != run.frames[k].size())
      throw std::runtime_error("the run's cloth and the reference's differ in vertices");
    double sum = 0, largest = 0;
    for (std::size_t v = 0; v < r->size(); ++v) {
      const double d = (run.frames[k][v] - (*r)[v]).norm();
      sum += d * d, largest = std::max(largest, d);
    }
    e.rms.add(std::sqrt(sum / std::max<std::size_t>(1, r->size())));
    e.max.add(largest);
    ++e.times, e.t_max = std::max(e.t_max, run.times[k]);
    if (k == 0 || k + 1 == run.times.size()) continue;
    const auto r0 = sample_cloth(ref, run.times[k - 1]), r1 = sample_cloth(ref, run.times[k + 1]);
    if (!r0 || !r1) continue;
    const double span = run.times[k + 1] - run.times[k - 1];
    const Vec3 p_run = momentum(ref.masses, run.frames[k - 1], run.frames[k + 1], span);
    e.momentum.add((p_run - momentum(ref.masses, *r0, *r1, span)).norm());
  }
}

}  // namespace

Track load_track(const fs::path& dir, const scene::Scene& s) {
  Track t;
  const Vec3 g = down(s.gravity);
  for (const auto& p : s.participants) {
    if (p.solver == "cloth") t.cloths[p.name] = load_cloth(dir / "frames", p);
    if (p.solver == "sph") t.fluids[p.name] = load_fluid(dir / "frames", p, g);
  }
  return t;
}

json reference_scales(const Track& ref, const Vec3& gravity) {
  const Vec3 g = down(gravity);
  Largest sag, p_max;
  for (const auto& [name, c] : ref.cloths) {
    for (std::size_t k = 0; k < c.frames.size(); ++k) {
      for (std::size_t v = 0; v < c.frames[k].size(); ++v)
        sag.add(std::abs((c.frames[k][v] - c.frames[0][v]).dot(g)));
      if (k > 0 && k + 1 < c.frames.size())
        p_max.add(
            momentum(c.masses, c.frames[k - 1], c.frames[k + 1], c.times[k + 1] - c.times[k - 1]).norm());
    }
  }
  return {{"sag", sag.get()}, {"cloth_momentum_max", p_max.get()}};
}

json compare_tracks(const Track& run, const Track& ref, const json& scales) {
  ClothErrors cloth;
  for (const auto& [name, c] : run.cloths)
    if (ref.cloths.count(name)) compare_cloth(c, ref.cloths.at(name), cloth);
  Largest centroid, front;
  long fluid_times = 0;
  double t_max = cloth.t_max;
  for (const auto& [name, f] : run.fluids) {
    if (!ref.fluids.count(name)) continue;
    const Track::Fluid& r = ref.fluids.at(name);
    for (std::size_t k = 0; k < f.times.size(); ++k) {
      const auto c = sample(r.times, r.centroid, f.times[k]);
      const auto fr = sample(r.times, r.front, f.times[k]);
      if (!c || !fr) continue;
      centroid.add((f.centroid[k] - *c).norm());
      front.add(std::abs(f.front[k] - *fr));
      ++fluid_times, t_max = std::max(t_max, f.times[k]);
    }
  }
  json e = {{"cloth_displacement_rms", cloth.rms.get()},
            {"cloth_displacement_max", cloth.max.get()},
            {"cloth_momentum", cloth.momentum.get()},
            {"fluid_centroid", centroid.get()},
            {"fluid_front", front.get()},
            {"times_compared", std::max(cloth.times, fluid_times)},
            {"t_max", t_max}};
  const json sag = scales.value("sag", json()), p_max = scales.value("cloth_momentum_max", json());
  e["cloth_displacement_rms_relative"] = cloth.rms.value ? relative(*cloth.rms.value, sag) : json();
  e["cloth_displacement_max_relative"] = cloth.max.value ? relative(*cloth.max.value, sag) : json();
  e["cloth_momentum_relative"] = cloth.momentum.value ? relative(*cloth.momentum.value, p_max) : json();
  return e;
}

json measure_descriptions() {
  const std::string each = " at the run's frame times (the reference interpolated linearly in time)";
  return {
      {"cloth_displacement_rms",
       {{"compares", "RMS over the cloth vertices of |x_run - x_ref|, the largest" + each}, {"units", "m"}}},
      {"cloth_displacement_max",
       {{"compares", "largest |x_run - x_ref| over the cloth vertices" + each}, {"units", "m"}}},
      {"cloth_displacement_rms_relative",
       {{"compares", "cloth_displacement_rms over the reference's sag"}, {"units", "1"}}},
      {"cloth_displacement_max_relative",
       {{"compares", "cloth_displacement_max over the reference's sag"}, {"units", "1"}}},
      {"cloth_momentum",
       {{"compares",
         "|P_run - P_ref|, P = sum of node mass x velocity (central differences of frames), the largest" +
             each},
        {"units", "kg m/s"}}},
      {"cloth_momentum_relative",
       {{"compares", "cloth_momentum over the reference's largest |P|"}, {"units", "1"}}},
      {"fluid_centroid",
       {{"compares", "|c_run - c_ref|, c = mean particle position, the largest" + each}, {"units", "m"}}},
      {"fluid_front",
       {{"compares",
         "|f_run - f_ref|, f = the most advanced particle along gravity (p . g/|g|), the largest" + each},
        {"units", "m"}}},
      {"times_compared",
       {{"compares", "frame times at which the run and the reference were compared"}, {"units", "1"}}},
      {"t_max", {{"compares", "the last frame time compared"}, {"units", "s"}}},
  };
}

json observed_order(const std::vector<double>& x, const std::vector<json>& errors) {
  json out = json::object();
  if (x.size() < 2 || errors.size() != x.size()) return out;
  for (const auto& [measure, _] : errors.front().items()) {
    if (measure == "times_compared" || measure == "t_max") continue;
    json slopes = json::array();
    for (std::size_t k = 0; k + 1 < x.size(); ++k) {
      const json a = errors[k].value(measure, json()), b = errors[k + 1].value(measure, json());
      const bool ok = a.is_number() && b.is_number() && a.get<double>() > 0 && b.get<double>() > 0 &&
                      std::isfinite(a.get<double>()) && std::isfinite(b.get<double>()) && x[k + 1] != x[k];
      slopes.push_back(ok ? json(std::log(b.get<double>() / a.get<double>()) / std::log(x[k + 1] / x[k]))
                          : json());
    }
    out[measure] = slopes;
  }
  return out;
}

}  // namespace drench::cli
