#pragma once
// drench run (run.cpp): one command runs a coupled scene end to end.
#include <string>
#include <vector>

namespace drench::cli {

struct RunOptions {
  std::string scene;
  std::string transport = "shm";       // shm | dds
  std::string out;                     // default: the scene's output.dir
  std::vector<std::string> overrides;  // --set key.path=value
  bool verify = true;                  // --no-verify skips the independent leak verifier
  bool quiet = false;
};

// Exit codes: 0 done; 2 bad input (nothing was started, or a child refused it); 1 a child failed (named on
// stderr); 3 a coupler that did not end after every participant had; 5 drench's own failure (a child that
// cannot be started); 130 interrupted (Ctrl-C / SIGTERM: every child stopped, frames written so far kept).
// Once the output directory exists, DIR/summary.json is written however the run ends: "status" ok | failed |
// interrupted, "failure" {participant, exit_code, reason, log} when failed (docs/running.md).
int run_scene(const RunOptions& o);
// drench check: run_scene's validation alone (scene, meshes, resource estimate); prints the estimate.
// 0 valid, 2 refused.
int check_scene(const RunOptions& o);

}  // namespace drench::cli
