// Child processes of the drench CLI (process.hpp), moved here from run.cpp so that `drench run` and
// `drench study` start their children the same way.
#include "process.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string_view>
#include <thread>

extern char** environ;

namespace drench::cli {

namespace fs = std::filesystem;

fs::path own_bin_dir() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return ec ? fs::path(".") : exe.parent_path();
}

// fork + exec rather than posix_spawn, which cannot set PR_SET_PDEATHSIG; a CLOEXEC pipe brings exec's
// errno back.
void Process::start(const std::vector<std::string>& argv, const std::vector<std::string>& env) {
  std::vector<char*> args;
  for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  std::vector<char*> envp;
  for (char** e = environ; *e; ++e) {
    const std::string_view entry = *e;
    bool replaced = false;
    for (const auto& x : env) replaced |= entry.substr(0, entry.find('=') + 1) == x.substr(0, x.find('=') + 1);
    if (!replaced) envp.push_back(*e);
  }
  for (const auto& x : env) envp.push_back(const_cast<char*>(x.c_str()));
  envp.push_back(nullptr);
  int report[2];
  if (pipe2(report, O_CLOEXEC) != 0)
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(errno));
  const pid_t launcher = getpid();
  pid = fork();
  if (pid == 0) exec_child(args.data(), envp.data(), launcher, report[1]);  // never returns
  const int fork_errno = errno;
  close(report[1]);
  int child_errno = 0;
  const ssize_t got = pid < 0 ? 0 : read(report[0], &child_errno, sizeof child_errno);
  close(report[0]);
  if (pid < 0) throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(fork_errno));
  if (got == sizeof child_errno) {
    waitpid(pid, nullptr, 0);
    pid = -1;
    throw std::runtime_error("cannot start " + argv[0] + ": " + std::strerror(child_errno));
  }
}

// Between fork and exec: async-signal-safe calls only.
void Process::exec_child(char* const* args, char* const* envp, pid_t launcher, int report) const {
  // The launcher's own handler would swallow a SIGTERM that comes before exec: the default kills.
  ::signal(SIGINT, SIG_DFL);
  ::signal(SIGTERM, SIG_DFL);
  setpgid(0, 0);
  prctl(PR_SET_PDEATHSIG, SIGTERM);
  if (getppid() != launcher) _exit(128 + SIGTERM);  // the launcher died before prctl took effect
  const int in = open("/dev/null", O_RDONLY), out = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (in < 0 || out < 0 || dup2(in, 0) < 0 || dup2(out, 1) < 0 || dup2(out, 2) < 0) {
    const int e = errno;
    (void)!write(report, &e, sizeof e);
    _exit(127);
  }
  if (in > 2) close(in);
  if (out > 2) close(out);
  execve(args[0], args, envp);
  const int e = errno;
  (void)!write(report, &e, sizeof e);
  _exit(127);
}

bool Process::poll() {
  if (status) return true;
  if (pid <= 0) return true;  // never started: nothing to wait for (waitpid(-1) would reap another child)
  int st = 0;
  if (waitpid(pid, &st, WNOHANG) == pid) status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return status.has_value();
}

void Process::signal(int sig) const {
  if (!status && pid > 0) kill(pid, sig);
}

void Process::terminate() const {
  signal(SIGTERM);
  signal(SIGCONT);
}

std::string Process::tail(size_t lines) const {
  std::ifstream in(log);
  std::vector<std::string> all;
  for (std::string l; std::getline(in, l);) all.push_back(l);
  std::string out;
  for (size_t i = all.size() > lines ? all.size() - lines : 0; i < all.size(); ++i)
    out += "    " + all[i] + "\n";
  return out;
}

void stop_all(std::vector<Process>& ps, std::chrono::milliseconds grace) {
  for (auto& p : ps) p.terminate();
  const auto start = std::chrono::steady_clock::now();
  for (;;) {
    bool running = false;
    for (auto& p : ps) running |= !p.poll();
    if (!running) return;
    if (std::chrono::steady_clock::now() - start > grace) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  for (auto& p : ps) p.signal(SIGKILL);
  for (auto& p : ps)
    while (!p.poll()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
}

}  // namespace drench::cli
