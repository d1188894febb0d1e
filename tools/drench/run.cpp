// drench run SCENE.json: validates the scene, starts drench-coupler and one adapter process per
// participant, shows progress, stops everything cleanly on Ctrl-C or when a child fails, and writes
// DIR/summary.json from the coupler's and the solvers' parts.
#include "run.hpp"

#include <fcntl.h>
#include <sched.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <optional>
#include <sstream>
#include <thread>
#include <utility>

#include "drench/energy/ledger.hpp"
#include "drench/geometry/triangle_triangle.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"
#include "drench/scene/limits.hpp"
#include "drench/scene/mesh_source.hpp"
#include "drench/scene/scene.hpp"
#include "drench/surface/reconstruct.hpp"
#include "process.hpp"
#include "progress.hpp"

namespace drench::cli {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_interrupt(int) { g_interrupted = 1; }

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// The loopback-only Cyclone DDS configuration, next to the binaries: build/share/drench in the build tree,
// PREFIX/share/drench when installed.
fs::path loopback_dds_config() {
  return (own_bin_dir() / DRENCH_DATA_DIR_FROM_BIN / "cyclonedds-loopback.xml").lexically_normal();
}

void remove_leftover_segments(const std::string& session) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator("/dev/shm", ec)) {
    const std::string n = e.path().filename().string();
    if (n == "drench." + session || n.rfind("drench." + session + ".", 0) == 0) fs::remove(e.path(), ec);
  }
}

// A program as a shell finds it: a name without '/' on PATH, else the path itself; empty when it is not an
// executable file.
fs::path find_program(const std::string& program) {
  std::error_code ec;
  const auto runnable = [&](const fs::path& f) { return fs::is_regular_file(f, ec) && access(f.c_str(), X_OK) == 0; };
  if (program.find('/') != std::string::npos) return runnable(program) ? fs::absolute(program) : fs::path();
  const char* path = std::getenv("PATH");
  std::istringstream dirs(path ? path : "");
  for (std::string d; std::getline(dirs, d, ':');)
    if (!d.empty() && runnable(fs::path(d) / program)) return fs::path(d) / program;
  return {};
}

void replace_all(std::string& text, const std::string& key, const std::string& value) {
  for (size_t at = 0; (at = text.find(key, at)) != std::string::npos; at += value.size()) text.replace(at, key.size(), value);
}

// Every external participant's command with its program found and {scene_dir} replaced (empty for the
// others and for an external participant the user starts): refused like any bad scene, before anything
// starts.
std::vector<std::vector<std::string>> external_commands(const scene::Scene& s) {
  std::vector<std::vector<std::string>> out(s.participants.size());
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const scene::ParticipantSpec& p = s.participants[i];
    if (p.command.empty()) continue;
    const fs::path program = find_program(p.command[0]);
    if (program.empty())
      scene::refuse(s.file, "participants[" + std::to_string(i) + "].command",
                    "starts '" + p.command[0] + "', which is not an executable file" +
                        (p.command[0].find('/') == std::string::npos ? " on PATH" : ""));
    out[i] = p.command;
    out[i][0] = program.string();
    for (std::string& a : out[i]) replace_all(a, "{scene_dir}", s.file.parent_path().string());
  }
  return out;
}

// What an external participant gets to join: {uri} and {name} in its argv, DRENCH_URI and DRENCH_PARTICIPANT
// (and DRENCH_TRANSPORT, which the adapter API reads for an empty URI) in its environment, and DRENCH_LIBRARY
// (the libdrench.so next to drench run's binaries, for ctypes) unless the user set one.
std::vector<std::string> external_environment(const std::string& name, const std::string& uri) {
  std::vector<std::string> env = {"DRENCH_URI=" + uri, "DRENCH_PARTICIPANT=" + name, "DRENCH_TRANSPORT=" + uri};
  if (!std::getenv("DRENCH_LIBRARY"))
    env.push_back("DRENCH_LIBRARY=" +
                  (own_bin_dir() / DRENCH_LIB_DIR_FROM_BIN / "libdrench.so").lexically_normal().string());
  return env;
}

std::vector<std::string> with_session(std::vector<std::string> argv, const std::string& name, const std::string& uri) {
  for (std::string& a : argv) {
    replace_all(a, "{uri}", uri);
    replace_all(a, "{name}", name);
  }
  return argv;
}

// How to start an external participant that has no command: the session and the name to join with.
void print_join_instructions(const scene::Scene& s, const scene::ParticipantSpec& p, const std::string& uri) {
  std::cerr << "drench run: participant '" << p.name << "' (external, role " << p.role
            << ") has no command: start it now, within runtime.join_timeout_ms = " << s.runtime.join_timeout_ms
            << " ms, joining session " << uri << " as '" << p.name << "'; for example\n"
            << "  DRENCH_URI=" << uri << " DRENCH_PARTICIPANT=" << p.name << " DRENCH_TRANSPORT=" << uri;
  if (const char* dds = std::getenv("CYCLONEDDS_URI"); dds && uri.rfind("dds:", 0) == 0)
    std::cerr << " CYCLONEDDS_URI=" << dds;
  std::cerr << " YOUR_SOLVER\n" << std::flush;
}

