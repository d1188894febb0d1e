#pragma once
// Implicit coupling windows (scene `coupling.scheme: implicit`): the daemon repeats a window for the
// participants that declared `repeats` (a cloth) until the impulses between them and the rest agree.
// Each pass couples such a body as kinematic (inverse mass 0: the fluid is stopped against the motion the
// body published), reads the impulses the others put on it (J_out = F(J_in), Coupler's reactions) and gives
// the body a new J_in for its next repeat: by IQN-ILS (Degroote et al. 2009: the least-squares inverse
// Jacobian of the residual from the passes so far, `coupling.acceleration: "iqn-ils"`, the default) or by
// Aitken's factor node by node ("aitken"); the first repeat starts from the last window's impulses. The window
// ends when |J_out - J_in| <= tolerance |J_out| or after max_iterations passes; its end state is then the
// last published motion of the body and the fluid corrected against exactly that motion, so the leak
// guarantee holds whether or not the impulses converged; what did not converge is a momentum residual.
#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/scene/scene.hpp"

namespace drench::daemon {

class ImplicitIteration {
 public:
  // repeats[b]: body b takes part in the iteration.
  ImplicitIteration(const scene::SchemeSpec& spec, std::vector<char> repeats);

  bool active() const { return active_; }
  bool repeats(size_t body) const { return repeats_[body] != 0; }

  // Starts a window: J_in = 0 for every repeating body of `points[b]` points.
  void begin(std::span<const size_t> points);
  // After a pass (the repeating bodies kinematic) with result r: reads J_out; returns true when the window
  // is done (converged or the cap reached), else sets J_in for the next repeat.
  bool next(const CouplingResult& r);
  // The impulse records of J_in for body b (the input of its next repeat).
  std::vector<Reaction> impulses(size_t body) const;
  // Work the repeating bodies did on the others in the last pass as kinematic bodies: Coupler's
  // kinematic_work counts it, the energy ledger must not (those bodies book their own energy).
  double kinematic_work_of_repeating(const CouplingResult& r, std::span<const BodyView> bodies, double dt) const;
  int pass() const { return pass_; }  // passes run in the current window

  // Summary: per window its passes and final relative residual, their mean and largest.
  nlohmann::json summary() const;

 private:
  void aitken(const Eigen::VectorXd& res);

  void iqn_ils(const Eigen::VectorXd& out, const Eigen::VectorXd& res);

  scene::SchemeSpec spec_;
  std::vector<char> repeats_;
  bool active_ = false;
  std::vector<size_t> offset_;  // per body: its first value in the flat vectors (3 per point)
  Eigen::VectorXd in_;          // J_in over every repeating body, flat
  Eigen::VectorXd previous_;    // the last window's final J_in
  // Aitken: per node its factor and its last residual; IQN-ILS: this window's J_out and residuals.
  Eigen::VectorXd omega_, r_prev_;
  std::vector<Eigen::VectorXd> outs_, residuals_of_pass_;
  Eigen::VectorXd best_in_;          // the J_in of the smallest residual so far in this window
  double best_miss_ = 0;
  bool fallback_ = false;            // the window's extra pass with best_in_ is under way
  static constexpr double kMinOmega = 1e-3;
  int pass_ = 0;
  std::vector<int> passes_;
  std::vector<double> residuals_, momentum_;
};

}  // namespace drench::daemon
