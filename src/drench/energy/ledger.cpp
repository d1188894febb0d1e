#include "drench/energy/ledger.hpp"

#include <algorithm>
#include <cmath>

namespace drench::energy {

double height(const Vec3& x, const Vec3& g) {
  const double gn = g.norm();
  return gn > 0 ? -g.dot(x) / gn : 0.0;
}

double mechanical(const Vec3& x, const Vec3& v, double m, const Vec3& g) {
  return 0.5 * m * v.squaredNorm() + m * g.norm() * height(x, g);
}

PointEnergy point_energy(std::span<const Vec3> x, std::span<const Vec3> v, std::span<const double> m,
                         const Vec3& g) {
  PointEnergy e;
  const double gn = g.norm();
  for (size_t i = 0; i < x.size(); ++i) {
    const double h = height(x[i], g);
    e.kinetic += 0.5 * m[i] * v[i].squaredNorm();
    e.potential += m[i] * gn * h;
    e.mass += m[i];
    e.height_min = std::min(e.height_min, h);
  }
  return e;
}

double SpeedBound::bound(const Vec3& x) const {
  const double drop = std::max(y_top_ - height(x, g_), 0.0);
  return std::sqrt(v_in_ * v_in_ + 2.0 * g_.norm() * drop);
}

double SpeedBound::ratio(const Vec3& x, const Vec3& v) const {
  const double b = bound(x), s = v.norm();
  if (b > 0) return s / b;
  return s > 0 ? std::numeric_limits<double>::infinity() : 0.0;
}

void SpeedBound::add(std::span<const Vec3> x, std::span<const Vec3> v) {
  if (x.empty()) return;
  scratch_.resize(x.size());
  for (size_t i = 0; i < x.size(); ++i) scratch_[i] = ratio(x[i], v[i]);
  // The 99th percentile: the smallest ratio that at least 99 % of the particles do not exceed.
  const size_t k = static_cast<size_t>(std::ceil(0.99 * static_cast<double>(x.size()))) - 1;
  std::nth_element(scratch_.begin(), scratch_.begin() + static_cast<std::ptrdiff_t>(k), scratch_.end());
  const double p = scratch_[k];
  p99_ = std::isnan(p99_) ? p : std::max(p99_, p);
  max_ = std::max(max_, *std::max_element(scratch_.begin() + static_cast<std::ptrdiff_t>(k), scratch_.end()));
  ++samples_;
}

nlohmann::json SpeedBound::json() const {
  auto figure = [&](double x) {
    return samples_ > 0 && std::isfinite(x) ? nlohmann::json(x) : nlohmann::json();
  };
  return {{"max", figure(max_)},
          {"p99", figure(p99_)},
          {"v_in", v_in_},
          {"y_top", figure(y_top_)},
          {"samples", samples_}};
}

std::vector<std::array<int, 2>> mesh_edges(std::span<const Tri> triangles) {
  std::vector<std::array<int, 2>> e;
  e.reserve(3 * triangles.size());
  for (const Tri& t : triangles)
    for (int k = 0; k < 3; ++k) {
      const int a = t[k], b = t[(k + 1) % 3];
      e.push_back({std::min(a, b), std::max(a, b)});
    }
  std::sort(e.begin(), e.end());
  e.erase(std::unique(e.begin(), e.end()), e.end());
  return e;
}

double stretch_max(std::span<const Vec3> x, std::span<const std::array<int, 2>> edges,
                   std::span<const double> rest) {
  double s = 0;
  for (size_t k = 0; k < edges.size(); ++k)
    s = std::max(s, (x[edges[k][0]] - x[edges[k][1]]).norm() / rest[k]);
  return s;
}

namespace {
std::vector<double> doubles(const nlohmann::json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_array()) return {};
  std::vector<double> v;
  for (const auto& x : j[key]) v.push_back(x.is_number() ? x.get<double>() : 0.0);
  return v;
}
double at(const std::vector<double>& s, size_t k) {
  return k < s.size() ? s[k] : (s.empty() ? 0.0 : s.back());
}
}  // namespace

