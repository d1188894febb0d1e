#pragma once
#include <string>
#include <vector>

namespace drench::cli {

int ccd_bench(const std::vector<std::string>& files);

struct BenchCouplingOptions {
  int particles = 15000;
  int faces = 6300;
  double areal_density = 0.0;  // kg/m^2 of the cloth; 0 = kinematic (prescribed motion only)
  double thickness = 0.001;
  double dt = 0.001;
  int windows = 200;
  std::string ccd = "always";
  std::string slip = "free";
  std::string out;
  int frame_every = 10;
  bool json = false;
  bool row = false;  // print one Markdown table row (for bench/)
};
int bench_coupling(const BenchCouplingOptions& options);

}  // namespace drench::cli
