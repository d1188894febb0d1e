#include "adapter_support.hpp"

#include <drench/drench.h>
#include <drench/participant.hpp>
#include <cstdlib>
#include <fstream>
#include <iostream>

namespace drench::adapter {

int run_adapter(int argc, char** argv, const std::string& solver, const std::function<void(Context&)>& body) {
  const std::string program = "drench-" + solver;
  CLI::App app{program + ": a reference adapter (joins a drench session as one participant)"};
  // The version it was built with, and the library's it runs with (they differ only in a broken install).
  app.set_version_flag("--version", program + " " DRENCH_VERSION_STRING " (libdrench " + drench_version() + ")");
  std::string scene_file, participant, uri, out;
  std::vector<std::string> overrides;
  app.add_option("scene", scene_file, "scene file (JSON)")->required()->check(CLI::ExistingFile);
  app.add_option("--participant", participant, "this participant's name in the scene")->required();
  app.add_option("--uri", uri, "transport URI (default: $DRENCH_TRANSPORT, else shm://<scene name>)");
  app.add_option("--set", overrides, "override a scene key: key.path=value (repeatable)")
      ->allow_extra_args(false);
  app.add_option("--out", out, "output directory: frames/ and solvers/<name>.json");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  const std::string who = program + " (" + participant + ")";
  Context ctx;
  try {
    ctx.scene = scene::load_scene(scene_file, overrides);
    ctx.spec = ctx.scene.find(participant);
    if (!ctx.spec) throw scene::SceneError(scene_file + ": no participant named '" + participant + "'");
    if (ctx.spec->solver != solver)
      throw scene::SceneError(scene_file + ": participant '" + participant + "' has solver '" + ctx.spec->solver +
                              "', not '" + solver + "'");
  } catch (const scene::SceneError& e) {
    std::cerr << who << ": " << e.what() << "\n";
    return 2;
  }
  // Deadlines: the scene's runtime block, as the daemon's, unless the environment says otherwise (drench run
  // sets the same values; a user who starts an adapter by hand gets the scene's without setting any).
  const scene::RuntimeSpec& rt = ctx.scene.runtime;
  for (const auto& [name, ms] : {std::pair{"DRENCH_JOIN_TIMEOUT_MS", rt.join_timeout_ms},
                                 std::pair{"DRENCH_WINDOW_TIMEOUT_MS", rt.window_timeout_ms},
                                 std::pair{"DRENCH_HEARTBEAT_MS", rt.heartbeat_ms}})
    setenv(name, std::to_string(ms).c_str(), 0);
  ctx.uri = uri;
  if (ctx.uri.empty()) {
    const char* env = std::getenv("DRENCH_TRANSPORT");
    ctx.uri = env && *env ? env : "shm://" + ctx.scene.name;
  }
  if (!out.empty()) {
    ctx.out = out;
    ctx.frames = std::make_unique<FrameSeries>(ctx.out / "frames", participant);
  }
  const auto start = std::chrono::steady_clock::now();
  int code = 0;
  try {
    body(ctx);
  } catch (const drench::Error& e) {
    std::cerr << who << ": " << e.what() << "\n";
    code = e.peer().empty() ? 2 : 3;
  } catch (const scene::SceneError& e) {
    std::cerr << who << ": " << e.what() << "\n";
    code = 2;
  } catch (const std::exception& e) {
    std::cerr << who << ": internal error: " << e.what() << "\n";
    code = 5;
  }
  ctx.summary["seconds_total"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ctx.summary["exit_code"] = code;
  if (!ctx.out.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(ctx.out / "solvers", ec);
    std::ofstream(ctx.out / "solvers" / (participant + ".json")) << ctx.summary.dump(2) << "\n";
  }
  return code;
}

}  // namespace drench::adapter
