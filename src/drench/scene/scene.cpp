#include "drench/scene/scene.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>

#include "drench/scene/limits.hpp"
#include "drench/scene/reader.hpp"
#include "drench/scene/solver_kind.hpp"
#include "drench/transport/limits.hpp"

namespace drench::scene {
namespace {

using nlohmann::json;

// Deeper documents are refused while parsing, before anything recursive (dump(), a copy, the readers)
// touches them: 100,000 nested brackets overflow the stack of every process that reads the scene.
constexpr int kMaxDepth = 64;

// json::parse of `in` (a stream or a string) that throws SceneError naming `what` at nesting level 65.
template <class Input>
json parse_bounded(Input&& in, const std::string& what, bool allow_exceptions) {
  std::vector<std::string> keys;  // the key of each open object member, "" for array levels
  const json::parser_callback_t limit = [&](int depth, json::parse_event_t event, json& parsed) {
    // depth counts the containers around this one: the outermost object starts at depth 0.
    const auto d = static_cast<size_t>(depth);
    if (event == json::parse_event_t::key) {
      keys.resize(d);
      keys[d - 1] = parsed.get<std::string>();
    }
    if (event != json::parse_event_t::object_start && event != json::parse_event_t::array_start) return true;
    keys.resize(d);
    if (depth < kMaxDepth) return true;
    std::string at;
    for (const std::string& k : keys)
      if (!k.empty()) at += (at.empty() ? "" : ".") + k;
    throw SceneError(what + ": " + (at.empty() ? "" : "'" + at + "': ") + "nesting deeper than " +
                     std::to_string(kMaxDepth) + " levels of arrays and objects; refused");
  };
  return json::parse(std::forward<Input>(in), limit, allow_exceptions);
}

void apply_override(json& root, const std::string& assignment, const std::filesystem::path& file) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw SceneError(file.string() + ": --set '" + assignment + "' must be key.path=value");
  const std::string path = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  json value = parse_bounded(text, file.string() + ": --set '" + path + "'", false);
  if (value.is_discarded()) value = text;
  json* node = &root;
  size_t start = 0;
  std::string done;
  for (;;) {
    const size_t dot = path.find('.', start);
    const std::string step = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
    if (step.empty()) throw SceneError(file.string() + ": --set '" + assignment + "': empty key in '" + path + "'");
    const bool last = dot == std::string::npos;
    done += (done.empty() ? "" : ".") + step;
    if (node->is_array()) {
      json* next = nullptr;
      for (json& e : *node)  // a name that is not a string (refused later, naming its key) matches nothing
        if (e.is_object() && e.contains("name") && e["name"].is_string() &&
            e["name"].get<std::string>() == step)
          next = &e;
      size_t index = 0;
      const auto [end, err] = std::from_chars(step.data(), step.data() + step.size(), index);
      if (!next && err == std::errc() && end == step.data() + step.size() && index < node->size())
        next = &(*node)[index];
      if (!next) throw SceneError(file.string() + ": --set '" + assignment + "': no element '" + done + "'");
      if (last) {
        *next = value;
        return;
      }
      node = next;
    } else {
      if (!node->is_object()) throw SceneError(file.string() + ": --set '" + assignment + "': '" + done + "' is not an object");
      if (last) {
        (*node)[step] = value;
        return;
      }
      if (!node->contains(step)) (*node)[step] = json::object();
      node = &(*node)[step];
    }
    start = dot + 1;
  }
}

// The solver names solver_kinds() lists, in its order.
std::vector<std::string> solver_names() {
  std::vector<std::string> names;
  for (const SolverKind& k : solver_kinds()) names.emplace_back(k.solver);
  return names;
}

// The keys every participant has (name, solver), then the solver's own, read by its kind.
ParticipantSpec read_participant(const json& j, const std::string& where, const std::filesystem::path& file) {
  Reader p(j, where, file);
  ParticipantSpec s;
  s.raw = j;
  s.name = p.string("name", "");
  if (s.name.empty()) p.fail(p.key("name"), "is required");
  for (char c : s.name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'))
      p.fail(p.key("name"), "'" + s.name + "' may hold only letters, digits, '_' and '-'");
  // drench run writes the coupler's log as logs/coupler.log and names it drench-coupler in summary.json.
  if (s.name == "coupler" || s.name == "drench-coupler")
    p.fail(p.key("name"), "'" + s.name + "' is the coupler's own name (logs/coupler.log, summary.json's failure)");
  if (s.name.size() > transport::kMaxNameLength)
    p.fail(p.key("name"), "is longer than " + std::to_string(transport::kMaxNameLength) + " characters");
  if (!p.has("solver")) p.fail(p.key("solver"), "is required");
  s.solver = p.string("solver", "", solver_names());
  const SolverKind& kind = solver_kind(s.solver);
  if (kind.role) s.role = kind.role;
  kind.read(p, s);
  return s;
}

// coupling: the contact parameters, the scheme of a window and the method.
void read_coupling(Reader& r, Scene& s) {
  Reader c(r.at("coupling"), "coupling", r.file());
  CouplingParams& p = s.coupling;
  p.thickness = c.number("thickness", p.thickness, true);
  p.stiffness = c.number("stiffness", p.stiffness, false, true);
  p.ccd = parse_ccd_mode(c.string("ccd", "always", {"always", "auto", "off"}));
  p.friction = c.number("friction", p.friction, false, true);
  p.slip = parse_slip(c.string("slip", "free", {"free", "no-slip"}));
  p.iterations = static_cast<int>(c.integer("iterations", p.iterations, 1));
  p.ccd_passes = static_cast<int>(c.integer("ccd_passes", p.ccd_passes, 1));
  p.ccd_tolerance = c.number("ccd_tolerance", p.ccd_tolerance, true);
  p.separation = c.number("separation", p.separation, true);
  p.spring_cap = c.number("spring_cap", p.spring_cap, true);
  SchemeSpec& k = s.scheme;
  k.implicit = c.string("scheme", "explicit", {"explicit", "implicit"}) == "implicit";
  k.acceleration = c.string("acceleration", "iqn-ils", {"iqn-ils", "aitken"}) == "aitken"
                       ? SchemeSpec::Acceleration::aitken
                       : SchemeSpec::Acceleration::iqn_ils;
  k.max_iterations = static_cast<int>(c.integer("max_iterations", k.max_iterations, 1));
  k.tolerance = c.number("tolerance", k.tolerance, true);
  k.relaxation = c.number("relaxation", k.relaxation, true);
  if (k.relaxation > 1) c.fail(c.key("relaxation"), "must be in (0, 1]");
  const bool baseline = c.string("method", "impulse", {"impulse", "boundary_particles"}) == "boundary_particles";
  s.method = baseline ? CouplingMethod::boundary_particles : CouplingMethod::impulse;
  s.boundary.spacing = c.number("boundary_spacing", 0.0, true);
  s.boundary.sampling = c.string("boundary_sampling", "surface", {"surface", "off"}) == "surface";
  if (baseline && k.implicit)
    c.fail(c.key("method"), "'boundary_particles' runs with coupling.scheme 'explicit' only (the fluid's solve holds "
                     "the boundary; there is nothing for implicit windows to iterate)");
}

// participants: each read by its solver kind; names unique.
void read_participants(Reader& r, Scene& s) {
  if (!r.has("participants")) r.fail("participants", "is required");
  const json& ps = r.at("participants");
  if (!ps.is_array() || ps.empty()) r.fail("participants", "must be a non-empty array");
  if (ps.size() > transport::kMaxParticipants)
    r.fail("participants", "lists " + std::to_string(ps.size()) + " participants, more than a session's " +
                               std::to_string(transport::kMaxParticipants) +
                               " (the shared-memory participant slots)");
  std::set<std::string> names;
  for (size_t i = 0; i < ps.size(); ++i) {
    s.participants.push_back(read_participant(ps[i], "participants[" + std::to_string(i) + "]", r.file()));
    if (!names.insert(s.participants.back().name).second)
      r.fail("participants[" + std::to_string(i) + "].name", "'" + s.participants.back().name + "' is used twice");
  }
}

void read_runtime(Reader& r, RuntimeSpec& t) {
  Reader c(r.at("runtime"), "runtime", r.file());
  const long ms = transport::kMaxDeadlineMs;
  t.join_timeout_ms = static_cast<int>(c.integer("join_timeout_ms", t.join_timeout_ms, 1, ms));
  t.window_timeout_ms = static_cast<int>(c.integer("window_timeout_ms", t.window_timeout_ms, 1, ms));
  t.heartbeat_ms = static_cast<int>(c.integer("heartbeat_ms", t.heartbeat_ms, 50, ms));
  t.max_particles = c.integer("max_particles", t.max_particles, 1);
  t.max_cloth_vertices = c.integer("max_cloth_vertices", t.max_cloth_vertices, 1);
  t.max_steps = c.integer("max_steps", t.max_steps, 1);
  t.max_surface_cells = c.integer("max_surface_cells", t.max_surface_cells, 1);
  t.max_memory_mb = c.integer("max_memory_mb", t.max_memory_mb, 1);
}

}  // namespace

void refuse(const std::filesystem::path& file, const std::string& key, const std::string& why) {
  throw SceneError(file.string() + ": '" + key + "' " + why);
}

long TimeSpec::windows() const { return std::lround(end / dt); }

const ParticipantSpec* Scene::find(const std::string& participant) const {
  for (const ParticipantSpec& p : participants)
    if (p.name == participant) return &p;
  return nullptr;
}

Scene parse_scene(json j, const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  for (const std::string& o : overrides) apply_override(j, o, file);
  Scene s;
  s.file = std::filesystem::absolute(file);
  s.raw = j;
  Reader r(j, "", s.file);
  s.name = r.string("name", s.file.stem().string());
  s.gravity = r.vec3("gravity", s.gravity);
  if (!r.has("time")) r.fail("time", "is required");
  {
    Reader t(r.at("time"), "time", s.file);
    s.time.dt = t.required_number("dt", true);
    s.time.end = t.required_number("end", true);
    s.time.frame_every = static_cast<int>(t.integer("frame_every", s.time.frame_every, 1));
    // In doubles: a ratio beyond a long's range is refused by runtime.max_steps (limits.cpp), not wrapped
    // here.
    if (!(s.time.end / s.time.dt >= 0.5)) t.fail("time.end", "must be at least one window (time.dt)");
  }
  if (r.has("coupling")) read_coupling(r, s);
  read_participants(r, s);
  if (r.has("surface")) {
    Reader c(r.at("surface"), "surface", s.file);
    SurfaceSpec f;
    f.cell_size = c.number("cell_size", f.cell_size, true);
    f.contact_aware = c.boolean("contact_aware", f.contact_aware);
    f.delta = c.number("delta", f.delta, false, true);
    s.surface = f;
  }
  if (r.has("wetting")) {
    Reader c(r.at("wetting"), "wetting", s.file);
    WettingSpec w;
    w.absorption = c.number("absorption", w.absorption, false, true);
    w.diffusion = c.number("diffusion", w.diffusion, false, true);
    w.capacity = c.number("capacity", w.capacity, true);
    w.drip = c.boolean("drip", w.drip);
    s.wetting = w;
  }
  if (s.method == CouplingMethod::boundary_particles) {
    if (s.wetting)
      r.fail("coupling.method",
             "'boundary_particles' cannot run with 'wetting' (wetting needs the impulse method's contacts)");
    if (s.boundary.spacing == 0) {  // the fluids' spacing: Akinci et al. sample boundaries no coarser
      double spacing = INFINITY;
      for (const ParticipantSpec& p : s.participants)
        if (const SphSpec* fluid = p.sph()) spacing = std::min(spacing, fluid->spacing);
      s.boundary.spacing = std::isfinite(spacing) ? spacing : 0.005;
    }
  }
  if (r.has("runtime")) read_runtime(r, s.runtime);
  std::filesystem::path out = "out/" + s.name;
  if (r.has("output")) {
    Reader c(r.at("output"), "output", s.file);
    out = c.string("dir", out.string());
    s.output_particles = c.string("particles", s.output_particles, {"vtk", "ply", "both"});
  }
  s.output_dir = std::filesystem::absolute(out);
  check_scene_limits(s);
  return s;
}

Scene load_scene(const std::filesystem::path& file, const std::vector<std::string>& overrides) {
  std::ifstream in(file);
  if (!in) throw SceneError(file.string() + ": cannot open the scene file");
  json j;
  try {
    j = parse_bounded(in, file.string(), true);
  } catch (const json::exception& e) {
    // e.what(): "[json.exception.parse_error.101] parse error at line L, column C: ..." or out_of_range.406
    const std::string what = e.what();
    const size_t at = what.find("] ");
    throw SceneError(file.string() + ": not valid JSON: " + (at == std::string::npos ? what : what.substr(at + 2)));
  }
  return parse_scene(std::move(j), file, overrides);
}

}  // namespace drench::scene
