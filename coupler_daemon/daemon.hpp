#pragma once
// drench-coupler: owns one session. Waits for the participants its scene names, runs the windows in
// lockstep (announce, gather every state, couple, scatter the corrections of touched points), counts
// leaks with the independent verifier, and writes its part of summary.json.
#include <filesystem>
#include <string>
#include <vector>

namespace drench::daemon {

struct Options {
  std::filesystem::path scene;
  std::vector<std::string> overrides;  // --set key.path=value
  std::string uri;                     // shm://SESSION or dds://DOMAIN/SESSION
  std::filesystem::path summary;       // where to write the coupler's summary (JSON); empty = none
  std::filesystem::path progress;      // rewritten about 5 times a second: {"window", "windows", "t", "leaks"}
  bool verify = true;
  int join_timeout_ms = 0, window_timeout_ms = 0, heartbeat_ms = 0;  // 0 = the scene's runtime values
  bool quiet = false;
  int parent_pid = 0;  // > 0: end the session (exit 3) once the parent is no longer this process (drench run)
};

// Exit codes: 0 done; 2 bad input (scene, options, a participant's data); 3 a peer died, stopped
// answering or never joined, or the parent named by parent_pid is gone; 4 interrupted (SIGINT / SIGTERM);
// 5 internal error.
int run(const Options& o);

}  // namespace drench::daemon
