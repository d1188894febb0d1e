#pragma once
// What every reference adapter shares: its command line, the scene, frames, its solver summary, and
// turning errors into exit codes. The adapters stay thin mains over the adapter API.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <chrono>
#include <cstring>
#include <drench/participant.hpp>
#include <filesystem>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <vector>

#include "drench/io/frames.hpp"
#include "drench/scene/scene.hpp"

namespace drench::adapter {

struct Context {
  scene::Scene scene;
  const scene::ParticipantSpec* spec = nullptr;
  std::string uri;
  std::filesystem::path out;  // empty: no frames, no summary
  std::unique_ptr<FrameSeries> frames;
  nlohmann::json summary;  // filled by the adapter; written to out/solvers/<name>.json
  // A frame is due after this window (frame 0 is the initial state).
  bool frame_due(uint64_t window) const {
    return frames && (window + 1) % static_cast<uint64_t>(scene.time.frame_every) == 0;
  }
  int frame_of(uint64_t window) const { return static_cast<int>((window + 1) / scene.time.frame_every); }
};

// Parses `drench-<solver> SCENE --participant NAME [--uri URI] [--set k=v ...] [--out DIR]`, loads the
// scene and runs body(ctx). Exit codes: 0 done, 2 bad input (options, scene), 3 a peer failed or the
// session was aborted, 5 internal error. Errors go to stderr prefixed with the participant's name.
int run_adapter(int argc, char** argv, const std::string& solver, const std::function<void(Context&)>& body);

// The solver's half of one window of its point set x (#n) with this window's state buffers s: writes
// x0 = x, runs advance() (the solver's steps to its candidate end; its wall time is added to `seconds`) and
// writes x1 = x. Returns what advance() returned; the caller then calls p.advance() for the corrections.
template <class Advance>
auto publish_window(const State& s, std::span<const Eigen::Vector3d> x, double& seconds, Advance advance) {
  const size_t bytes = x.size() * sizeof(Eigen::Vector3d);
  std::memcpy(s.x0.data(), x.data(), bytes);
  const auto t0 = std::chrono::steady_clock::now();
  auto report = advance();
  seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::memcpy(s.x1.data(), x.data(), bytes);
  return report;
}

// publish_window, then publishes the state and applies the coupler's velocity corrections to x and v in
// place (x = x0 + dt v', v = v' where touched). Returns what advance() returned.
template <class Advance>
auto coupled_window(Participant& p, const State& s, std::span<Eigen::Vector3d> x,
                    std::span<Eigen::Vector3d> v, double& seconds, Advance advance) {
  auto report = publish_window(s, x, seconds, advance);
  p.advance({x.data()->data(), 3 * x.size()}, {v.data()->data(), 3 * v.size()});
  return report;
}

}  // namespace drench::adapter
