// drench study SCENE --vary key=v1,v2,... [--reference key=value] [--set key=value] [--out DIR] [--jobs N]:
// the scene over every combination of the varied settings and a reference run, each through `drench run`
// (a child process, so a failing setting stops nothing else), then each run's error against the reference
// beside its wall time: DIR/study.json, study.csv, study.png.
#include "study.hpp"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.hpp"
#include "drench/io/plot.hpp"
#include "drench/io/png.hpp"
#include "drench/scene/scene.hpp"
#include "progress.hpp"
#include "process.hpp"
#include "study_errors.hpp"

namespace drench::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

volatile std::sig_atomic_t g_interrupted = 0;
extern "C" void on_study_interrupt(int) {
  g_interrupted = 1;
}

struct Axis {
  std::string key;                  // as typed
  std::vector<std::string> values;  // as typed
};

using Values = std::vector<std::pair<std::string, std::string>>;  // key -> value, as typed

struct Setting {
  std::string name;  // its folder: runs/<name>, or "reference"
  Values values;
  std::vector<std::string> overrides;  // every --set of its `drench run`
  scene::Scene scene;
  fs::path dir;
  int exit_code = -1;    // of its `drench run`; 0 also when it was done before
  bool resumed = false;  // a complete run of the same settings was found
};

std::pair<std::string, std::string> split(const std::string& a, const std::string& option) {
  const size_t eq = a.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == a.size())
    throw BadInput(option + " '" + a + "': expected key=value");
  return {a.substr(0, eq), a.substr(eq + 1)};
}

void refuse_frame_every(const std::string& key, const std::string& option) {
  if (key == "time.frame_every")
    throw BadInput(option +
                   " 'time.frame_every': the study chooses frame_every so that frame times coincide; "
                   "set the frame interval with --set time.frame_every");
}

std::vector<Axis> parse_vary(const std::vector<std::string>& vary) {
  std::vector<Axis> axes;
  for (const auto& v : vary) {
    auto [key, list] = split(v, "--vary");
    refuse_frame_every(key, "--vary");
    Axis a{key, {}};
    for (size_t start = 0;;) {
      const size_t comma = list.find(',', start);
      const std::string item =
          list.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
      if (item.empty()) throw BadInput("--vary '" + v + "': an empty value in the list");
      a.values.push_back(item);
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    for (const auto& b : axes)
      if (b.key == key) throw BadInput("--vary '" + key + "' given twice");
    axes.push_back(std::move(a));
  }
  if (axes.empty()) throw BadInput("--vary key=v1,v2,... is required");
  return axes;
}

// A value as --set reads it: JSON when it is valid JSON, else the text.
json value_json(const std::string& v) {
  json j = json::parse(v, nullptr, false);
  return j.is_discarded() ? json(v) : j;
}

json settings_json(const Values& values) {
  json j = json::object();
  for (const auto& [k, v] : values) j[k] = value_json(v);
  return j;
}

std::string shortest(double x) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

std::string folder_name(const Values& values) {
  std::string n;
  for (const auto& [k, v] : values) n += (n.empty() ? "" : "_") + k + "=" + v;
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '.' && c != '=' && c != '-' && c != '_') c = '_';
  return n.substr(0, 200);
}

std::vector<Values> grid(const std::vector<Axis>& axes) {
  std::vector<Values> out{{}};
  for (const Axis& a : axes) {
    std::vector<Values> next;
    for (const Values& partial : out)
      for (const auto& v : a.values) {
        Values w = partial;
        w.emplace_back(a.key, v);
        next.push_back(std::move(w));
      }
    out = std::move(next);
  }
  return out;
}