// Reconstructs every particle frame against the cloth frames of the same number (DESIGN §1, §4).
nlohmann::json reconstruct_frames(const scene::Scene& s, const fs::path& out, bool quiet) {
  const auto start = Clock::now();
  const scene::SurfaceSpec& spec = *s.surface;
  long frames = 0, intersections = 0, skipped = 0;
  fs::create_directories(out / "surface");
  for (const auto& p : s.participants) {
    const scene::SphSpec* fluid = p.sph();
    if (!fluid) continue;
    // Surfaces as OBJ and VTK, listed with the particle frames' times in surface/<name>.vtk.series.
    const std::string ext = s.output_particles == "ply" ? ".ply" : ".vtk";
    const fs::path series = out / "frames" / (p.name + ext + ".series");
    const auto times = fs::exists(series) ? read_series(series) : std::vector<FrameSeries::Entry>{};
    FrameSeries surfaces(out / "surface", p.name);
    for (int f = 0;; ++f) {
      if (g_interrupted) throw std::runtime_error("interrupted");
      char name[64];
      std::snprintf(name, sizeof name, "%s_%05d", p.name.c_str(), f);
      const fs::path particles = out / "frames" / (std::string(name) + ext);
      if (!fs::exists(particles)) break;
      const auto frame = read_particles(particles);
      double time = f * s.time.frame_every * s.time.dt;
      for (const auto& e : times)
        if (e.name == particles.filename().string()) time = e.time;
      std::vector<Vec3> cloth_v;
      std::vector<Tri> cloth_t;
      for (const auto& q : s.participants) {
        if (q.role == "fluid") continue;
        char mesh_name[64];
        std::snprintf(mesh_name, sizeof mesh_name, "%s_%05d.obj", q.name.c_str(), f);
        if (!fs::exists(out / "frames" / mesh_name)) continue;
        const ObjMesh m = read_mesh_obj(out / "frames" / mesh_name);
        const int base = static_cast<int>(cloth_v.size());
        cloth_v.insert(cloth_v.end(), m.vertices.begin(), m.vertices.end());
        for (const Tri& t : m.triangles) cloth_t.push_back({t[0] + base, t[1] + base, t[2] + base});
      }
      ReconstructParams rp;
      rp.particle_radius = 0.5 * fluid->spacing;
      rp.cube_size = spec.cell_size / rp.particle_radius;
      rp.contact_aware = spec.contact_aware;
      if (spec.delta > 0) rp.contact_delta = spec.delta;
      Reconstruction r;
      try {
        r = drench::reconstruct(frame.positions, rp, cloth_v, cloth_t);
      } catch (const std::invalid_argument& e) {  // e.g. particles spread too far for a dense grid
        std::cerr << "drench run: surface of " << particles.filename().string() << " skipped: " << e.what() << "\n";
        ++skipped;
        continue;
      }
      surfaces.write_mesh(f, time, r.mesh.vertices, r.mesh.triangles);
      if (!cloth_t.empty())
        intersections += count_intersecting_pairs(r.mesh.vertices, r.mesh.triangles, cloth_v, cloth_t);
      ++frames;
    }
  }
  if (!quiet) std::cerr << "drench run: reconstructed " << frames << " surface frames\n";
  return {{"frames", frames}, {"intersections", intersections}, {"skipped_frames", skipped},
          {"seconds_total", since(start)}};
}

// The energy ledger of the whole run (DESIGN §1 "Energy"): every process's series added up, the moving
// meshes' work from the coupler, the fluids' speed against their energy bound, the cloths' stretch; and
// `csv`, one line per window of the totals, for plotting.
nlohmann::json energy_summary(const scene::Scene& s, const nlohmann::json& sum, const fs::path& csv) {
  std::vector<energy::Series> parts;
  energy::Series meshes;
  if (sum.contains("kinematic_work")) meshes.work_in = sum["kinematic_work"].get<std::vector<double>>();
  parts.push_back(meshes);
  nlohmann::json speed_max, speed_p99, stretch;
  auto larger = [](nlohmann::json& a, const nlohmann::json& b) {
    if (b.is_number() && (!a.is_number() || b.get<double>() > a.get<double>())) a = b;
  };
  // External solvers keep their energy to themselves; a reference solver that failed or was killed may have
  // written no books. A kinematic mesh has none: its work is the coupler's kinematic_work.
  nlohmann::json unreported = nlohmann::json::array();
  for (const auto& p : s.participants) {
    const nlohmann::json& j = sum["solvers"][p.name];
    if (j.contains("energy")) parts.push_back(energy::Series::from_json(j["energy"]));
    else if (p.solver != "mesh")
      unreported.push_back(p.name);
    if (j.contains("speed_bound")) {
      larger(speed_max, j["speed_bound"].value("max", nlohmann::json()));
      larger(speed_p99, j["speed_bound"].value("p99", nlohmann::json()));
    }
    if (j.contains("stretch_max")) larger(stretch, j["stretch_max"]);
  }
  // Without every participant's books the totals say nothing: no ledger then (null figures, a csv without
  // rows), only the figures of the solvers that reported.
  const std::vector<energy::Sample> samples =
      unreported.empty() ? energy::ledger_samples(parts) : std::vector<energy::Sample>();
  nlohmann::json e = energy::combine_ledger(unreported.empty() ? parts : std::vector<energy::Series>(), samples, s.gravity);
  if (!unreported.empty()) e["unreported"] = unreported;
  std::ofstream f(csv);
  f.precision(10);
  f << "windows_done,t,kinetic,potential,elastic,work_in,work_out,excess\n";
  for (size_t k = 0; k < samples.size(); ++k) {
    const energy::Sample& x = samples[k];
    f << k << "," << static_cast<double>(k) * s.time.dt << "," << x.kinetic << ","
      << x.potential << "," << x.elastic << "," << x.work_in << "," << x.work_out << "," << x.excess << "\n";
  }
  e["speed_bound_ratio_max"] = speed_max;
  e["speed_bound_ratio_p99"] = speed_p99;
  e["cloth_stretch_max"] = stretch;
  return e;
}

