#include "daemon.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <fstream>
#include <iostream>
#include <optional>
#include <stop_token>
#include <thread>

#include "drench/coupling/boundary_particles.hpp"
#include "drench/coupling/coupler.hpp"
#include "drench/coupling/leak_verifier.hpp"
#include "drench/coupling/run_stats.hpp"
#include "drench/scene/scene.hpp"
#include "drench/transport/link.hpp"
#include "implicit.hpp"
#include "wetting_stage.hpp"

namespace drench::daemon {
namespace {

namespace tr = transport;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_stop = 0;
extern "C" void on_signal(int) { g_stop = 1; }

// Raises g_stop, as SIGTERM would, once the parent `pid` (drench run) is gone: a launcher killed with
// SIGKILL must not leave its session running (its children's PR_SET_PDEATHSIG is the other half).
class ParentWatch {
 public:
  explicit ParentWatch(int pid) : pid_(pid) {
    if (pid > 0) thread_ = std::jthread([this](std::stop_token stop) { run(stop); });
  }
  // Reparented: the parent exited, whatever killed it (the kernel reparents before it sends PDEATHSIG).
  bool gone() const { return pid_ > 0 && getppid() != pid_; }
  std::string why() const {
    return "drench run (pid " + std::to_string(pid_) + "), which started this session, is gone";
  }

 private:
  void run(const std::stop_token& stop) {
    while (!stop.stop_requested() && !gone()) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (gone()) g_stop = 1;
  }
  int pid_;
  std::jthread thread_;  // last: stopped and joined before pid_ goes
};

double seconds_since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

void write_json_atomically(const std::filesystem::path& file, const nlohmann::json& j) {
  std::error_code ec;
  if (file.has_parent_path()) std::filesystem::create_directories(file.parent_path(), ec);
  const auto tmp = file.string() + ".tmp";
  std::ofstream(tmp) << j.dump(2) << "\n";
  std::filesystem::rename(tmp, file, ec);
}

// The scene's role of a participant (its solver's, or an external participant's `role`): a mesh is kinematic.
tr::Role role_of(const std::string& role) {
  return role == "fluid" ? tr::Role::fluid : role == "cloth" ? tr::Role::cloth : tr::Role::kinematic;
}

// One participant's window, copied out of the transport so that the verifier can run while the
// participants already compute the next window.
struct Snapshot {
  std::vector<Vec3> x0, x_final;
  std::vector<double> w;
};

// Writes the coupler's input of one window (dt; then per body: n, x0, x1, w, #triangles, triangles).
void dump_window(const char* file, const std::vector<BodyView>& bodies, double dt) {
  std::ofstream f(std::string(file) + ".tmp", std::ios::binary);
  auto put = [&](const void* p, size_t bytes) { f.write(static_cast<const char*>(p), static_cast<std::streamsize>(bytes)); };
  const uint64_t nb = bodies.size();
  put(&dt, 8);
  put(&nb, 8);
  for (const BodyView& b : bodies) {
    const uint64_t n = b.x0.size(), t = b.triangles.size();
    put(&n, 8);
    put(b.x0.data(), 24 * n);
    put(b.x1.data(), 24 * n);
    put(b.inv_mass.data(), 8 * n);
    put(&t, 8);
    put(b.triangles.data(), 12 * t);
  }
  f.close();
  std::filesystem::rename(std::string(file) + ".tmp", file);
}

// The one mapping from transport errors to exit codes (daemon.hpp): bad data 2; a peer that refused, died,
// stopped answering or aborted the session 3; our own SIGINT / SIGTERM 4; the operating system 5.
int exit_code(const tr::TransportError& e) {
  switch (e.kind) {
    case tr::TransportError::Kind::bad_input:
      return 2;
    case tr::TransportError::Kind::aborted:
      return g_stop ? 4 : 3;
    case tr::TransportError::Kind::system:
      return 5;
    case tr::TransportError::Kind::refused:
    case tr::TransportError::Kind::peer_died:
    case tr::TransportError::Kind::timeout:
      break;
  }
  return 3;
}

// The window loop's steps, in order: gather every participant's state, couple, keep what the verifier
// needs, scatter the corrections (the participants go on with the next window), verify.
class WindowLoop {
 public:
  WindowLoop(const scene::Scene& s, tr::CouplerLink& link, const std::vector<tr::Member>& members,
             const std::vector<std::string>& names)
      : link_(link),
        members_(members),
        names_(names),
        dt_(s.time.dt),
        n_(members.size()),
        bodies_(n_),
        snap_(n_),
        wire_(n_),
        final_bodies_(n_),
        dump_(std::getenv("DRENCH_DUMP_WINDOW_INPUT")) {
    CouplingParams coupling = s.coupling;
    coupling.report_contacts = s.wetting.has_value();
    coupling.report_reactions = s.scheme.implicit;
    coupler_.emplace(coupling);
    std::vector<tr::Role> roles;
    std::vector<char> repeats;
    for (const tr::Member& m : members) {
      roles.push_back(m.declaration.role);
      repeats.push_back(m.declaration.repeats && m.declaration.role != tr::Role::fluid);
    }
    if (s.wetting) wetting_.emplace(s, roles);
    implicit_.emplace(s.scheme, repeats);
    if (s.method == scene::CouplingMethod::boundary_particles) {
      boundary_.emplace(s.boundary.spacing);
      sampling_ = s.boundary.sampling;
      reactions_.resize(n_);
    }
    zero_w_.resize(n_);
  }