// The reference's values: --reference; a varied time.dt it does not name at the smallest varied value
// halved, every other varied key it does not name at its first value. Without --reference, time.dt must be
// varied.
Values reference_values(const std::vector<Axis>& axes, const std::vector<std::string>& given) {
  Values ref;
  for (const auto& r : given) {
    auto kv = split(r, "--reference");
    refuse_frame_every(kv.first, "--reference");
    ref.push_back(kv);
  }
  auto named = [&](const std::string& k) {
    return std::any_of(ref.begin(), ref.end(), [&](const auto& kv) { return kv.first == k; });
  };
  const auto dt = std::find_if(axes.begin(), axes.end(), [](const Axis& a) { return a.key == "time.dt"; });
  if (given.empty() && dt == axes.end())
    throw BadInput("--reference key=value is required when time.dt is not varied");
  for (const Axis& a : axes) {
    if (named(a.key)) continue;
    if (a.key != "time.dt") {
      ref.emplace_back(a.key, a.values.front());
      continue;
    }
    double smallest = INFINITY;
    for (const auto& v : a.values) {
      const json j = value_json(v);
      if (!j.is_number()) throw BadInput("--vary time.dt: '" + v + "' is not a number");
      smallest = std::min(smallest, j.get<double>());
    }
    ref.emplace_back("time.dt", shortest(smallest / 2));
  }
  return ref;
}

// Loads the scene with the --set list and the setting's values; a key that names nothing, or a value the
// scene refuses, is bad input naming the option and the key.
scene::Scene load_setting(const StudyOptions& o, const Values& values, std::vector<std::string>& overrides) {
  overrides = o.sets;
  for (const auto& [k, v] : values) overrides.push_back(k + "=" + v);
  try {
    return scene::load_scene(o.scene, overrides);
  } catch (const scene::SceneError& e) {
    std::string which;
    for (const auto& [k, v] : values) which += (which.empty() ? "" : ", ") + k + "=" + v;
    throw BadInput("the setting " + which + " is refused: " + e.what());
  }
}

// Every setting, the reference last, each validated; frame_every chosen per setting so that frames fall at
// multiples of one interval (the scene's frame_every x Δt, rounded to a multiple of the largest Δt).
std::vector<Setting> make_settings(const StudyOptions& o, const std::vector<Axis>& axes,
                                   const fs::path& out) {
  std::vector<Setting> all;
  for (const Values& v : grid(axes)) {
    all.push_back({folder_name(v), v, {}, {}, {}});
    all.back().scene = load_setting(o, v, all.back().overrides);  // every varied key checked first
  }
  Setting ref{"reference", reference_values(axes, o.reference), {}, {}, {}};
  ref.scene = load_setting(o, ref.values, ref.overrides);
  all.push_back(std::move(ref));
  double dt_max = 0;
  for (const Setting& s : all) dt_max = std::max(dt_max, s.scene.time.dt);
  const scene::Scene base = scene::load_scene(o.scene, o.sets);
  const double interval = dt_max * std::max(1.0, std::round(base.time.frame_every * base.time.dt / dt_max));
  for (Setting& s : all) {
    const long every = std::max(1L, std::lround(interval / s.scene.time.dt));
    s.overrides.push_back("time.frame_every=" + std::to_string(every));
    s.scene = scene::load_scene(o.scene, s.overrides);
    s.dir = s.name == "reference" ? out / "reference" : out / "runs" / s.name;
  }
  return all;
}

json run_record(const StudyOptions& o, const Setting& s) {
  return {{"scene", fs::absolute(o.scene).string()},
          {"overrides", s.overrides},
          {"settings", settings_json(s.values)}};
}

// A folder that holds the summary.json of a run that ended well (drench run writes one for a failed or
// interrupted run too, with its status; one without a status is older than that) for the same scene and
// overrides.
bool done_before(const StudyOptions& o, const Setting& s) {
  const json sum = read_json(s.dir / "summary.json");
  return sum.is_object() && sum.contains("wall_seconds") && sum.value("status", std::string("ok")) == "ok" &&
         read_json(s.dir / "study_settings.json") == run_record(o, s);
}

// Starts `drench run` for setting s, its output in out/logs/<name>.log.
Process start_run(const StudyOptions& o, const Setting& s, const fs::path& out) {
  std::error_code ec;
  fs::create_directories(s.dir, ec);
  fs::remove(s.dir / "summary.json", ec);
  std::ofstream(s.dir / "study_settings.json") << run_record(o, s).dump(2) << "\n";
  std::vector<std::string> argv = {
      (own_bin_dir() / "drench").string(), "run", o.scene, "--out", s.dir.string(), "--quiet"};
  for (const auto& k : s.overrides) argv.insert(argv.end(), {"--set", k});
  Process p{s.name, out / "logs" / (s.name + ".log"), -1, std::nullopt};
  p.start(argv);
  return p;
}