// An output directory used before would mix the earlier run's frames with this one's (ParaView's series
// and a glob pick them up): the files drench run and its processes write there are removed first, every
// file directly in frames/, surface/, solvers/ and logs/, and the summary. Anything else is left alone.
// Returns how many files went; ec is set when one cannot be removed.
long clear_earlier_run(const fs::path& out, std::error_code& ec) {
  long removed = 0;
  for (const char* sub : {"frames", "surface", "solvers", "logs"}) {
    if (!fs::is_directory(out / sub)) continue;
    for (const auto& e : fs::directory_iterator(out / sub, ec))
      if (e.is_regular_file() && fs::remove(e.path(), ec)) ++removed;
  }
  for (const char* f : {"summary.json", "energy.csv"}) removed += fs::remove(out / f, ec) ? 1 : 0;
  return removed;
}

// One process per participant after the daemon (ps[0]): the reference adapters, the external participants'
// commands; for an external participant without one, how to start it.
// The participants advance side by side and share the cores (drench-coupler runs while they wait and keeps
// them all): each reference adapter gets its share as OMP_NUM_THREADS, unless the user set it, which then
// holds for every process. On 2 cores under the demo's jet the cloth solver took 8.3-8.5 s on 2 threads beside
// the fluid and 4.6-5.8 s on 1 (threads that share a core wait for each other at every parallel loop), the
// whole run 13.0-13.3 s instead of 13.9-15.7.
std::vector<std::string> participant_threads(const scene::Scene& s) {
  if (std::getenv("OMP_NUM_THREADS")) return {};
  cpu_set_t set;
  const int cores = sched_getaffinity(0, sizeof set, &set) == 0 ? CPU_COUNT(&set) : 1;
  const int share = std::max(1, cores / std::max(1, static_cast<int>(s.participants.size())));
  return {"OMP_NUM_THREADS=" + std::to_string(share)};
}

void start_participants(const scene::Scene& s, const std::vector<std::vector<std::string>>& commands,
                        const std::string& uri, const fs::path& out, const std::vector<std::string>& sets,
                        std::vector<Process>& ps) {
  const fs::path bin = own_bin_dir();
  const std::vector<std::string> threads = participant_threads(s);
  for (size_t i = 0; i < s.participants.size(); ++i) {
    const auto& p = s.participants[i];
    const fs::path log = out / "logs" / (p.name + ".log");
    if (p.solver != "external") {
      ps.push_back({"participant '" + p.name + "' (drench-" + p.solver + ")", log, -1, std::nullopt, p.name});
      std::vector<std::string> argv = {(bin / ("drench-" + p.solver)).string(), s.file.string(), "--participant",
                                       p.name, "--uri", uri, "--out", out.string()};
      argv.insert(argv.end(), sets.begin(), sets.end());
      ps.back().start(argv, threads);
    } else if (!commands[i].empty()) {
      ps.push_back(
          {"participant '" + p.name + "' (external: " + commands[i][0] + ")", log, -1, std::nullopt, p.name});
      ps.back().start(with_session(commands[i], p.name, uri), external_environment(p.name, uri));
    } else {
      print_join_instructions(s, p, uri);
    }
  }
}

// What watching the children ended with: all done, a child that failed (or, `hung`, a coupler that did not
// end after every participant had), or Ctrl-C.
struct Watched {
  const Process* failed = nullptr;
  const Process* first = nullptr;  // with the coupler blamed: a participant that had failed by then
  std::string hung;  // why the coupler counts as failed although it runs
  bool interrupted = false;
};

// One progress line from the coupler's progress.json (on a terminal rewritten in place).
void print_progress(const fs::path& out, Clock::time_point started, bool tty) {
  const auto pr = read_json(out / "logs" / "progress.json");
  if (!pr.is_object()) return;
  const double w = pr.value("window", 0.0), total = pr.value("windows", 1.0), el = since(started);
  const double rate = w / std::max(el, 1e-9);
  char line[200];
  std::snprintf(line, sizeof line, "window %.0f/%.0f  t = %.4f s  %.1f windows/s  ETA %s  leaks %lld", w, total,
                pr.value("t", 0.0), rate, format_seconds(rate > 0 ? (total - w) / rate : NAN).c_str(),
                pr.value("leaks", 0LL));
  if (tty) std::cerr << "\r" << line << "\033[K" << std::flush;
  else std::cerr << "drench run: " << line << "\n";
}

