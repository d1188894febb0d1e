#include "drench/scene/scene.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <set>

#include "drench/scene/limits.hpp"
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

// Reads one JSON object, checking every key it knows and refusing the rest.
class Reader {
 public:
  Reader(const json& j, std::string path, const std::filesystem::path& file) : j_(j), path_(std::move(path)), file_(file) {
    if (j_.is_object()) return;
    if (path_.empty())  // the document itself: there is no key to name ('' named nothing)
      throw SceneError(file_.string() + ": the scene (the file's top level) must be a JSON object, not " +
                       j_.type_name());
    fail(path_, "must be an object");
  }
  ~Reader() noexcept(false) {
    if (std::uncaught_exceptions()) return;
    for (const auto& [k, v] : j_.items())
      if (!used_.count(k)) fail(key(k), "is not a known key here");
  }
  bool has(const std::string& k) {
    used_.insert(k);
    return j_.contains(k);
  }
  const json& at(const std::string& k) {
    used_.insert(k);
    return j_.at(k);
  }
  std::string key(const std::string& k) const { return path_.empty() ? k : path_ + "." + k; }

  double number(const std::string& k, double fallback, bool positive = false, bool nonnegative = false) {
    if (!has(k)) return fallback;
    const json& v = at(k);
    if (!v.is_number()) fail(key(k), "must be a number, not " + v.dump());
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(key(k), "must be finite");
    if (positive && !(x > 0)) fail(key(k), "must be positive, not " + v.dump());
    if (nonnegative && x < 0) fail(key(k), "must not be negative, not " + v.dump());
    return x;
  }
  double required_number(const std::string& k, bool positive) {
    if (!has(k)) fail(key(k), "is required");
    return number(k, 0, positive);
  }
  // Every integer of a scene is in [min, max] (max at most 10^9, so that counts and products of two stay
  // far from overflowing): checked on the JSON value, before any conversion could wrap it.
  long integer_value(const json& v, const std::string& k, long min, long max = 1'000'000'000) const {
    const auto range = "an integer in [" + std::to_string(min) + ", " + std::to_string(max) + "], not ";
    if (!v.is_number_integer()) fail(k, "must be " + range + v.dump());
    const bool huge = v.is_number_unsigned() && v.get<unsigned long>() > static_cast<unsigned long>(max);
    if (huge || v.get<long>() < min || v.get<long>() > max) fail(k, "must be " + range + v.dump());
    return v.get<long>();
  }
  long integer(const std::string& k, long fallback, long min, long max = 1'000'000'000) {
    return has(k) ? integer_value(at(k), key(k), min, max) : fallback;
  }
  bool boolean(const std::string& k, bool fallback) {
    if (!has(k)) return fallback;
    const json& v = at(k);
    if (!v.is_boolean()) fail(key(k), "must be true or false, not " + v.dump());
    return v.get<bool>();
  }
  std::string string(const std::string& k, const std::string& fallback, std::initializer_list<const char*> allowed = {}) {
    if (!has(k)) return fallback;
    const json& v = at(k);
    if (!v.is_string()) fail(key(k), "must be a string, not " + v.dump());
    const std::string s = v.get<std::string>();
    if (allowed.size()) {
      std::string list;
      for (const char* a : allowed) {
        if (s == a) return s;
        list += (list.empty() ? "" : " | ") + std::string(a);
      }
      fail(key(k), "is '" + s + "', expected " + list);
    }
    return s;
  }
  Vec3 vec3(const std::string& k, const Vec3& fallback, bool required = false) {
    if (!has(k)) {
      if (required) fail(key(k), "is required");
      return fallback;
    }
    const json& v = at(k);
    if (!v.is_array() || v.size() != 3) fail(key(k), "must be an array of 3 numbers, not " + v.dump());
    Vec3 out;
    for (int i = 0; i < 3; ++i) {
      if (!v[i].is_number()) fail(key(k), "must be an array of 3 numbers, not " + v.dump());
      out[i] = v[i].get<double>();
      if (!std::isfinite(out[i])) fail(key(k), "must be finite");
    }
    return out;
  }
  [[noreturn]] void fail(const std::string& k, const std::string& why) const { refuse(file_, k, why); }
  const std::filesystem::path& file() const { return file_; }

 private:
  const json& j_;
  std::string path_;
  const std::filesystem::path& file_;
  std::set<std::string> used_;
};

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

