#pragma once
// Child processes of the drench CLI (`drench run` starts the daemon and the adapters, `drench study` starts
// one `drench run` per setting): each with its output in a log file, its own process group, and SIGTERM
// when the launcher dies.
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace drench::cli {

// The folder of the running drench binary (build/bin in the build tree), "." when it cannot be read.
std::filesystem::path own_bin_dir();

// One child process with its output in a log file.
struct Process {
  std::string label;  // "drench-coupler", "participant 'water' (drench-sph)"
  std::filesystem::path log;
  pid_t pid = -1;
  std::optional<int> status;  // exit code, or 128 + signal
  std::string name = {};      // what summary.json calls it: "drench-coupler", a participant's name

  // Starts argv (argv[0] a path). Children get their own process group, so a terminal's Ctrl-C reaches only
  // the launcher, which then stops them in order. Each child also gets SIGTERM when the launcher dies
  // (PR_SET_PDEATHSIG). `env`: NAME=value entries the child gets on top of the launcher's environment
  // (they replace its own). Throws std::runtime_error naming argv[0] when it cannot be started.
  void start(const std::vector<std::string>& argv, const std::vector<std::string>& env = {});
  // True once the child has ended (status set); never blocks.
  bool poll();
  void signal(int sig) const;
  // SIGTERM, and SIGCONT so that a stopped child acts on it now (it waited for the SIGKILL after the grace).
  void terminate() const;
  // The last `lines` lines of the log, indented.
  std::string tail(size_t lines) const;

 private:
  [[noreturn]] void exec_child(char* const* args, char* const* envp, pid_t launcher, int report) const;
};

// Stops every child still running: SIGTERM, then SIGKILL after `grace`.
void stop_all(std::vector<Process>& ps, std::chrono::milliseconds grace);

}  // namespace drench::cli