  // Announces window k and reads every participant's state into bodies_. Returns why a state is bad
  // (empty: all good). Time spent in the transport goes to busy_.
  std::string gather(long k) {
    link_.begin_window(tr::WindowInfo{static_cast<uint64_t>(k), k * dt_, dt_});
    busy_ = 0;
    size_t particles = 0;
    for (size_t i = 0; i < n_; ++i) {
      const tr::StateView v = link_.gather(i);
      const auto t = Clock::now();
      if (std::string why = take_state(i, k, v, implicit_->active() && implicit_->repeats(i)); !why.empty())
        return why;
      if (members_[i].declaration.role == tr::Role::fluid) particles += v.inv_mass.size();
      busy_ += seconds_since(t);
    }
    particles_max_ = std::max(particles_max_, particles);
    if (wetting_) wetting_->check_applied(bodies_);
    if (implicit_->active()) {
      std::vector<size_t> points(n_);
      for (size_t i = 0; i < n_; ++i) points[i] = bodies_[i].x0.size();
      implicit_->begin(points);
    }
    return {};
  }

  // Runs the coupling library on the gathered window, repeating it for the participants that repeat
  // (implicit scheme) until their impulses converge; the wall time of every pass goes to `seconds`.
  // Returns why a repeated state is bad (empty: all good).
  std::string couple(long k, double& seconds) {
    seconds = 0;
    couple_once(seconds);
    if (boundary_ && boundary_->size() > tr::kMaxBoundarySamples)
      return "coupling.boundary_spacing: the meshes give " + std::to_string(boundary_->size()) +
             " boundary samples, more than the " + std::to_string(tr::kMaxBoundarySamples) + " a window carries";
    if (!implicit_->active()) return {};
    while (!implicit_->next(result_)) {
      for (size_t i = 0; i < n_; ++i) {
        if (!implicit_->repeats(i)) continue;
        wire_[i].clear();
        for (const Reaction& x : implicit_->impulses(i))
          wire_[i].push_back(tr::WireCorrection{static_cast<uint32_t>(x.index),
                                                static_cast<uint32_t>(tr::CorrectionKind::impulse),
                                                {x.impulse[0], x.impulse[1], x.impulse[2]}});
        const auto t = Clock::now();
        link_.scatter(i, wire_[i], static_cast<uint32_t>(implicit_->pass()));
        const tr::StateView v = link_.gather(i);
        busy_ += seconds_since(t);
        if (std::string why = take_state(i, k, v, /*kinematic=*/true); !why.empty()) return why;
      }
      couple_once(seconds);
    }
    // The window's last pass is its result; the kinematic work of repeating bodies is theirs to book.
    result_.stats.kinematic_work -= implicit_->kinematic_work_of_repeating(result_, bodies_, dt_);
    return {};
  }

  const CouplingResult& result() const { return result_; }