struct Progress {
  long windows_total = 0, windows_before = 0;  // every setting's; those done before this invocation
  Clock::time_point started = Clock::now(), last = Clock::now();
};

void print_progress(const std::vector<Setting>& all, const std::vector<std::pair<size_t, Process>>& running,
                    Progress& pr, bool force) {
  const bool tty = isatty(STDERR_FILENO);
  if (!force && std::chrono::duration<double>(Clock::now() - pr.last).count() < (tty ? 0.3 : 2.0)) return;
  pr.last = Clock::now();
  long windows = 0, finished = 0;
  for (const Setting& s : all)
    if (s.exit_code >= 0) windows += s.scene.time.windows(), ++finished;
  for (const auto& [i, p] : running) {
    const json j = read_json(all[i].dir / "logs" / "progress.json");
    if (j.is_object()) windows += j.value("window", 0L);
  }
  const double el = std::chrono::duration<double>(Clock::now() - pr.started).count();
  const double rate = (windows - pr.windows_before) / std::max(el, 1e-9);
  char line[240];
  std::snprintf(line, sizeof line,
                "study: %ld/%zu runs done, %zu running, windows %ld/%ld, %.1f windows/s, ETA %s", finished,
                all.size(), running.size(), windows, pr.windows_total, rate,
                format_seconds(windows >= pr.windows_total ? 0.0
                               : rate > 0                  ? (pr.windows_total - windows) / rate
                                                           : NAN)
                    .c_str());
  if (tty)
    std::cerr << "\r" << line << "\033[K" << std::flush;
  else
    std::cerr << line << "\n";
}

// Runs every setting not done before, `jobs` at a time, the reference first. Returns false when interrupted.
bool run_all(const StudyOptions& o, std::vector<Setting>& all, const fs::path& out) {
  Progress pr;
  std::vector<size_t> queue;
  for (size_t k = 0; k < all.size(); ++k) {
    const size_t i = (k + all.size() - 1) % all.size();  // the reference (last) first, then the grid in order
    pr.windows_total += all[i].scene.time.windows();
    if (!done_before(o, all[i])) {
      queue.push_back(i);
      continue;
    }
    all[i].exit_code = 0, all[i].resumed = true;
    pr.windows_before += all[i].scene.time.windows();
    if (!o.quiet)
      std::cerr << "study: " << all[i].name
                << ": done before (summary.json of the same settings), not rerun\n";
  }
  std::vector<std::pair<size_t, Process>> running;
  size_t next = 0;
  while ((next < queue.size() || !running.empty()) && !g_interrupted) {
    while (next < queue.size() && static_cast<int>(running.size()) < o.jobs) {
      const size_t i = queue[next++];
      running.emplace_back(i, start_run(o, all[i], out));
    }
    for (auto it = running.begin(); it != running.end();) {
      if (!it->second.poll()) {
        ++it;
        continue;
      }
      Setting& s = all[it->first];
      s.exit_code = *it->second.status;
      if (s.exit_code != 0)
        std::cerr << "\nstudy: " << s.name << ": drench run failed with exit code " << s.exit_code << "; log "
                  << it->second.log.string() << ":\n"
                  << it->second.tail(6);
      it = running.erase(it);
    }
    if (!o.quiet) print_progress(all, running, pr, false);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!running.empty()) {  // interrupted: each drench run stops its own children
    std::vector<Process> ps;
    for (auto& [i, p] : running) ps.push_back(std::move(p));
    stop_all(ps, std::chrono::milliseconds(5000));
  }
  if (!o.quiet) {
    print_progress(all, {}, pr, true);
    if (isatty(STDERR_FILENO)) std::cerr << "\n";
  }
  return !g_interrupted;
}

// The ledger figures of a summary, copied beside the errors.
json ledger(const json& sum) {
  json e = json::object();
  const json energy = sum.is_object() ? sum.value("energy", json::object()) : json::object();
  for (const char* k : {"speed_bound_ratio_max", "speed_bound_ratio_p99", "excess_max", "excess_relative_max",
                        "cloth_stretch_max"})
    e[k] = energy.value(k, json());
  return e;
}