// A participant that failed first may only have been told by the coupler that the session ended: when the
// coupler fails too within a moment, its failure is the cause (its exit code and its log are the ones that
// name what was wrong).
void blame_the_coupler_first(std::vector<Process>& ps, Watched& w) {
  if (!w.failed || w.failed == &ps[0] || !w.hung.empty()) return;
  const auto t = Clock::now();
  while (!ps[0].poll() && since(t) < 0.5) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (ps[0].status && *ps[0].status != 0) w.first = std::exchange(w.failed, &ps[0]);
}

// Polls the children (ps[0] the coupler) until all are done, one fails, Ctrl-C comes, or the coupler is still
// running `linger` after every participant ended well (stopped, or stuck after the last window: nobody else
// would notice, and drench run would wait for ever).
Watched watch(std::vector<Process>& ps, const RunOptions& o, const fs::path& out, Clock::time_point started,
              std::chrono::milliseconds linger) {
  const bool tty = isatty(STDERR_FILENO);
  auto last_print = Clock::now();
  std::optional<Clock::time_point> participants_done;
  Watched w;
  for (;;) {
    bool all_done = true, participants = true;
    for (auto& p : ps) {
      if (p.poll() && *p.status != 0 && !w.failed) w.failed = &p;
      else if (p.status && *p.status != 0 && w.failed == &ps[0] && &p != &ps[0] && !w.first)
        w.first = &p;
      all_done &= p.status.has_value();
      if (&p != &ps[0]) participants &= p.status.has_value();
    }
    if (all_done || w.failed) break;
    if (g_interrupted) {
      w.interrupted = true;
      break;
    }
    if (participants && !participants_done) participants_done = Clock::now();
    if (participants_done && Clock::now() - *participants_done > linger) {
      w.failed = &ps[0];
      w.hung = "did not end within " + format_seconds(std::chrono::duration<double>(linger).count()) +
               " after every participant had (the longer of runtime.join_timeout_ms and window_timeout_ms, "
               "and two heartbeats)";
      break;
    }
    if (!o.quiet && since(last_print) > (tty ? 0.2 : 2.0)) {
      last_print = Clock::now();
      print_progress(out, started, tty);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (tty && !o.quiet) std::cerr << "\n";
  blame_the_coupler_first(ps, w);
  return w;
}

}  // namespace

int check_scene(const RunOptions& o) {
  try {
    const scene::Scene s = scene::load_scene(o.scene, o.overrides);
    external_commands(s);
    const scene::ResourceEstimate e = scene::estimate_resources(s);
    const scene::RuntimeSpec& r = s.runtime;
    std::printf(
        "%s: valid; estimate (limit): particles %.3g (%ld), mesh vertices %.3g (%ld), steps %.3g (%ld), "
        "surface cells %.3g (%ld), memory %.3g MB (%ld)\n",
        s.file.c_str(), e.particles.amount, r.max_particles, e.mesh_vertices.amount, r.max_cloth_vertices,
        e.steps.amount, r.max_steps, e.surface_cells.amount, r.max_surface_cells, e.memory_mb.amount,
        r.max_memory_mb);
    return 0;
  } catch (const scene::SceneError& e) {
    std::cerr << "drench check: " << e.what() << "\n";
    return 2;
  }
}

namespace {

// The session's name (from the scene's, unique per launcher) and its URI on the chosen transport.
struct Session {
  std::string name, uri;
};
Session make_session(const scene::Scene& s, const std::string& transport) {
  std::string name;
  for (char c : s.name) name += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  name = name.substr(0, 32) + "-" + std::to_string(getpid());
  return {name, transport == "dds" ? "dds://0/" + name : "shm://" + name};
}

// The output directory emptied of an earlier run's files, with its logs/ and frames/; false (and why on
// stderr) when it cannot be made.
bool prepare_output(const fs::path& out, bool quiet) {
  std::error_code ec;
  const long cleared = clear_earlier_run(out, ec);
  fs::create_directories(out / "logs", ec);
  fs::create_directories(out / "frames", ec);
  if (ec) {
    std::cerr << "drench run: cannot create the output directory " << out << ": " << ec.message() << "\n";
    return false;
  }
  if (cleared > 0 && !quiet)
    std::cerr << "drench run: removed " << cleared << " files of an earlier run from " << out.string() << "\n";
  return true;
}

// What every child inherits: the loopback DDS configuration (unless the user set one), the OpenMP wait
// policy, the scene's deadlines. Returns what is wrong when the installation lacks the configuration, else
// an empty string.
std::string prepare_environment(const scene::Scene& s, const std::string& transport) {
  if (transport == "dds" && !std::getenv("CYCLONEDDS_URI")) {
    // DDS must never reach beyond loopback unless the user configured it so.
    const fs::path config = loopback_dds_config();
    std::error_code ec;
    if (!fs::exists(config, ec))
      return "the loopback DDS configuration \"" + config.string() +
             "\" is missing (a broken installation?); set CYCLONEDDS_URI to a Cyclone DDS configuration";
    setenv("CYCLONEDDS_URI", ("file://" + config.string()).c_str(), 1);
  }
  // Several OpenMP processes share the cores and take turns: threads that spin while they wait (libgomp's
  // default) steal the cores from the process that works. Measured 30-50x slower solvers without this.
  setenv("OMP_WAIT_POLICY", "passive", 0);
  // The adapters' deadlines follow the scene's runtime block, as the daemon's do.
  setenv("DRENCH_JOIN_TIMEOUT_MS", std::to_string(s.runtime.join_timeout_ms).c_str(), 1);
  setenv("DRENCH_WINDOW_TIMEOUT_MS", std::to_string(s.runtime.window_timeout_ms).c_str(), 1);
  setenv("DRENCH_HEARTBEAT_MS", std::to_string(s.runtime.heartbeat_ms).c_str(), 1);
  return {};
}

std::vector<std::string> coupler_argv(const scene::Scene& s, const RunOptions& o, const Session& session,
                                      const fs::path& out, const std::vector<std::string>& sets) {
  std::vector<std::string> argv = {(own_bin_dir() / "drench-coupler").string(),
                                   s.file.string(),
                                   "--uri",
                                   session.uri,
                                   "--summary",
                                   (out / "logs" / "coupler_summary.json").string(),
                                   "--progress",
                                   (out / "logs" / "progress.json").string(),
                                   "--parent-pid",
                                   std::to_string(getpid())};
  if (!o.verify) argv.push_back("--no-verify");
  argv.insert(argv.end(), sets.begin(), sets.end());
  return argv;
}

// After Ctrl-C or a failed child: the daemon first (it ends the session so that participants leave cleanly
// and keep their frames), then whoever is left. Returns the exit code and says why on stderr.
int stop_after(const Watched& w, std::vector<Process>& ps, const fs::path& out) {
  ps[0].terminate();
  auto t = Clock::now();
  while (!ps[0].poll() && since(t) < 1.5) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  // A daemon that ended the session told the participants so: they leave by themselves, saying why.
  t = Clock::now();
  auto running = [&] { return std::any_of(ps.begin() + 1, ps.end(), [](Process& p) { return !p.poll(); }); };
  while (ps[0].status && running() && since(t) < 1.5) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  stop_all(ps, std::chrono::milliseconds(1500));
  if (w.interrupted) {
    std::cerr << "drench run: interrupted; every process stopped, frames so far are in " << (out / "frames").string()
              << "\n";
    return 130;
  }
  const Process& f = *w.failed;
  if (!w.hung.empty()) {
    std::cerr << "drench run: " << f.label << " " << w.hung << "; stopped it; log " << f.log.string() << ":\n"
              << f.tail(8);
    return 3;
  }
  std::cerr << "drench run: " << f.label << " failed with exit code " << *f.status << "; log " << f.log.string()
            << ":\n"
            << f.tail(8);
  return *f.status == 2 ? 2 : 3;  // DESIGN: 3 a peer failed; 2 when what it refused was bad input
}

// The fluid's books across processes: what the fluid solvers started with and emitted must be in their
// particles now, behind their kill planes, or in the cloths' node masses (as the cloth solvers see them).
void wetting_books(const scene::Scene& s, nlohmann::json& sum) {
  double in = 0, now = 0;
  bool complete = true;  // an external solver keeps its books to itself
  for (const auto& p : s.participants) {
    const nlohmann::json& j = sum["solvers"][p.name];
    complete &= p.solver != "external";
    if (p.solver == "sph" && j.contains("mass")) {
      in += j["mass"].value("initial", 0.0) + j["mass"].value("emitted", 0.0);
      now += j["mass"].value("final", 0.0) + j["mass"].value("killed", 0.0);
    }
    if (p.solver == "cloth") now += j.value("absorbed_mass", 0.0);
  }
  nlohmann::json& w = sum["wetting"];
  w["mass_error"] = !complete ? nlohmann::json() : nlohmann::json(in > 0 ? std::abs(now - in) / in : 0.0);
  w["fluid_mass_total"] = complete ? nlohmann::json(in) : nlohmann::json();
}

// Where the wall time went: each solver's own time (the participants advance side by side, so the slowest
// one bounds a window), the coupling's, the transport's, the verifier's (beside the coupling, off its
// path), and the rest: starting the processes, waiting for the slower participant, writing frames.
nlohmann::json time_breakdown(const scene::Scene& s, const nlohmann::json& sum, double wall) {
  nlohmann::json t, solvers = nlohmann::json::object();
  double slowest = 0;
  for (const auto& p : s.participants) {
    const nlohmann::json& j = sum["solvers"][p.name];
    const nlohmann::json v = j.contains("solver_seconds") ? j["solver_seconds"] : nlohmann::json();
    solvers[p.name] = v;
    if (v.is_number()) slowest = std::max(slowest, v.get<double>());
  }
  const double coupling = sum["coupling"].value("seconds_total", 0.0);
  const double transport = sum.value("transport_us_per_window_median", 0.0) * 1e-6 * sum.value("windows", 0.0);
  t["solvers_seconds"] = solvers;
  t["coupling_seconds"] = coupling;
  t["transport_seconds"] = transport;  // the median window's transport times the windows
  t["verifier_seconds"] = sum.value("verifier_seconds_total", 0.0);
  t["other_seconds"] = std::max(wall - slowest - coupling - transport, 0.0);
  return t;
}

// Everything after a run that ended well: the coupler's part, the solvers', the ledger, the books, the
// surfaces. Null when the coupler wrote no summary; throws what reconstruction throws.
nlohmann::json assemble_summary(const scene::Scene& s, const RunOptions& o, const fs::path& out) {
  nlohmann::json sum = read_json(out / "logs" / "coupler_summary.json");
  if (!sum.is_object()) return nullptr;
  sum.erase("exit_code");
  sum["transport"] = o.transport;
  sum["output"] = out.string();
  for (const auto& p : s.participants) {
    nlohmann::json j = read_json(out / "solvers" / (p.name + ".json"));
    if (j.is_object()) j.erase("exit_code");
    sum["solvers"][p.name] = j.is_object() ? j : nlohmann::json::object();
  }
  sum["energy"] = energy_summary(s, sum, out / "energy.csv");
  if (s.wetting) wetting_books(s, sum);
  if (s.surface) sum["surface"] = reconstruct_frames(s, out, o.quiet);
  return sum;
}

void write_summary(const fs::path& out, const nlohmann::json& sum) {
  {
    std::ofstream f(out / "summary.json.tmp");
    f << sum.dump(2) << "\n";
  }
  std::error_code ec;
  fs::rename(out / "summary.json.tmp", out / "summary.json", ec);
}

// --- summary.json of a run that did not end well ----------------------------------------------------------

// How a run ended: summary.json's "status" ("ok" | "failed" | "interrupted") and "failure" (null unless
// failed: {participant, exit_code, reason, log}, the log relative to DIR).
struct Ending {
  std::string status;
  nlohmann::json failure;
};

Ending failed(const std::string& who, const nlohmann::json& exit_code, const std::string& reason,
              const nlohmann::json& log) {
  return {"failed", {{"participant", who}, {"exit_code", exit_code}, {"reason", reason}, {"log", log}}};
}

// A process's status (exit code, or 128 + signal) in words.
std::string how_it_ended(int status) {
  if (status <= 128 || status >= 128 + NSIG) return "exited with code " + std::to_string(status);
  const char* abbrev = sigabbrev_np(status - 128);
  return "killed by signal " + std::to_string(status - 128) +
         (abbrev ? std::string(" (SIG") + abbrev + ")" : "");
}

// The process that summary.json names as the cause: the one drench run blames (stop_after), except a coupler
// that exited 3, "a peer failed", after a participant had failed: the coupler only noticed that participant.
const Process& cause_of(const Watched& w) {
  const bool noticed = w.hung.empty() && w.first && w.failed->status == 3;
  return noticed ? *w.first : *w.failed;
}

// The failure of a child: what ended it and, where the coupler said why the session ended (its summary's
// "error"), the coupler's words.
Ending child_failure(const Watched& w, const fs::path& out, const std::string& coupler_error) {
  const Process& p = cause_of(w);
  std::string reason = &p == w.failed && !w.hung.empty() ? w.hung : how_it_ended(*p.status);
  if (!coupler_error.empty()) reason += "; drench-coupler: " + coupler_error;
  return failed(p.name, *p.status, reason, p.log.lexically_relative(out).string());
}

// The keys of DESIGN §5 without values (a figure without a value is null), for a run that ended early: what
// the processes left replaces them.
nlohmann::json unknown_figures(const scene::Scene& s) {
  const nlohmann::json none;
  nlohmann::json sum = {{"scene", s.name},
                        {"windows", none},
                        {"simulated_time", none},
                        {"leaks", none},
                        {"min_distance_over_thickness", none},
                        {"momentum_error", none},
                        {"noslip_residual", none},
                        {"particles_max", none},
                        {"cloth_triangles", none},
                        {"transport_us_per_window_median", none}};
  sum["coupling"] = {{"ms_per_window_median", none}, {"ms_per_window_p99", none}, {"seconds_total", none},
                     {"ccd_candidate_pairs", none},  {"impacts", none},           {"failsafe_zones", none}};
  for (const char* phase : {"broadphase", "repulsion", "ccd", "friction"})
    sum["coupling"]["phases_seconds"][phase] = none;
  for (const auto& p : s.participants) sum["solvers"][p.name] = {{"seconds_total", none}};
  if (s.surface) sum["surface"] = {{"frames", none}, {"intersections", none}, {"seconds_total", none}};
  if (s.wetting) sum["wetting"] = {{"absorbed_mass", none}, {"mass_error", none}};
  return sum;
}

// known's values over base's, object by object; unlike merge_patch, a null in known is a value, not a
// removal.
void overlay(nlohmann::json& base, const nlohmann::json& known) {
  for (const auto& [key, value] : known.items()) {
    if (value.is_object() && base.contains(key) && base[key].is_object())
      overlay(base[key], value);
    else
      base[key] = value;
  }
}

// What the coupler's progress.json says (windows done, the time reached, leaks so far; at most 0.2 s old)
// for a coupler that wrote no summary: it was killed, or ended before its window loop.
nlohmann::json progress_figures(const nlohmann::json& progress, bool verified) {
  if (!progress.is_object()) return nlohmann::json::object();
  nlohmann::json j = {{"windows", progress.value("window", nlohmann::json())},
                      {"simulated_time", progress.value("t", nlohmann::json())}};
  if (verified) j["leaks"] = progress.value("leaks", nlohmann::json());
  return j;
}

// What the processes of a run left in DIR: the coupler's summary, its last progress, each solver's summary
// (null where a process wrote none).
struct Leftovers {
  nlohmann::json coupler, progress;
  std::map<std::string, nlohmann::json> solvers;
};

Leftovers read_leftovers(const scene::Scene& s, const fs::path& out) {
  Leftovers left{
      read_json(out / "logs" / "coupler_summary.json"), read_json(out / "logs" / "progress.json"), {}};
  for (const auto& p : s.participants) left.solvers[p.name] = read_json(out / "solvers" / (p.name + ".json"));
  return left;
}

// summary.json of a run that ended early, from what its processes left: the coupler's summary where it wrote
// one (else its last progress), and each solver's. The energy ledger is the caller's (it writes energy.csv);
// no surfaces are reconstructed and no mass books closed: those figures stay null.
nlohmann::json early_summary(const scene::Scene& s, const RunOptions& o, const Leftovers& left,
                             const Ending& e) {
  nlohmann::json sum = unknown_figures(s);
  if (left.coupler.is_object()) {
    nlohmann::json coupler = left.coupler;
    coupler.erase("exit_code");
    coupler.erase("error");  // in failure.reason
    overlay(sum, coupler);
  } else {
    overlay(sum, progress_figures(left.progress, o.verify));
  }
  for (const auto& [name, j] : left.solvers) {
    if (!j.is_object()) continue;
    overlay(sum["solvers"][name], j);
    sum["solvers"][name].erase("exit_code");
  }
  sum["transport"] = o.transport;
  sum["status"] = e.status;
  sum["failure"] = e.failure;
  return sum;
}

// The coupler's own word on why the session ended (its summary's "error"), or empty; empty too when it ended
// because drench run stopped it (exit code 4: it only says that it was interrupted).
std::string coupler_error(const fs::path& out) {
  const nlohmann::json j = read_json(out / "logs" / "coupler_summary.json");
  if (!j.is_object() || j.value("exit_code", nlohmann::json()) == 4) return "";
  return j.contains("error") && j["error"].is_string() ? j["error"].get<std::string>() : "";
}

// Writes summary.json (and energy.csv) of a run that ended early and returns `code`, drench run's exit code,
// whatever happens here: the summary is what is known, never a second failure.
int end_early(const scene::Scene& s, const RunOptions& o, const fs::path& out, Clock::time_point started,
              const Ending& e, int code) {
  try {
    nlohmann::json sum = early_summary(s, o, read_leftovers(s, out), e);
    sum["output"] = out.string();
    sum["wall_seconds"] = since(started);
    sum["energy"] = energy_summary(s, sum, out / "energy.csv");  // over the windows every solver reported
    write_summary(out, sum);
  } catch (const std::exception& x) {
    std::cerr << "drench run: cannot write " << (out / "summary.json").string() << ": " << x.what() << "\n";
  }
  return code;
}

// A figure for people: 4 significant digits, "–" for null (a figure with no value).
std::string figure(const nlohmann::json& v) {
  if (!v.is_number()) return v.is_null() ? "–" : v.dump();
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v.get<double>());
  return buf;
}

void print_summary(const scene::Scene& s, const RunOptions& o, const nlohmann::json& sum, const fs::path& out) {
  const nlohmann::json& e = sum["energy"];
  const nlohmann::json& t = sum["time"];
  std::cout << "drench run: " << s.name << " done in " << format_seconds(sum["wall_seconds"].get<double>()) << "\n"
            << "  leaks: " << sum["leaks"] << (o.verify ? "" : " (not verified: --no-verify)") << "\n"
            << "  min distance / h: " << figure(sum["min_distance_over_thickness"]) << "\n"
            << "  coupling ms per window: median " << figure(sum["coupling"]["ms_per_window_median"]) << ", p99 "
            << figure(sum["coupling"]["ms_per_window_p99"]) << "\n"
            << "  particles max: " << sum["particles_max"] << ", cloth triangles: " << sum["cloth_triangles"] << "\n"
            << "  energy: speed / bound max " << figure(e["speed_bound_ratio_max"]) << " (p99 "
            << figure(e["speed_bound_ratio_p99"]) << "), cloth stretch max " << figure(e["cloth_stretch_max"])
            << ", excess " << figure(e["excess_max"]) << " J (" << figure(e["excess_relative_max"])
            << " of what came in)\n";
  if (e.contains("unreported"))
    std::cout << "  energy ledger: none, " << e["unreported"].dump() << " reported no energy (external solvers)\n";
  if (s.wetting)
    std::cout << "  wetting: absorbed " << figure(sum["wetting"]["absorbed_mass"]) << " kg, saturation max "
              << figure(sum["wetting"]["saturation_max"]) << ", mass error " << figure(sum["wetting"]["mass_error"])
              << "\n";
  std::cout << "  time (s):";
  for (const auto& [name, v] : t["solvers_seconds"].items()) std::cout << " " << name << " " << figure(v) << ",";
  std::cout << " coupling " << figure(t["coupling_seconds"]) << ", transport " << figure(t["transport_seconds"])
            << ", other " << figure(t["other_seconds"]) << " (verifier " << figure(t["verifier_seconds"])
            << " beside the coupling)\n"
            << "  summary: " << (out / "summary.json").string() << "\n"
            << "  frames:  " << (out / "frames").string() << " (open the .vtk.series files in ParaView)\n";
}

// The daemon, then one adapter per participant. Status "ok", or the failure of the one that could not be
// started (the ones that were, stopped).
Ending start_children(const scene::Scene& s, const RunOptions& o, const Session& session, const fs::path& out,
                      const std::vector<std::vector<std::string>>& commands, std::vector<Process>& ps) {
  std::vector<std::string> sets;
  for (const auto& k : o.overrides) sets.insert(sets.end(), {"--set", k});
  ps.push_back({"drench-coupler", out / "logs" / "coupler.log", -1, std::nullopt, "drench-coupler"});
  try {
    ps[0].start(coupler_argv(s, o, session, out, sets));
    start_participants(s, commands, session.uri, out, sets, ps);
  } catch (const std::exception& e) {
    std::cerr << "drench run: " << e.what() << "\n";
    stop_all(ps, std::chrono::milliseconds(2000));
    const Process& p = ps.back();  // the one that did not start
    return failed(p.name, nullptr, e.what(), p.log.lexically_relative(out).string());
  }
  return {"ok", nullptr};
}

// Everything after a run whose processes all ended well: summary.json (or what is known, when the coupler
// wrote none or reconstruction failed), the figures on stdout. Returns drench run's exit code.
int finish(const scene::Scene& s, const RunOptions& o, const fs::path& out, Clock::time_point started) {
  nlohmann::json sum;
  try {
    sum = assemble_summary(s, o, out);
  } catch (const std::exception& e) {
    std::cerr << "drench run: surface reconstruction failed: " << e.what() << "\n";
    if (g_interrupted) return end_early(s, o, out, started, {"interrupted", nullptr}, 130);
    return end_early(  // DESIGN: 5, a failure of drench itself
        s, o, out, started,
        failed("drench run", 5, std::string("surface reconstruction failed: ") + e.what(), nullptr), 5);
  }
  if (sum.is_null()) {
    std::cerr << "drench run: drench-coupler wrote no summary ("
              << (out / "logs" / "coupler_summary.json").string() << ")\n";
    return end_early(s, o, out, started,
                     failed("drench-coupler", 0, "exited with code 0 and wrote no logs/coupler_summary.json",
                            "logs/coupler.log"),
                     5);
  }
  sum["wall_seconds"] = since(started);
  sum["time"] = time_breakdown(s, sum, sum["wall_seconds"].get<double>());
  sum["status"] = "ok";
  sum["failure"] = nullptr;
  write_summary(out, sum);
  if (!o.quiet) print_summary(s, o, sum, out);
  return 0;
}

}  // namespace