  // Copies what the verifier checks out of the transport's buffers, which the participants reuse as soon
  // as they have their corrections: start positions, inverse masses and the final positions x0 + dt v'.
  void keep_for_verifier() {
    for (size_t i = 0; i < n_; ++i) {
      snap_[i].x0.assign(bodies_[i].x0.begin(), bodies_[i].x0.end());
      snap_[i].w.assign(bodies_[i].inv_mass.begin(), bodies_[i].inv_mass.end());
      snap_[i].x_final.resize(bodies_[i].x0.size());
      final_positions(bodies_[i], result_.corrections[i], dt_, snap_[i].x_final);
      final_bodies_[i] = BodyView{snap_[i].x0, snap_[i].x_final, snap_[i].w, bodies_[i].triangles};
    }
  }

  // Sends every participant its corrections (velocity records, then wetting's mass and drip records).
  // Returns the window's transport time (gather and scatter), in microseconds.
  double scatter() {
    for (size_t i = 0; i < n_; ++i) {
      wire_[i].resize(result_.corrections[i].size());
      for (size_t c = 0; c < result_.corrections[i].size(); ++c) {
        const Correction& x = result_.corrections[i][c];
        wire_[i][c] = tr::WireCorrection{static_cast<uint32_t>(x.index),
                                         static_cast<uint32_t>(tr::CorrectionKind::velocity),
                                         {x.velocity[0], x.velocity[1], x.velocity[2]}};
      }
    }
    if (wetting_) wetting_->run(bodies_, result_, dt_, wire_);  // appends the mass records
    if (boundary_ && sampling_) boundary_->samples_at_end(bodies_, result_, dt_, samples_);
    sent_samples_ = samples_.size() / tr::kBoundaryValues;
    const auto t = Clock::now();
    for (size_t i = 0; i < n_; ++i) {
      const bool fluid = members_[i].declaration.role == tr::Role::fluid;
      link_.scatter(i, wire_[i], 0, fluid ? std::span<const double>(samples_) : std::span<const double>{});
    }
    busy_ += seconds_since(t);
    return 1e6 * busy_;
  }

  // Leaks of the window kept by keep_for_verifier, by the independent verifier.
  long verify() { return verifier_.verify(final_bodies_).leaks; }

  size_t particles_max() const { return particles_max_; }
  const std::optional<WettingStage>& wetting() const { return wetting_; }
  const ImplicitIteration& implicit() const { return *implicit_; }
  nlohmann::json boundary_summary() const { return boundary_ ? boundary_->summary() : nlohmann::json(nullptr); }

 private:
  // Checks member i's state of window k and points bodies_[i] at it; kinematic: coupled with inverse mass 0
  // (a repeating body). Returns why the state is bad (empty: good).
  std::string take_state(size_t i, long k, const tr::StateView& v, bool kinematic) {
    if (std::string why = tr::check_state(names_[i], members_[i].declaration, v, static_cast<uint64_t>(k));
        !why.empty())
      return why;
    if (std::string why = take_reactions(i, v.reactions); !why.empty()) return why;
    const size_t points = v.inv_mass.size();
    bodies_[i].x0 = {reinterpret_cast<const Vec3*>(v.x0.data()), points};
    bodies_[i].x1 = {reinterpret_cast<const Vec3*>(v.x1.data()), points};
    bodies_[i].inv_mass = v.inv_mass;
    if (kinematic) {
      zero_w_[i].assign(points, 0.0);
      bodies_[i].inv_mass = zero_w_[i];
    }
    const auto& tris = members_[i].declaration.triangles;
    static_assert(sizeof(Tri) == sizeof(tris[0]));
    bodies_[i].triangles = {reinterpret_cast<const Tri*>(tris.data()), tris.size()};
    return {};
  }

  // The boundary-particle baseline: a fluid answers the samples it was sent with one impulse each.
  std::string take_reactions(size_t i, std::span<const double> r) {
    if (!boundary_ || members_[i].declaration.role != tr::Role::fluid) return {};
    if (r.size() != 3 * sent_samples_)
      return "participant '" + names_[i] + "': field 'reactions' has " + std::to_string(r.size() / 3) +
             " samples, the coupler sent " + std::to_string(sent_samples_) +
             " (coupling.method 'boundary_particles' needs a fluid that reports them)";
    reactions_[i] = r;
    return {};
  }

