// drench-coupler: the coupling daemon (see daemon.hpp).
#include <CLI/CLI.hpp>
#include <iostream>

#include "daemon.hpp"
#include "drench/version.h"

int main(int argc, char** argv) {
  CLI::App app{"drench-coupler: runs the coupling of one session in its own process"};
  app.set_version_flag("--version", "drench-coupler " DRENCH_VERSION_STRING);
  drench::daemon::Options o;
  std::string scene, summary, transport = "shm", session;
  int domain = 0;
  app.add_option("scene", scene, "scene file (JSON)")->required()->check(CLI::ExistingFile);
  app.add_option("--set", o.overrides, "override a scene key: key.path=value (repeatable)")
      ->allow_extra_args(false);
  app.add_option("--transport", transport, "shm | dds")->check(CLI::IsMember({"shm", "dds"}))->capture_default_str();
  app.add_option("--session", session, "session name (default: the scene's name)");
  app.add_option("--domain", domain, "DDS domain id")->check(CLI::Range(0, 232))->capture_default_str();
  app.add_option("--uri", o.uri, "transport URI (shm://SESSION or dds://DOMAIN/SESSION); overrides the three above");
  app.add_option("--summary", summary, "write the coupler's summary (JSON) here");
  std::string progress;
  app.add_option("--progress", progress, "keep the run's progress (JSON) in this file");
  app.add_flag("--no-verify", [&](int64_t) { o.verify = false; }, "skip the independent leak verifier");
  app.add_option("--join-timeout-ms", o.join_timeout_ms, "wait this long for every participant")->check(CLI::PositiveNumber);
  app.add_option("--window-timeout-ms", o.window_timeout_ms, "a window's answer deadline")->check(CLI::PositiveNumber);
  app.add_option("--heartbeat-ms", o.heartbeat_ms, "a peer silent this long is dead")->check(CLI::PositiveNumber);
  app.add_flag("--quiet", o.quiet, "print errors only");
  app.add_option("--parent-pid", o.parent_pid,
                 "end the session when this process (the parent: drench run) exits")
      ->check(CLI::PositiveNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  o.scene = scene;
  o.summary = summary;
  o.progress = progress;
  if (o.uri.empty()) {
    if (session.empty()) session = std::filesystem::path(scene).stem().string();
    o.uri = transport == "shm" ? "shm://" + session : "dds://" + std::to_string(domain) + "/" + session;
  }
  return drench::daemon::run(o);
}
