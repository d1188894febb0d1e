#include "implicit.hpp"

#include <algorithm>
#include <cmath>

namespace drench::daemon {

ImplicitIteration::ImplicitIteration(const scene::SchemeSpec& spec, std::vector<char> repeats)
    : spec_(spec), repeats_(std::move(repeats)) {
  active_ = spec_.implicit && std::any_of(repeats_.begin(), repeats_.end(), [](char c) { return c != 0; });
  in_.resize(repeats_.size());
  out_.resize(repeats_.size());
  r_prev_.resize(repeats_.size());
  previous_.resize(repeats_.size());
  omega_.resize(repeats_.size());
}

void ImplicitIteration::begin(std::span<const size_t> points) {
  pass_ = 0;
  for (size_t b = 0; b < repeats_.size(); ++b) {
    if (!repeats_[b]) continue;
    in_[b].assign(points[b], Vec3::Zero());
    out_[b].assign(points[b], Vec3::Zero());
    r_prev_[b].clear();
  }
}

bool ImplicitIteration::next(const CouplingResult& r) {
  ++pass_;
  // Residual J_out - J_in over every repeating body.
  double rr = 0, out2 = 0, abs_out = 0;
  Vec3 sum_out = Vec3::Zero(), sum_in = Vec3::Zero();
  for (size_t b = 0; b < repeats_.size(); ++b) {
    if (!repeats_[b]) continue;
    std::fill(out_[b].begin(), out_[b].end(), Vec3::Zero());
    for (const Reaction& x : r.reactions[b]) out_[b][x.index] = x.impulse;
    for (size_t i = 0; i < out_[b].size(); ++i) {
      rr += (out_[b][i] - in_[b][i]).squaredNorm();
      out2 += out_[b][i].squaredNorm();
      sum_out += out_[b][i];
      sum_in += in_[b][i];
      abs_out += out_[b][i].norm();
    }
  }
  const double residual = out2 > 0 ? std::sqrt(rr / out2) : (rr > 0 ? 1.0 : 0.0);
  if (residual <= spec_.tolerance || pass_ >= spec_.max_iterations) {
    passes_.push_back(pass_);
    residuals_.push_back(residual);
    momentum_.push_back(abs_out > 0 ? (sum_out - sum_in).norm() / abs_out : 0.0);
    for (size_t b = 0; b < repeats_.size(); ++b)
      if (repeats_[b]) previous_[b] = in_[b];
    return true;
  }
  if (pass_ == 1 && warm_start()) return false;
  // Aitken's factor node by node (a diagonal secant): each node's impulse answers mostly to its own
  // motion, and contacts that open or close change one node's map, not all of them.
  for (size_t b = 0; b < repeats_.size(); ++b) {
    if (!repeats_[b]) continue;
    const bool secant = r_prev_[b].size() == out_[b].size();
    if (!secant) {
      r_prev_[b].assign(out_[b].size(), Vec3::Zero());
      omega_[b].assign(out_[b].size(), spec_.relaxation);
    }
    for (size_t i = 0; i < out_[b].size(); ++i) {
      const Vec3 res = out_[b][i] - in_[b][i];
      const Vec3 d = res - r_prev_[b][i];
      if (secant && d.squaredNorm() > 0) {
        const double w = -omega_[b][i] * r_prev_[b][i].dot(d) / d.squaredNorm();
        omega_[b][i] = std::isfinite(w) ? std::clamp(w, kMinOmega, 1.0) : spec_.relaxation;
      }
      r_prev_[b][i] = res;
      in_[b][i] += omega_[b][i] * res;
    }
  }
  return false;
}

bool ImplicitIteration::warm_start() {
  // The first repeat starts from the last window's impulses where it had any (contacts last over many
  // windows); the secant then starts from the initial factor.
  bool warm = false;
  for (size_t b = 0; b < repeats_.size(); ++b)
    if (repeats_[b] && previous_[b].size() == in_[b].size())
      for (const Vec3& x : previous_[b]) warm |= x != Vec3::Zero();
  if (!warm) return false;
  for (size_t b = 0; b < repeats_.size(); ++b)
    if (repeats_[b] && previous_[b].size() == in_[b].size()) in_[b] = previous_[b];
  return true;
}

std::vector<Reaction> ImplicitIteration::impulses(size_t body) const {
  std::vector<Reaction> out;
  for (size_t i = 0; i < in_[body].size(); ++i)
    if (in_[body][i] != Vec3::Zero()) out.push_back({static_cast<int>(i), in_[body][i]});
  return out;
}

double ImplicitIteration::kinematic_work_of_repeating(const CouplingResult& r, std::span<const BodyView> bodies,
                                                      double dt) const {
  double work = 0;
  for (size_t b = 0; b < repeats_.size(); ++b) {
    if (!repeats_[b]) continue;
    for (const Reaction& x : r.reactions[b])
      work -= x.impulse.dot((bodies[b].x1[x.index] - bodies[b].x0[x.index]) / dt);
  }
  return work;
}

nlohmann::json ImplicitIteration::summary() const {
  nlohmann::json j;
  j["scheme"] = active_ ? "implicit" : "explicit";
  if (!active_) return j;
  double mean = 0;
  for (int p : passes_) mean += p;
  j["iterations_mean"] = passes_.empty() ? 0.0 : mean / double(passes_.size());
  j["iterations_max"] = passes_.empty() ? 0 : *std::max_element(passes_.begin(), passes_.end());
  j["windows_not_converged"] = std::count_if(residuals_.begin(), residuals_.end(),
                                             [&](double r) { return r > spec_.tolerance; });
  j["residual_max"] = residuals_.empty() ? 0.0 : *std::max_element(residuals_.begin(), residuals_.end());
  j["momentum_residual_max"] = momentum_.empty() ? 0.0 : *std::max_element(momentum_.begin(), momentum_.end());
  j["tolerance"] = spec_.tolerance;
  j["max_iterations"] = spec_.max_iterations;
  j["iterations"] = passes_;
  j["residuals"] = residuals_;
  return j;
}

}  // namespace drench::daemon