  void couple_once(double& seconds) {
    if (dump_) dump_window(dump_, bodies_, dt_);
    const auto t = Clock::now();
    result_ = boundary_ ? boundary_->couple(bodies_, reactions_, dt_) : coupler_->couple(bodies_, dt_);
    seconds += seconds_since(t);
  }

  tr::CouplerLink& link_;
  const std::vector<tr::Member>& members_;
  const std::vector<std::string>& names_;
  double dt_;
  size_t n_;
  std::optional<Coupler> coupler_;
  std::optional<WettingStage> wetting_;
  std::optional<ImplicitIteration> implicit_;
  std::optional<BoundaryParticleCoupling> boundary_;  // coupling.method boundary_particles
  bool sampling_ = true;
  std::vector<std::span<const double>> reactions_;  // per body: a fluid's reactions of this window
  std::vector<double> samples_;                     // the samples sent with the last corrections
  size_t sent_samples_ = 0;
  std::vector<std::vector<double>> zero_w_;  // inverse masses 0 for the bodies that repeat
  std::vector<BodyView> bodies_;
  std::vector<Snapshot> snap_;
  std::vector<std::vector<tr::WireCorrection>> wire_;
  std::vector<BodyView> final_bodies_;
  LeakVerifier verifier_;  // its buffers kept from window to window
  CouplingResult result_;
  // For debugging the coupling library: every window's input, overwritten window by window.
  const char* dump_;
  double busy_ = 0;
  size_t particles_max_ = 0;
};

// Waits for the scene's participants; returns why one may not take part (a wrong role), empty if none.
std::string join(const scene::Scene& s, tr::CouplerLink& link, const std::vector<std::string>& names,
                 long windows, std::vector<tr::Member>& members, size_t& cloth_triangles) {
  members = link.accept(names, tr::Welcome{static_cast<uint64_t>(windows), 0.0, s.time.dt});
  for (size_t i = 0; i < members.size(); ++i) {
    const tr::Role want = role_of(s.participants[i].role);
    if (members[i].declaration.role != want)
      return "participant '" + names[i] + "': field 'role' is " + tr::to_string(members[i].declaration.role) +
             ", the scene's role '" + s.participants[i].role + "' (solver '" + s.participants[i].solver +
             "') needs " + tr::to_string(want);
    if (want == tr::Role::cloth) cloth_triangles += members[i].declaration.triangles.size();
  }
  return {};
}

// The deadlines: the command line's where given, else the scene's runtime block.
tr::Deadlines deadlines(const Options& o, const scene::Scene& s) {
  tr::Deadlines d;
  d.join = std::chrono::milliseconds(o.join_timeout_ms ? o.join_timeout_ms : s.runtime.join_timeout_ms);
  d.window =
      std::chrono::milliseconds(o.window_timeout_ms ? o.window_timeout_ms : s.runtime.window_timeout_ms);
  d.heartbeat = std::chrono::milliseconds(o.heartbeat_ms ? o.heartbeat_ms : s.runtime.heartbeat_ms);
  d.cancel = &g_stop;
  return d;
}

// The summary keys of how the run went: windows, transport time, verification, exit code and error.
void add_run_figures(const Options& o, const RunStats& stats, std::vector<double> transport_us, double verify_seconds,
                     int code, const std::string& failure, nlohmann::json& j) {
  std::sort(transport_us.begin(), transport_us.end());
  j["windows"] = stats.windows();
  j["transport_us_per_window_median"] = transport_us.empty() ? 0.0 : transport_us[transport_us.size() / 2];
  j["verified"] = o.verify;
  j["verifier_seconds_total"] = verify_seconds;
  j["exit_code"] = code;
  if (!failure.empty()) j["error"] = failure;
}

}  // namespace

int run(const Options& o) {
  const auto started = Clock::now();
  scene::Scene s;
  try {
    s = scene::load_scene(o.scene, o.overrides);
  } catch (const scene::SceneError& e) {
    std::cerr << "drench-coupler: " << e.what() << "\n";
    return 2;
  }
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  // A coupler stopped when drench run dies gets SIGHUP + SIGCONT from the kernel (its process group is
  // orphaned): it ends the session and removes the segments instead of dying of SIGHUP and leaving them.
  std::signal(SIGHUP, on_signal);
  const ParentWatch parent(o.parent_pid);

  const tr::Deadlines d = deadlines(o, s);
  std::vector<std::string> names;
  for (const auto& p : s.participants) names.push_back(p.name);
  const long windows = s.time.windows();
  const double dt = s.time.dt;

  std::unique_ptr<tr::CouplerLink> link;
  std::vector<tr::Member> members;
  std::optional<WindowLoop> loop;
  RunStats stats;
  std::vector<double> transport_us;
  double verify_seconds = 0;
  size_t cloth_triangles = 0;
  std::string failure;
  int code = 0;
  const std::string transport_name = o.uri.rfind("dds://", 0) == 0 ? "dds" : "shm";
  try {
    link = tr::make_coupler_link(o.uri, d);
    if (!o.quiet)
      std::cerr << "drench-coupler: session " << o.uri << ", waiting for " << names.size()
                << " participants\n";
    failure = join(s, *link, names, windows, members, cloth_triangles);
    if (!failure.empty()) {
      link->finish(failure);
      std::cerr << "drench-coupler: " << failure << "\n";
      return 2;
    }
    if (!o.quiet)
      std::cerr << "drench-coupler: all participants joined; " << windows << " windows of " << dt << " s\n";

    loop.emplace(s, *link, members, names);
    auto last_progress = Clock::now();
    for (long k = 0; k < windows; ++k) {
      failure = loop->gather(k);
      if (!failure.empty()) {
        code = 2;
        break;
      }
      double couple_s = 0;
      failure = loop->couple(k, couple_s);
      if (!failure.empty()) {
        code = 2;
        break;
      }
      const CouplingResult& r = loop->result();
      if (o.verify) loop->keep_for_verifier();
      transport_us.push_back(loop->scatter());
      // The participants go on with the next window while the verifier checks this one.
      long leaks = 0;
      if (o.verify) {
        const auto t_verify = Clock::now();
        leaks = loop->verify();
        verify_seconds += seconds_since(t_verify);
        if (leaks && !o.quiet) std::cerr << "drench-coupler: window " << k << ": " << leaks << " leaks\n";
      }
      stats.add(r, couple_s, leaks);
      if (!o.progress.empty() && (seconds_since(last_progress) > 0.2 || k + 1 == windows)) {
        write_json_atomically(
            o.progress,
            {{"window", k + 1}, {"windows", windows}, {"t", (k + 1) * dt}, {"leaks", stats.leaks()}});
        last_progress = Clock::now();
      }
    }
    link->finish(failure);
  } catch (const tr::TransportError& e) {
    failure = parent.gone() ? parent.why() : e.what();
    code = parent.gone() ? 3 : exit_code(e);
    if (link) link->finish(failure);
  } catch (const std::exception& e) {
    failure = std::string("internal error: ") + e.what();
    code = 5;
    if (link) link->finish(failure);
  }
  link.reset();
  if (!failure.empty()) std::cerr << "drench-coupler: " << failure << "\n";

  if (!o.summary.empty()) {
    nlohmann::json j = stats.json(s.coupling.thickness);
    j["scene"] = s.name;
    j["transport"] = transport_name;
    j["simulated_time"] = double(stats.windows()) * dt;
    j["wall_seconds"] = seconds_since(started);
    j["particles_max"] = loop ? loop->particles_max() : 0;
    j["cloth_triangles"] = cloth_triangles;
    if (loop && loop->wetting()) j["wetting"] = loop->wetting()->summary();
    if (loop) j["coupling"]["implicit"] = loop->implicit().summary();
    const bool baseline = s.method == scene::CouplingMethod::boundary_particles;
    j["coupling"]["method"] = baseline ? "boundary_particles" : "impulse";
    if (loop && baseline) j["boundary_particles"] = loop->boundary_summary();
    add_run_figures(o, stats, transport_us, verify_seconds, code, failure, j);
    write_json_atomically(o.summary, j);
  }
  if (!o.quiet && code == 0)
    std::cerr << "drench-coupler: done, " << stats.windows() << " windows, " << stats.leaks()
              << " leaks, coupling " << stats.percentile_ms(0.5) << " ms per window (median)\n";
  return code;
}

}  // namespace drench::daemon
