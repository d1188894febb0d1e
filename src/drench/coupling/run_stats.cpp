#include "drench/coupling/run_stats.hpp"

#include <algorithm>
#include <cmath>

namespace drench {

void final_positions(const BodyView& body, std::span<const Correction> corrections, double dt, std::span<Vec3> out) {
  std::copy(body.x1.begin(), body.x1.end(), out.begin());
  for (const Correction& c : corrections) out[c.index] = body.x0[c.index] + dt * c.velocity;
}

void RunStats::add(const CouplingResult& r, double seconds, long leaks) {
  const CouplingStats& st = r.stats;
  window_ms_.push_back(1e3 * seconds);
  seconds_ += seconds;
  leaks_ += leaks;
  phases_.broadphase += st.seconds.broadphase;
  phases_.repulsion += st.seconds.repulsion;
  phases_.ccd += st.seconds.ccd;
  phases_.friction += st.seconds.friction;
  phases_.failsafe += st.seconds.failsafe;
  candidates_ += st.candidate_pairs;
  ccd_pairs_ += st.ccd_candidate_pairs;
  impacts_ += st.impacts;
  zones_ += st.failsafe_zones;
  unresolved_ += st.failsafe_unresolved;
  contacts_ += st.contacts;
  momentum_error_ = std::max(momentum_error_, st.momentum_error);
  min_distance_ = std::min(min_distance_, st.min_distance);
  tangential_before_ += st.tangential_before;
  tangential_after_ += st.tangential_after;
  kinematic_work_.push_back(kinematic_work_.back() + st.kinematic_work);
}

double RunStats::percentile_ms(double q) const {
  if (window_ms_.empty()) return 0;
  std::vector<double> sorted = window_ms_;
  std::sort(sorted.begin(), sorted.end());
  return sorted[std::min(sorted.size() - 1, size_t(q * double(sorted.size() - 1) + 0.5))];
}

nlohmann::json RunStats::json(double thickness) const {
  return {
      {"leaks", leaks_},
      // A figure with no value (nothing came near a mesh, nothing slid along one) is null, not 0.
      {"min_distance_over_thickness", std::isfinite(min_distance_) ? nlohmann::json(min_distance_ / thickness) : nullptr},
      {"momentum_error", momentum_error_},
      {"noslip_residual", tangential_before_ > 0 ? nlohmann::json(tangential_after_ / tangential_before_) : nullptr},
      {"coupling",
       {{"ms_per_window_median", percentile_ms(0.5)},
        {"ms_per_window_p99", percentile_ms(0.99)},
        {"seconds_total", seconds_},
        {"phases_seconds",
         {{"broadphase", phases_.broadphase},
          {"repulsion", phases_.repulsion},
          {"ccd", phases_.ccd},
          {"friction", phases_.friction},
          {"failsafe", phases_.failsafe}}},
        {"candidate_pairs", candidates_},
        {"contacts", contacts_},
        {"ccd_candidate_pairs", ccd_pairs_},
        {"impacts", impacts_},
        {"failsafe_zones", zones_},
        {"failsafe_unresolved", unresolved_}}},
      {"kinematic_work", kinematic_work_},
  };
}

}  // namespace drench