json run_entry(const Setting& s) {
  const json sum = read_json(s.dir / "summary.json");
  auto get = [&](const char* k) { return sum.is_object() ? sum.value(k, json()) : json(); };
  return {{"name", s.name},
          {"settings", settings_json(s.values)},
          {"dir", s.dir.string()},
          {"summary", (s.dir / "summary.json").string()},
          {"exit_code", s.exit_code},
          {"resumed", s.resumed},
          {"dt", s.scene.time.dt},
          {"frame_every", s.scene.time.frame_every},
          {"windows", get("windows")},
          {"wall_seconds", get("wall_seconds")},
          {"leaks", get("leaks")},
          {"min_distance_over_thickness", get("min_distance_over_thickness")},
          {"energy", ledger(sum)}};
}

bool numeric(const std::vector<std::string>& values) {
  return std::all_of(values.begin(), values.end(),
                     [](const std::string& v) { return value_json(v).is_number(); });
}

// The grid settings along `axis` with every other varied key at its first value, in order of the axis's
// value (numerically when every value is a number).
std::vector<size_t> curve(const std::vector<Setting>& all, const std::vector<Axis>& axes, size_t axis) {
  std::vector<size_t> out;
  for (size_t i = 0; i + 1 < all.size(); ++i) {
    bool others_first = true;
    for (size_t a = 0; a < axes.size(); ++a)
      if (a != axis) others_first &= all[i].values[a].second == axes[a].values.front();
    if (others_first) out.push_back(i);
  }
  if (numeric(axes[axis].values))
    std::stable_sort(out.begin(), out.end(), [&](size_t a, size_t b) {
      return value_json(all[a].values[axis].second).get<double>() <
             value_json(all[b].values[axis].second).get<double>();
    });
  return out;
}

// The grid setting at twice the reference's Δt with every other varied key at the reference's value.
const Setting* halving_run(const std::vector<Setting>& all) {
  const Setting& ref = all.back();
  for (size_t i = 0; i + 1 < all.size(); ++i) {
    const Setting& s = all[i];
    bool same = std::abs(s.scene.time.dt - 2 * ref.scene.time.dt) <= 1e-9 * ref.scene.time.dt;
    for (const auto& [k, v] : s.values)
      if (k != "time.dt")
        for (const auto& [rk, rv] : ref.values)
          if (rk == k) same &= value_json(rv) == value_json(v);
    if (same) return &s;
  }
  return nullptr;
}

// study.json without "order": the reference, every run with its errors against it. Throws
// std::runtime_error when the reference failed or its frames cannot be read.
json measure_all(const StudyOptions& o, const std::vector<Setting>& all, const std::vector<Axis>& axes) {
  const Setting& ref = all.back();
  if (ref.exit_code != 0)
    throw std::runtime_error("the reference run failed (exit code " + std::to_string(ref.exit_code) +
                             "): nothing to compare with");
  const Track ref_track = load_track(ref.dir, ref.scene);
  const json scales = reference_scales(ref_track, ref.scene.gravity);
  json st = {
      {"scene", ref.scene.name},  {"scene_file", fs::absolute(o.scene).string()}, {"set", o.sets},
      {"varied", json::object()}, {"measures", measure_descriptions()},           {"runs", json::array()}};
  for (const Axis& a : axes) {
    st["varied"][a.key] = json::array();
    for (const auto& v : a.values) st["varied"][a.key].push_back(value_json(v));
  }
  st["frame_interval"] = ref.scene.time.dt * ref.scene.time.frame_every;
  for (size_t i = 0; i + 1 < all.size(); ++i) {
    json e = run_entry(all[i]);
    e["errors"] = nullptr;
    if (all[i].exit_code == 0) {
      try {
        e["errors"] = compare_tracks(load_track(all[i].dir, all[i].scene), ref_track, scales);
      } catch (const std::exception& x) {
        e["measure_error"] = x.what();
      }
    }
    st["runs"].push_back(e);
  }
  json r = run_entry(ref);
  r["scales"] = scales;
  r["halving"] = nullptr;
  if (const Setting* h = halving_run(all)) {
    const size_t i = static_cast<size_t>(h - all.data());
    r["halving"] = {{"run", h->name}, {"dt", h->scene.time.dt}, {"errors", st["runs"][i]["errors"]}};
  } else {
    r["halving_note"] =
        "the grid has no run at twice the reference's time.dt (" + shortest(2 * ref.scene.time.dt) + " s)";
  }
  st["reference"] = r;
  return st;
}

