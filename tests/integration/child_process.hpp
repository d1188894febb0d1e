#pragma once
// Child processes for the integration tests: spawn with output to a log file, wait with a deadline,
// kill; and a watchdog that kills every child and fails the test process when a test hangs.
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace drench::test {

inline const std::string kBin = DRENCH_BIN_DIR;  // the drench binaries under test

inline std::mutex& child_registry_mutex() {
  static std::mutex m;
  return m;
}
inline std::vector<pid_t>& child_registry() {
  static std::vector<pid_t> pids;
  return pids;
}

class Child {
 public:
  Child(const std::vector<std::string>& argv, const std::filesystem::path& log,
        const std::vector<std::string>& env = {})
      : log_(log) {
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      for (const auto& e : env) putenv(const_cast<char*>(e.c_str()));
      execv(args[0], args.data());
      std::perror("execv");
      _exit(127);
    }
    std::lock_guard lock(child_registry_mutex());
    child_registry().push_back(pid_);
  }
  ~Child() {
    if (!status_) {
      kill(pid_, SIGKILL);
      wait_for(std::chrono::seconds(5));
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  pid_t pid() const { return pid_; }
  // The exit code (or 128 + signal), or nullopt if the child still runs after `timeout`.
  std::optional<int> wait_for(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (!status_) {
      int st = 0;
      const pid_t r = waitpid(pid_, &st, WNOHANG);
      if (r == pid_) {
        status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        std::lock_guard lock(child_registry_mutex());
        std::erase(child_registry(), pid_);
        break;
      }
      if (std::chrono::steady_clock::now() > end) return std::nullopt;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return status_;
  }
  void signal(int sig) const { kill(pid_, sig); }
  std::string log() const {
    std::ifstream in(log_);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  // Waits until the log contains `text` (true) or `timeout` passes (false).
  bool wait_for_log(const std::string& text, std::chrono::milliseconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (log().find(text) != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
  std::optional<int> status_;
};

// Kills every child and ends the test process with a message when a test runs past `limit`.
class Watchdog {
 public:
  explicit Watchdog(std::chrono::seconds limit, std::string what) : what_(std::move(what)) {
    thread_ = std::thread([this, limit] {
      std::unique_lock lock(m_);
      if (!cv_.wait_for(lock, limit, [this] { return done_; })) {
        std::fprintf(stderr, "watchdog: '%s' still running after %lld s: killing its processes\n", what_.c_str(),
                     static_cast<long long>(limit.count()));
        {
          std::lock_guard l(child_registry_mutex());
          for (pid_t p : child_registry()) kill(p, SIGKILL);
        }
        std::fflush(stderr);
        _exit(1);
      }
    });
  }
  ~Watchdog() {
    {
      std::lock_guard lock(m_);
      done_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }

 private:
  std::string what_;
  std::mutex m_;
  std::condition_variable cv_;
  bool done_ = false;
  std::thread thread_;
};

// Segments of a session left in /dev/shm.
inline std::vector<std::string> leftover_segments(const std::string& session) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::directory_iterator("/dev/shm")) {
    const std::string n = e.path().filename().string();
    if (n == "drench." + session || n.rfind("drench." + session + ".", 0) == 0) out.push_back(n);
  }
  return out;
}

}  // namespace drench::test
