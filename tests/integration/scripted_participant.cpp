// drench-test-participant: a scripted participant for the runtime tests, speaking the transport link
// directly so that it can also misbehave on purpose (bad declarations, NaN, hangs, self-kill).
//   --name N --uri U --role fluid|cloth|kinematic [--points N] [--grow G] [--seed S] [--record FILE]
//   [--version V] [--bad-triangle] [--nan-at K] [--inf-at K] [--wrong-count-at K] [--hang-at K]
//   [--freeze-at K] [--kill-self-at K] [--exit-at K [--exit-code C]] [--progress]
// --exit-at K: at the start of window K, exit with code C (default 3) without leaving the session, as a
// solver that gives up does.
// Exit: 0 done, 2 refused, 3 a peer failed or the session was aborted.
#include <signal.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>

#include "drench/transport/link.hpp"
#include "scripted.hpp"

using namespace drench;
namespace tr = drench::transport;

int main(int argc, char** argv) {
  std::string name, uri, role = "fluid", record, library;
  int points = 200, grow = 0, cells = 12;
  long version = tr::kProtocolVersion, nan_at = -1, inf_at = -1, wrong_count_at = -1, hang_at = -1, freeze_at = -1,
       kill_at = -1, exit_at = -1;
  int exit_code = 3;
  uint64_t seed = 1;
  bool bad_triangle = false, progress = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::cerr << "missing value for " << a << "\n";
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--name") name = next();
    else if (a == "--uri") uri = next();
    else if (a == "--role") role = next();
    else if (a == "--points") points = std::stoi(next());
    else if (a == "--cells") cells = std::stoi(next());
    else if (a == "--grow") grow = std::stoi(next());
    else if (a == "--seed") seed = std::stoull(next());
    else if (a == "--record") record = next();
    else if (a == "--version") version = std::stol(next());
    else if (a == "--library-version") library = next();  // MAJOR.MINOR.PATCH
    else if (a == "--bad-triangle") bad_triangle = true;
    else if (a == "--nan-at") nan_at = std::stol(next());
    else if (a == "--inf-at") inf_at = std::stol(next());
    else if (a == "--wrong-count-at") wrong_count_at = std::stol(next());
    else if (a == "--hang-at") hang_at = std::stol(next());
    else if (a == "--freeze-at") freeze_at = std::stol(next());
    else if (a == "--kill-self-at") kill_at = std::stol(next());
    else if (a == "--exit-at") exit_at = std::stol(next());
    else if (a == "--exit-code") exit_code = std::stoi(next());
    else if (a == "--progress") progress = true;
    else {
      std::cerr << "unknown option " << a << "\n";
      return 2;
    }
  }
  test::Scripted s = role == "fluid"   ? test::make_fluid(points, seed, grow)
                     : role == "cloth" ? test::make_cloth(cells)
                                       : test::make_plate();
  tr::Deadlines d;
  if (const char* e = std::getenv("DRENCH_WINDOW_TIMEOUT_MS")) d.window = std::chrono::milliseconds(std::atol(e));
  if (const char* e = std::getenv("DRENCH_JOIN_TIMEOUT_MS")) d.join = std::chrono::milliseconds(std::atol(e));
  std::ofstream rec;
  if (!record.empty()) rec.open(record, std::ios::binary);
  try {
    auto link = tr::make_participant_link(uri, d);
    tr::Declaration decl;
    decl.name = name;
    decl.role = s.role;
    decl.protocol_version = static_cast<uint32_t>(version);
    if (unsigned v[3]; !library.empty() && std::sscanf(library.c_str(), "%u.%u.%u", &v[0], &v[1], &v[2]) == 3)
      decl.library_version = tr::pack_version(v[0], v[1], v[2]);
    decl.points = s.x.size();
    for (const Tri& t : s.triangles) decl.triangles.push_back({t[0], t[1], t[2]});
    if (bad_triangle && !decl.triangles.empty()) decl.triangles[0][1] = static_cast<int32_t>(s.x.size() + 5);
    const tr::Welcome welcome = link->join(decl);
    std::vector<Vec3> x1;
    while (auto w = link->next_window()) {
      const long k = static_cast<long>(w->index);
      if (progress) std::fprintf(stderr, "%s: window %ld\n", name.c_str(), k);
      if (k == kill_at) raise(SIGKILL);
      if (k == exit_at) {
        std::fprintf(stderr, "%s: giving up at window %ld, exit code %d\n", name.c_str(), k, exit_code);
        std::exit(exit_code);
      }
      if (k == freeze_at) raise(SIGSTOP);
      if (k == hang_at)
        for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
      test::begin_window(s, w->index);
      test::candidate(s, w->dt, x1);
      const uint64_t n = s.x.size() - (k == wrong_count_at ? 1 : 0);
      tr::StateBuffers b = link->state(n);
      for (uint64_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a) {
          b.x0[3 * i + a] = s.x[i][a];
          b.x1[3 * i + a] = x1[i][a];
        }
      std::copy(s.w.begin(), s.w.begin() + n, b.inv_mass.begin());
      if (k == nan_at) b.x1[4] = std::nan("");
      if (k == inf_at) b.x0[2] = INFINITY;
      link->publish();
      const auto c = link->corrections();
      if (rec) {
        const uint64_t head[2] = {w->index, c.size()};
        rec.write(reinterpret_cast<const char*>(head), sizeof head);
        rec.write(reinterpret_cast<const char*>(c.data()), static_cast<std::streamsize>(c.size_bytes()));
      }
      test::apply(s, x1, c, w->dt);
    }
    link->leave();
    std::fprintf(stderr, "%s: done, %llu windows\n", name.c_str(), static_cast<unsigned long long>(welcome.windows));
    return 0;
  } catch (const tr::TransportError& e) {
    std::fprintf(stderr, "%s: %s\n", name.c_str(), e.what());
    return e.kind == tr::TransportError::Kind::refused || e.kind == tr::TransportError::Kind::bad_input ? 2 : 3;
  }
}
