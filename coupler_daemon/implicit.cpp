#include "implicit.hpp"

#include <Eigen/QR>
#include <algorithm>
#include <cmath>

namespace drench::daemon {

ImplicitIteration::ImplicitIteration(const scene::SchemeSpec& spec, std::vector<char> repeats)
    : spec_(spec), repeats_(std::move(repeats)) {
  active_ = spec_.implicit && std::any_of(repeats_.begin(), repeats_.end(), [](char c) { return c != 0; });
}

void ImplicitIteration::begin(std::span<const size_t> points) {
  pass_ = 0;
  offset_.assign(repeats_.size() + 1, 0);
  for (size_t b = 0; b < repeats_.size(); ++b) offset_[b + 1] = offset_[b] + (repeats_[b] ? 3 * points[b] : 0);
  in_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(offset_.back()));
  r_prev_.resize(0);
  outs_.clear();
  residuals_of_pass_.clear();
  best_miss_ = INFINITY;
  fallback_ = false;
}

bool ImplicitIteration::next(const CouplingResult& r) {
  ++pass_;
  Eigen::VectorXd out = Eigen::VectorXd::Zero(in_.size());
  for (size_t b = 0; b < repeats_.size(); ++b)
    if (repeats_[b])
      for (const Reaction& x : r.reactions[b]) out.segment<3>(static_cast<Eigen::Index>(offset_[b] + 3 * x.index)) = x.impulse;
  const Eigen::VectorXd res = out - in_;
  const double residual = out.squaredNorm() > 0 ? res.norm() / out.norm() : (res.squaredNorm() > 0 ? 1.0 : 0.0);
  // At the cap, a last pass with the best J_in seen when the last one was worse (the accelerated update
  // can overshoot where contacts switch); that pass ends the window whatever it gives.
  // (Best by |J_out - J_in| itself: J_in = 0 against a cloth that left the water scores 1 relative, as
  // does any J_in the cloth flees from.)
  const double miss = res.norm();
  if (residual > spec_.tolerance && pass_ >= spec_.max_iterations && !fallback_ && best_miss_ < miss) {
    in_ = best_in_;
    fallback_ = true;
    return false;
  }
  if (miss < best_miss_) {
    best_miss_ = miss;
    best_in_ = in_;
  }
  if (residual <= spec_.tolerance || pass_ >= spec_.max_iterations || fallback_) {
    passes_.push_back(pass_);
    residuals_.push_back(residual);
    // |Σ J_out - Σ J_in| / Σ |J_out|: the momentum the two sides disagree on.
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    double abs_out = 0;
    for (Eigen::Index i = 0; i < out.size(); i += 3) {
      sum += res.segment<3>(i);
      abs_out += out.segment<3>(i).norm();
    }
    momentum_.push_back(abs_out > 0 ? sum.norm() / abs_out : 0.0);
    previous_ = in_;
    return true;
  }
  const bool iqn = spec_.acceleration == scene::SchemeSpec::Acceleration::iqn_ils;
  if (iqn) {
    outs_.push_back(out);
    residuals_of_pass_.push_back(res);
  }
  // The first repeat starts from the last window's impulses where it had any (contacts last over many
  // windows). (The explicit pass's impulses, with the masses the cloth published, tried instead, overshoot
  // where many nodes are pushed at once: the cloth leaves the water, 35 of 160 drop windows at the cap.)
  if (pass_ == 1 && previous_.size() == in_.size() && previous_.squaredNorm() > 0) {
    in_ = previous_;
    return false;
  }
  if (iqn)
    iqn_ils(out, res);
  else
    aitken(res);
  return false;
}

void ImplicitIteration::aitken(const Eigen::VectorXd& res) {
  // Aitken's factor node by node (a diagonal secant): each node's impulse answers mostly to its own motion.
  if (r_prev_.size() != res.size()) {
    r_prev_ = Eigen::VectorXd::Zero(res.size());
    omega_ = Eigen::VectorXd::Constant(res.size() / 3, spec_.relaxation);
  } else {
    for (Eigen::Index i = 0; i < omega_.size(); ++i) {
      const Eigen::Vector3d d = res.segment<3>(3 * i) - r_prev_.segment<3>(3 * i);
      if (!(d.squaredNorm() > 0)) continue;
      const double w = -omega_[i] * r_prev_.segment<3>(3 * i).dot(d) / d.squaredNorm();
      omega_[i] = std::isfinite(w) ? std::clamp(w, kMinOmega, 1.0) : spec_.relaxation;
    }
  }
  r_prev_ = res;
  for (Eigen::Index i = 0; i < omega_.size(); ++i) in_.segment<3>(3 * i) += omega_[i] * res.segment<3>(3 * i);
}

void ImplicitIteration::iqn_ils(const Eigen::VectorXd& out, const Eigen::VectorXd& res) {
  // Columns against the newest pass k: V_i = r_k - r_i, W_i = J_out_k - J_out_i; c = argmin |V c + r_k|,
  // J_in = J_out_k + W c (the least-squares model of the inverse Jacobian). Too few passes: relaxation.
  // (Reusing the last window's columns, tried, made it worse: 49 of 160 drop windows at the cap, not 21;
  // the contacts change too much from one window to the next.)
  const int k = static_cast<int>(outs_.size()) - 1;
  if (k < 1) {
    in_ += spec_.relaxation * res;
    return;
  }
  Eigen::MatrixXd v(res.size(), k), w(res.size(), k);
  for (int i = 0; i < k; ++i) {
    v.col(i) = res - residuals_of_pass_[k - 1 - i];
    w.col(i) = out - outs_[k - 1 - i];
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(v);
  qr.setThreshold(1e-10);
  const Eigen::VectorXd c = qr.solve(-res);
  if (!c.allFinite()) {
    in_ += spec_.relaxation * res;
    return;
  }
  in_ = out + w * c;
}

std::vector<Reaction> ImplicitIteration::impulses(size_t body) const {
  std::vector<Reaction> out;
  const size_t n = (offset_[body + 1] - offset_[body]) / 3;
  for (size_t i = 0; i < n; ++i) {
    const Vec3 j = in_.segment<3>(static_cast<Eigen::Index>(offset_[body] + 3 * i));
    if (j != Vec3::Zero()) out.push_back({static_cast<int>(i), j});
  }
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
  j["acceleration"] = spec_.acceleration == scene::SchemeSpec::Acceleration::iqn_ils ? "iqn-ils" : "aitken";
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