MeshSpec read_mesh(Reader& p, const std::string& where) {
  MeshSpec m;
  if (!p.has("mesh")) p.fail(p.key("mesh"), "is required for a " + where + " participant");
  Reader r(p.at("mesh"), p.key("mesh"), p.file());
  const bool grid = r.has("grid"), obj = r.has("obj");
  if (grid == obj) r.fail(p.key("mesh"), "needs exactly one of 'grid' or 'obj'");
  if (grid) {
    Reader g(r.at("grid"), r.key("grid"), p.file());
    GridSpec s;
    s.center = g.vec3("center", Vec3::Zero());
    if (g.has("size")) {
      const json& v = g.at("size");
      if (!v.is_array() || v.size() != 2 || !v[0].is_number() || !v[1].is_number() || !(v[0].get<double>() > 0) ||
          !(v[1].get<double>() > 0) || !std::isfinite(v[0].get<double>()) || !std::isfinite(v[1].get<double>()))
        g.fail(g.key("size"), "must be 2 positive numbers, not " + v.dump());
      s.size[0] = v[0].get<double>();
      s.size[1] = v[1].get<double>();
    }
    if (g.has("cells")) {
      const json& v = g.at("cells");
      if (!v.is_array() || v.size() != 2)
        g.fail(g.key("cells"), "must be 2 integers in [1, 4096], not " + v.dump());
      for (int a = 0; a < 2; ++a)
        s.cells[a] = static_cast<int>(g.integer_value(v[a], g.key("cells"), 1, 4096));
    }
    const std::string n = g.string("normal", "y", {"x", "y", "z"});
    s.normal = n[0] - 'x';
    m.grid = s;
  } else {
    const std::string f = r.string("obj", "");
    std::filesystem::path path = f;
    if (path.is_relative()) path = p.file().parent_path() / path;
    std::error_code ec;
    if (f.empty() || !std::filesystem::is_regular_file(path, ec))
      r.fail(r.key("obj"), "names a file that does not exist: " + path.string());
    m.obj = std::filesystem::absolute(path);
  }
  return m;
}

JetSpec read_jet(Reader& r) {
  r.string("type", "jet", {"jet"});
  JetSpec k;
  k.center = r.vec3("center", Vec3::Zero(), true);
  k.direction = r.vec3("direction", Vec3::Zero(), true);
  // stableNorm: [1e-200, 0, 0] is a direction, [1e308, 1e308, 0] one whose length overflows.
  const double length = k.direction.stableNorm();
  if (!(length > 0)) r.fail(r.key("direction"), "must not be zero");
  if (!std::isfinite(length))
    r.fail(r.key("direction"), "must have a finite length, not " + r.at("direction").dump());
  k.direction /= length;
  k.radius = r.number("radius", k.radius, true);
  k.speed = r.number("speed", k.speed, true);
  k.start = r.number("start", k.start, false, true);
  k.end = r.number("end", k.end);
  if (!(k.end > k.start)) r.fail(r.key("end"), "must be after 'start'");
  return k;
}

void read_fluid(Reader& p, ParticipantSpec& s, const std::filesystem::path& file) {
  s.spacing = p.number("spacing", s.spacing, true);
  s.density = p.number("density", s.density, true);
  s.viscosity = p.number("viscosity", s.viscosity, false, true);
  s.kill_below = p.number("kill_below", s.kill_below);
  s.pressure_solver = p.string("pressure_solver", s.pressure_solver, {"dfsph", "pcisph"});
  if (p.has("blocks")) {
    const json& b = p.at("blocks");
    if (!b.is_array()) p.fail(p.key("blocks"), "must be an array");
    for (size_t i = 0; i < b.size(); ++i) {
      Reader r(b[i], p.key("blocks") + "[" + std::to_string(i) + "]", file);
      BlockSpec k;
      k.min = r.vec3("min", Vec3::Zero(), true);
      k.max = r.vec3("max", Vec3::Zero(), true);
      k.velocity = r.vec3("velocity", Vec3::Zero());
      if (!((k.max - k.min).array() > 0).all()) r.fail(r.key("max"), "must exceed 'min' on every axis");
      s.blocks.push_back(k);
    }
  }
  if (p.has("emitters")) {
    const json& e = p.at("emitters");
    if (!e.is_array()) p.fail(p.key("emitters"), "must be an array");
    for (size_t i = 0; i < e.size(); ++i) {
      Reader r(e[i], p.key("emitters") + "[" + std::to_string(i) + "]", file);
      s.emitters.push_back(read_jet(r));
    }
  }
  if (p.has("container")) {
    Reader r(p.at("container"), p.key("container"), file);
    Aabb box;
    box.lo = r.vec3("min", Vec3::Zero(), true);
    box.hi = r.vec3("max", Vec3::Zero(), true);
    if (!((box.hi - box.lo).array() > 0).all()) r.fail(r.key("max"), "must exceed 'min' on every axis");
    s.container = box;
  }
  if (s.blocks.empty() && s.emitters.empty())
    p.fail(p.key("blocks"), "an sph participant needs 'blocks' or 'emitters'");
}