int run_scene(const RunOptions& o) {
  const auto started = Clock::now();
  // 1. The whole scene first: nothing starts on bad input.
  scene::Scene s;
  std::vector<std::vector<std::string>> commands;  // external participants' argv
  try {
    s = scene::load_scene(o.scene, o.overrides);  // meshes and resources included (scene/limits.hpp)
    commands = external_commands(s);
  } catch (const scene::SceneError& e) {
    std::cerr << "drench run: " << e.what() << "\n";
    return 2;
  }
  const fs::path out = o.out.empty() ? s.output_dir : fs::absolute(o.out);
  if (!prepare_output(out, o.quiet)) return 2;
  const Session session = make_session(s, o.transport);
  if (const std::string why = prepare_environment(s, o.transport); !why.empty()) {
    std::cerr << "drench run: " << why << "\n";
    return end_early(s, o, out, started, failed("drench run", 5, why, nullptr), 5);
  }

  // 2. The daemon, then one adapter per participant.
  std::vector<Process> ps;
  std::signal(SIGINT, on_interrupt);
  std::signal(SIGTERM, on_interrupt);
  if (const Ending e = start_children(s, o, session, out, commands, ps); e.failure.is_object()) {
    remove_leftover_segments(session.name);
    return end_early(s, o, out, started, e, 5);
  }
  if (!o.quiet)
    std::cerr << "drench run: " << s.name << " on " << o.transport << ", " << s.time.windows() << " windows, "
              << s.participants.size() << " participants; output in " << out.string() << "\n";

  // 3. Watch: progress, a failing child, Ctrl-C, a coupler that never ends. The coupler ends by itself
  // within a join or a window timeout of the last participant's leaving.
  const auto linger = std::chrono::milliseconds(std::max(s.runtime.join_timeout_ms, s.runtime.window_timeout_ms) +
                                                2 * s.runtime.heartbeat_ms);
  const Watched w = watch(ps, o, out, started, linger);
  const int stopped = w.interrupted || w.failed ? stop_after(w, ps, out) : 0;
  remove_leftover_segments(session.name);
  if (w.interrupted) return end_early(s, o, out, started, {"interrupted", nullptr}, stopped);
  if (stopped != 0) return end_early(s, o, out, started, child_failure(w, out, coupler_error(out)), stopped);

  // 4. The summary.
  return finish(s, o, out, started);
}

}  // namespace drench::cli