// study.json "order": the observed order of convergence in time.dt for each measure, when time.dt is varied.
json order_in_dt(const std::vector<Setting>& all, const std::vector<Axis>& axes, const json& runs) {
  json order = json::object();
  for (size_t a = 0; a < axes.size(); ++a) {
    if (axes[a].key != "time.dt") continue;
    std::vector<double> x;
    std::vector<json> errors;
    json names = json::array();
    for (size_t i : curve(all, axes, a)) {
      if (!runs[i]["errors"].is_object()) continue;
      x.push_back(all[i].scene.time.dt), errors.push_back(runs[i]["errors"]), names.push_back(all[i].name);
    }
    json o = observed_order(x, errors);
    o["dt"] = x, o["runs"] = names;
    order["time.dt"] = o;
  }
  return order;
}

constexpr const char* kErrorColumns[] = {"cloth_displacement_rms",
                                         "cloth_displacement_max",
                                         "cloth_displacement_rms_relative",
                                         "cloth_displacement_max_relative",
                                         "cloth_momentum",
                                         "cloth_momentum_relative",
                                         "fluid_centroid",
                                         "fluid_front"};
constexpr const char* kLedgerColumns[] = {"speed_bound_ratio_max", "excess_max", "excess_relative_max",
                                          "cloth_stretch_max"};

std::string cell(const json& j) {
  if (j.is_null()) return "";
  if (j.is_string()) return j.get<std::string>();
  if (j.is_number_float()) return shortest(j.get<double>());
  return j.dump();
}

void write_csv(const fs::path& file, const json& st, const std::vector<Axis>& axes) {
  std::ofstream f(file);
  f << "name";
  for (const Axis& a : axes) f << "," << a.key;
  f << ",exit_code,windows,wall_seconds,leaks,min_distance_over_thickness";
  for (const char* c : kErrorColumns) f << "," << c;
  for (const char* c : kLedgerColumns) f << "," << c;
  f << "\n";
  json rows = st["runs"];
  rows.push_back(st["reference"]);
  for (const json& r : rows) {
    f << r["name"].get<std::string>();
    for (const Axis& a : axes) f << "," << cell(r["settings"].value(a.key, json()));
    for (const char* c : {"exit_code", "windows", "wall_seconds", "leaks", "min_distance_over_thickness"})
      f << "," << cell(r[c]);
    const json errors = r.value("errors", json());
    for (const char* c : kErrorColumns) f << "," << (errors.is_object() ? cell(errors.value(c, json())) : "");
    for (const char* c : kLedgerColumns) f << "," << cell(r["energy"][c]);
    f << "\n";
  }
  if (!f) throw std::runtime_error(file.string() + ": cannot write");
}

// The measure the picture shows: the cloth's RMS displacement over the sag when the scene has a cloth.
std::string plotted_measure(const json& st) {
  for (const json& r : st["runs"])
    if (r["errors"].is_object() && r["errors"]["cloth_displacement_rms_relative"].is_number())
      return "cloth_displacement_rms_relative";
  return "fluid_centroid";
}

void write_png_plot(const fs::path& file, const json& st, const std::vector<Setting>& all,
                    const std::vector<Axis>& axes) {
  PlotSpec spec;
  spec.x_label = "wall time of the run (s)";
  const std::string measure = plotted_measure(st);
  const std::string units = st["measures"][measure]["units"].get<std::string>();
  spec.y_label = measure + (units == "1" ? " (fraction of the reference sag)" : " (" + units + ")");
  spec.title = st["scene"].get<std::string>() + ": error against the reference, against wall time";
  for (size_t a = 0; a < axes.size(); ++a) {
    PlotSeries s{axes[a].key, {}, {}};
    for (size_t i : curve(all, axes, a)) {
      const json& r = st["runs"][i];
      if (!r["errors"].is_object() || !r["wall_seconds"].is_number() || !r["errors"][measure].is_number())
        continue;
      s.x.push_back(r["wall_seconds"].get<double>());
      s.y.push_back(r["errors"][measure].get<double>());
    }
    spec.series.push_back(std::move(s));
  }
  write_png(file, plot_loglog(spec, 900, 600));
}