void read_cloth(Reader& p, ParticipantSpec& s) {
  if (p.has("pinned")) {
    const json& v = p.at("pinned");
    if (v.is_string()) {
      s.pinned = p.string("pinned", "none", {"corners", "none"});
    } else if (v.is_array()) {
      s.pinned = "list";
      for (const json& i : v)  // 4294967296 pinned vertex 0 when it was converted unchecked
        s.pinned_vertices.push_back(static_cast<int>(p.integer_value(i, p.key("pinned"), 0)));
    } else {
      p.fail(p.key("pinned"), "must be \"corners\", \"none\" or a list of vertex indices");
    }
  }
  s.areal_density = p.number("areal_density", s.areal_density, true);
  s.stretch = p.number("stretch", s.stretch, true);
  s.bend = p.number("bend", s.bend, false, true);
  s.damping = p.number("damping", s.damping, false, true);
  s.substeps = static_cast<int>(p.integer("substeps", s.substeps, 1));
  s.cg_tolerance = p.number("cg_tolerance", s.cg_tolerance, true);
  // The masses the cloth gives the coupler for its impulses (read by the cloth adapter from `raw`; see
  // drench::cloth::ContactMass): its stiffness for the window included, one ring of neighbours giving
  // way ("one_ring", the default) or none ("diagonal"); or the node masses alone ("lumped": unstable for
  // a light cloth under heavy water).
  p.string("response", "one_ring", {"one_ring", "diagonal", "lumped"});
}

// A solver the user brings: only what the coupler and drench run need (its role and how to start it); its
// own settings are its business, so every other key is refused.
void read_external(Reader& p, const json& j, ParticipantSpec& s) {
  if (!p.has("role")) p.fail(p.key("role"), "is required for an external participant (fluid | cloth | mesh)");
  s.role = p.string("role", "", {"fluid", "cloth", "mesh"});
  if (p.has("command")) {
    const json& c = p.at("command");
    if (!c.is_array() || c.empty()) p.fail(p.key("command"), "must be a non-empty array of strings (argv)");
    for (const json& a : c) {
      if (!a.is_string() || a.get<std::string>().empty())
        p.fail(p.key("command"), "must be an array of non-empty strings (argv), not " + c.dump());
      s.command.push_back(a.get<std::string>());
    }
  }
  for (const auto& [k, v] : j.items())
    if (k != "name" && k != "solver" && k != "role" && k != "command")
      p.fail(p.key(k), "is not a key of an external participant (it has name, solver, role and command; "
                       "its solver reads its own settings)");
}

ParticipantSpec read_participant(const json& j, const std::string& where, const std::filesystem::path& file) {
  Reader p(j, where, file);
  ParticipantSpec s;
  s.raw = j;
  s.name = p.string("name", "");
  if (s.name.empty()) p.fail(p.key("name"), "is required");
  for (char c : s.name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'))
      p.fail(p.key("name"), "'" + s.name + "' may hold only letters, digits, '_' and '-'");
  if (s.name.size() > transport::kMaxNameLength)
    p.fail(p.key("name"), "is longer than " + std::to_string(transport::kMaxNameLength) + " characters");
  if (!p.has("solver")) p.fail(p.key("solver"), "is required");
  s.solver = p.string("solver", "", {"sph", "cloth", "mesh", "external"});
  if (s.solver == "external") {
    read_external(p, j, s);
    return s;
  }
  s.role = s.solver == "sph" ? "fluid" : s.solver;
  if (s.solver == "sph") {
    read_fluid(p, s, file);
    return s;
  }
  s.mesh = read_mesh(p, s.solver);
  if (s.solver == "cloth") {
    read_cloth(p, s);
  } else if (p.has("motion")) {
    Reader m(p.at("motion"), p.key("motion"), file);
    s.motion_velocity = m.vec3("velocity", Vec3::Zero());
  }
  return s;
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
  if (r.has("coupling")) {
    Reader c(r.at("coupling"), "coupling", s.file);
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
  if (!r.has("participants")) r.fail("participants", "is required");
  const json& ps = r.at("participants");
  if (!ps.is_array() || ps.empty()) r.fail("participants", "must be a non-empty array");
  if (ps.size() > transport::kMaxParticipants)
    r.fail("participants", "lists " + std::to_string(ps.size()) + " participants, more than a session's " +
                               std::to_string(transport::kMaxParticipants) +
                               " (the shared-memory participant slots)");
  std::set<std::string> names;
  for (size_t i = 0; i < ps.size(); ++i) {
    s.participants.push_back(read_participant(ps[i], "participants[" + std::to_string(i) + "]", s.file));
    if (!names.insert(s.participants.back().name).second)
      r.fail("participants[" + std::to_string(i) + "].name", "'" + s.participants.back().name + "' is used twice");
  }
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
        if (p.solver == "sph") spacing = std::min(spacing, p.spacing);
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
