// drench-solverdummy-cpp NAME [URI]: the smallest fluid participant. 100 particles fall under gravity;
// drench-coupler keeps them from passing through whatever mesh the scene puts below.
// Builds as C++17 or later (see README.md, "Install and use from your own project").
#include <algorithm>
#include <drench/participant.hpp>
#include <iostream>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  const std::string name = argc > 1 ? argv[1] : "water", uri = argc > 2 ? argv[2] : "";
  if (name == "--version") {
    std::cout << "drench-solverdummy-cpp, built with drench " DRENCH_VERSION_STRING ", running libdrench "
              << drench::version() << "\n";
    return 0;
  }
  const size_t n = 100;
  std::vector<double> x, v(3 * n, 0.0), inv_mass(n, 1.0 / 0.001);  // 1 g particles
  for (size_t i = 0; i < n; ++i) x.insert(x.end(), {0.01 * (i % 10) - 0.045, 0.02, 0.01 * (i / 10) - 0.045});
  try {
    drench::Participant p(name, uri);
    p.declare(drench::Role::fluid, n, inv_mass);
    while (auto w = p.next_window()) {
      drench::State s = p.state(n);  // written in place: no copy on shared memory
      for (size_t i = 0; i < 3 * n; ++i) {
        if (i % 3 == 1) v[i] -= 9.81 * w->dt;  // the "solver": gravity, explicit Euler
        s.x0[i] = x[i];
        x[i] += w->dt * v[i];
        s.x1[i] = x[i];
      }
      p.advance(x, v);  // blocks; touched particles get x = x0 + dt v' and v = v'
    }
    p.finalize();
    double lowest = x[1];
    for (size_t i = 1; i < 3 * n; i += 3) lowest = std::min(lowest, x[i]);
    std::cout << name << ": done, lowest particle at y = " << lowest << "\n";
  } catch (const drench::Error& e) {
    std::cerr << name << ": " << e.what() << "\n";
    return 3;
  }
}