std::string figure(const json& j) {
  if (!j.is_number()) return "-";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", j.get<double>());
  return buf;
}

void print_table(const json& st, const fs::path& out) {
  json rows = st["runs"];
  rows.push_back(st["reference"]);
  int width = 12;
  for (const json& r : rows) width = std::max(width, static_cast<int>(r["name"].get<std::string>().size()));
  std::printf("%-*s %9s %6s %10s %10s %12s %12s\n", width, "run", "wall s", "leaks", "rms/sag", "max/sag",
              "centroid m", "front m");
  for (const json& r : rows) {
    const json e = r.value("errors", json());
    auto err = [&](const char* k) { return figure(e.is_object() ? e.value(k, json()) : json()); };
    std::printf("%-*s %9s %6s %10s %10s %12s %12s\n", width, r["name"].get<std::string>().c_str(),
                figure(r["wall_seconds"]).c_str(), cell(r["leaks"]).c_str(),
                err("cloth_displacement_rms_relative").c_str(),
                err("cloth_displacement_max_relative").c_str(), err("fluid_centroid").c_str(),
                err("fluid_front").c_str());
  }
  std::printf("reference sag %s m; wrote %s, study.csv, study.png\n",
              figure(st["reference"]["scales"]["sag"]).c_str(), (out / "study.json").string().c_str());
}

std::vector<Setting> prepare(const StudyOptions& o, std::vector<Axis>& axes, fs::path& out) {
  axes = parse_vary(o.vary);
  if (o.jobs < 1) throw BadInput("--jobs must be at least 1");
  scene::Scene base;
  try {
    base = scene::load_scene(o.scene, o.sets);
  } catch (const scene::SceneError& e) {
    throw BadInput(e.what());
  }
  out = o.out.empty() ? base.output_dir / "study" : fs::absolute(o.out);
  return make_settings(o, axes, out);
}

}  // namespace

int study(const StudyOptions& o) {
  std::vector<Axis> axes;
  fs::path out;
  std::vector<Setting> all;
  try {
    all = prepare(o, axes, out);
  } catch (const BadInput& e) {
    std::cerr << "drench study: " << e.what() << "\n";
    return 2;
  }
  std::error_code ec;
  fs::create_directories(out / "logs", ec);
  if (ec) {
    std::cerr << "drench study: cannot create the output directory " << out << ": " << ec.message() << "\n";
    return 2;
  }
  std::signal(SIGINT, on_study_interrupt);
  std::signal(SIGTERM, on_study_interrupt);
  if (!o.quiet)
    std::cerr << "drench study: " << all.front().scene.name << ", " << all.size() - 1
              << " settings and the reference, " << o.jobs << " at a time; output in " << out.string()
              << "\n";
  if (!run_all(o, all, out)) {
    std::cerr << "drench study: interrupted; every run stopped, finished runs are kept and are not rerun "
                 "next time\n";
    return 130;
  }
  json st;
  try {
    st = measure_all(o, all, axes);
    st["order"] = order_in_dt(all, axes, st["runs"]);
    std::ofstream(out / "study.json.tmp") << st.dump(2) << "\n";
    fs::rename(out / "study.json.tmp", out / "study.json");
    write_csv(out / "study.csv", st, axes);
    write_png_plot(out / "study.png", st, all, axes);
  } catch (const std::exception& e) {
    std::cerr << "drench study: " << e.what() << "\n";
    return 1;
  }
  print_table(st, out);
  const bool failed = std::any_of(all.begin(), all.end(), [](const Setting& s) { return s.exit_code != 0; });
  return failed ? 1 : 0;
}

}  // namespace drench::cli
