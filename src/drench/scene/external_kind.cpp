// The "external" solver kind: a solver the user brings. Only what the coupler and drench run need (its role
// and how to start it); its own settings are its business, so every other key is refused and drench
// estimates nothing for it.
#include "drench/scene/solver_kind.hpp"

namespace drench::scene {
namespace {

using nlohmann::json;

void read(Reader& p, ParticipantSpec& s) {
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
  for (const auto& [k, v] : s.raw.items())
    if (k != "name" && k != "solver" && k != "role" && k != "command")
      p.fail(p.key(k),
             "is not a key of an external participant (it has name, solver, role and command; "
             "its solver reads its own settings)");
}

ParticipantEstimate estimate(const Scene&, size_t, Geometry&) {
  return {};
}

}  // namespace

SolverKind external_kind() {
  return {"external", nullptr, read, estimate, nullptr};
}

}  // namespace drench::scene
