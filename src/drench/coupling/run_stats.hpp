#pragma once
// Figures of a whole run, accumulated window by window: what summary.json reports about the coupling
// (DESIGN §5). Shared by drench-coupler and drench bench-coupling so both report the same way.
#include <nlohmann/json.hpp>
#include <span>
#include <vector>

#include "drench/coupling/coupler.hpp"

namespace drench {

// End positions of one body after a window: x0 + dt v' where the coupler corrected a point, the
// candidate x1 elsewhere. `out` is #N.
void final_positions(const BodyView& body, std::span<const Correction> corrections, double dt, std::span<Vec3> out);

class RunStats {
 public:
  // One window: its coupling result, wall seconds of Coupler::couple, and the verifier's leak count.
  void add(const CouplingResult& r, double seconds, long leaks);
  long leaks() const { return leaks_; }
  long windows() const { return static_cast<long>(window_ms_.size()); }
  double percentile_ms(double q) const;  // of the per-window coupling time
  // The summary keys the coupling owns: leaks, min_distance_over_thickness, momentum_error,
  // noslip_residual, "coupling": {...}, and "kinematic_work": the cumulative work of moving meshes (J) before
  // the first window and after each (the coupler's part of the energy ledger).
  nlohmann::json json(double thickness) const;

 private:
  std::vector<double> window_ms_;
  std::vector<double> kinematic_work_ = {0.0};
  PhaseSeconds phases_;
  double seconds_ = 0, momentum_error_ = 0, min_distance_ = INFINITY, tangential_before_ = 0, tangential_after_ = 0;
  long leaks_ = 0, candidates_ = 0, ccd_pairs_ = 0, impacts_ = 0, zones_ = 0, unresolved_ = 0, contacts_ = 0;
};

}  // namespace drench