Series Series::from_json(const nlohmann::json& j) {
  Series s;
  s.kinetic = doubles(j, "kinetic");
  s.potential = doubles(j, "potential");
  s.elastic = doubles(j, "elastic");
  s.work_in = doubles(j, "work_in");
  s.work_out = doubles(j, "work_out");
  s.mass_in = doubles(j, "mass_in");
  if (j.is_object() && j.contains("height_min") && j["height_min"].is_number())
    s.height_min = j["height_min"];
  return s;
}

nlohmann::json Series::to_json() const {
  nlohmann::json j = {{"kinetic", kinetic}, {"potential", potential}, {"elastic", elastic},
                      {"work_in", work_in}, {"work_out", work_out},   {"mass_in", mass_in}};
  j["height_min"] = std::isfinite(height_min) ? nlohmann::json(height_min) : nlohmann::json();
  return j;
}

void Series::add(double k, double p, double e, double in, double out, double m) {
  kinetic.push_back(k), potential.push_back(p), elastic.push_back(e);
  work_in.push_back(in), work_out.push_back(out), mass_in.push_back(m);
}

std::vector<Sample> ledger_samples(std::span<const Series> parts) {
  size_t n = 0;
  bool any = false;
  for (const Series& s : parts) {
    const size_t len = std::max({s.kinetic.size(), s.potential.size(), s.elastic.size(), s.work_in.size()});
    if (len == 0) continue;
    n = any ? std::min(n, len) : len;
    any = true;
  }
  std::vector<Sample> out(n);
  for (size_t k = 0; k < n; ++k) {
    Sample& x = out[k];
    for (const Series& s : parts) {
      x.kinetic += at(s.kinetic, k), x.potential += at(s.potential, k), x.elastic += at(s.elastic, k);
      x.work_in += at(s.work_in, k) - at(s.work_in, 0), x.work_out += at(s.work_out, k) - at(s.work_out, 0);
      x.mass_in += at(s.mass_in, k);
    }
    x.excess = x.total() - out[0].total() - x.work_in + x.work_out;
  }
  return out;
}

nlohmann::json combine_ledger(std::span<const Series> parts, const Vec3& g) {
  return combine_ledger(parts, ledger_samples(parts), g);
}

nlohmann::json combine_ledger(std::span<const Series> parts, std::span<const Sample> samples, const Vec3& g) {
  double y_min = std::numeric_limits<double>::infinity();
  for (const Series& s : parts) y_min = std::min(y_min, s.height_min);
  if (!std::isfinite(y_min)) y_min = 0;
  nlohmann::json out = {{"kinetic", nullptr},       {"potential", nullptr},  {"elastic", nullptr},
                        {"work_in", nullptr},       {"excess_max", nullptr}, {"excess_relative_max", nullptr},
                        {"samples", samples.size()}};
  if (samples.empty()) return out;
  const double total0 = samples[0].total(), gn = g.norm();
  double excess_max = samples.size() > 1 ? -std::numeric_limits<double>::infinity() : 0.0,
         relative_max = -std::numeric_limits<double>::infinity();
  for (size_t k = 1; k < samples.size(); ++k) {
    excess_max = std::max(excess_max, samples[k].excess);
    // What came in up to sample k, measured above the lowest height any mass reached.
    const double came_in = total0 + samples[k].work_in - gn * y_min * samples[k].mass_in;
    if (came_in > 0) relative_max = std::max(relative_max, samples[k].excess / came_in);
  }
  const Sample& last = samples.back();
  out["kinetic"] = last.kinetic;
  out["potential"] = last.potential;
  out["elastic"] = last.elastic;
  out["work_in"] = last.work_in;
  out["excess_max"] = excess_max;
  if (std::isfinite(relative_max)) out["excess_relative_max"] = relative_max;
  return out;
}

}  // namespace drench::energy
