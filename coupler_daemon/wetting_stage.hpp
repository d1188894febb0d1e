#pragma once
// The daemon's wetting stage (scenes with `wetting`): after each window's coupling it runs one
// wetting::Model per cloth participant on the contacts the coupler reported, and turns the mass changes
// into correction records (particles: their new masses, 0 = removed; cloth nodes: dry + absorbed; drips:
// new particles of the scene's first fluid).
#include <nlohmann/json.hpp>
#include <vector>

#include "drench/coupling/coupler.hpp"
#include "drench/scene/scene.hpp"
#include "drench/transport/protocol.hpp"
#include "drench/wetting/wetting.hpp"

namespace drench::daemon {

class WettingStage {
 public:
  // roles: per body (scene order). Builds the cloths' rest meshes and dry masses from the scene.
  WettingStage(const scene::Scene& s, const std::vector<transport::Role>& roles);

  // Compares each cloth's inverse masses of this window with the masses sent in the last one (a solver
  // that ignores mass records shows up in the summary's cloth_mass_mismatch). A cloth may publish more
  // than the node mass (its stiffness for the window), never less.
  void check_applied(const std::vector<BodyView>& bodies);
  // Absorption and diffusion for one window; appends mass records to wire[body].
  void run(const std::vector<BodyView>& bodies, const CouplingResult& r, double dt,
           std::vector<std::vector<transport::WireCorrection>>& wire);
  nlohmann::json summary() const;

 private:
  struct Cloth {
    int body;
    wetting::Model model;
    std::vector<double> sent;  // node masses sent last (dry masses at first)
  };
  std::vector<transport::Role> roles_;
  std::vector<double> rest_mass_;  // per body: a fluid's particle rest mass (kg)
  std::vector<Cloth> cloths_;
  std::vector<std::vector<double>> mass_;  // per fluid body: this window's particle masses
  std::vector<ContactRecord> mine_;
  std::vector<Vec3> x_end_, v_end_;  // a cloth's final positions and velocities (dripping)
  Vec3 gravity_;
  double thickness_ = 0;
  bool drip_ = false;  // the cloths' final states are only needed for dripping
  long drips_ = 0;
  std::vector<double> ms_;
  double seconds_ = 0, transfer_error_ = 0, mismatch_ = 0;
  long particles_removed_ = 0;
  int substeps_max_ = 0;
};

}  // namespace drench::daemon
