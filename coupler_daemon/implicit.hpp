#pragma once
// Implicit coupling windows (scene `coupling.scheme: implicit`): the daemon repeats a window for the
// participants that declared `repeats` (a cloth) until the impulses between them and the rest agree.
// Each pass couples such a body as kinematic (inverse mass 0: the fluid is stopped against the motion the
// body published), reads the impulses the others put on it (J_out, Coupler's reactions) and gives the body
// J_in for its next repeat, relaxed by Aitken's factor: J_in += ω (J_out - J_in). The window ends when
// |J_out - J_in| <= tolerance |J_out| or after max_iterations passes; its end state is then the last
// published motion of the body and the fluid corrected against exactly that motion, so the leak guarantee
// holds whether or not the impulses converged; what did not converge is a momentum residual, reported.
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/scene/scene.hpp"

namespace drench::daemon {

class ImplicitIteration {
 public:
  // repeats[b]: body b takes part in the iteration. Sizes are fixed at the first window of each body.
  ImplicitIteration(const scene::SchemeSpec& spec, std::vector<char> repeats);

  bool active() const { return active_; }
  bool repeats(size_t body) const { return repeats_[body] != 0; }

  // Starts window k: J_in = 0 for every repeating body of `points[b]` points.
  void begin(std::span<const size_t> points);
  // After a pass with result r: reads J_out; returns true when the window is done (converged or the cap
  // reached), else updates J_in for the next repeat.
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
  bool warm_start();  // J_in = the last window's, where it had any; true if so

  scene::SchemeSpec spec_;
  std::vector<char> repeats_;
  bool active_ = false;
  std::vector<std::vector<Vec3>> in_, out_, r_prev_;
  std::vector<std::vector<Vec3>> previous_;  // the last window's final J_in
  std::vector<std::vector<double>> omega_;   // per node: Aitken's factor
  static constexpr double kMinOmega = 1e-3;
  int pass_ = 0;
  std::vector<int> passes_;
  std::vector<double> residuals_, momentum_;
};

}  // namespace drench::daemon
