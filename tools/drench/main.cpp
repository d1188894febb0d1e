// drench: the command-line entry point.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"drench: leak-free coupling of particle fluids and cloth"};
  app.require_subcommand(1);

  std::vector<std::string> ccd_files;
  auto* ccd = app.add_subcommand("ccd-bench", "run the point-triangle CCD on query files with exact answers");
  ccd->add_option("files", ccd_files, "query files (CSV, 8 rows per query)")
      ->required()
      ->check(CLI::ExistingFile);

  drench::cli::BenchCouplingOptions bc;
  auto* bench = app.add_subcommand("bench-coupling", "the coupling library alone on a synthetic scene");
  bench->add_option("--particles", bc.particles, "number of particles")->capture_default_str();
  bench->add_option("--faces", bc.faces, "cloth triangles (about)")->capture_default_str();
  bench
      ->add_option("--areal-density", bc.areal_density,
                   "cloth kg/m^2; 0 = kinematic sheet that only follows its prescribed motion")
      ->capture_default_str();
  bench->add_option("--thickness", bc.thickness, "cloth thickness h (m)")->capture_default_str();
  bench->add_option("--dt", bc.dt, "window length (s)")->capture_default_str();
  bench->add_option("--windows", bc.windows, "number of windows")->capture_default_str();
  bench->add_option("--ccd", bc.ccd, "always | auto | off")
      ->capture_default_str()
      ->check(CLI::IsMember({"always", "auto", "off"}));
  bench->add_option("--slip", bc.slip, "free | no-slip")
      ->capture_default_str()
      ->check(CLI::IsMember({"free", "no-slip"}));
  bench->add_option("--out", bc.out, "output directory (summary.json, frames/)");
  bench->add_option("--frame-every", bc.frame_every, "windows between frames")->capture_default_str();
  bench->add_flag("--json", bc.json, "print the summary as JSON");
  bench->add_flag("--row", bc.row, "print one Markdown table row (used by bench/coupling.sh)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (*ccd) return drench::cli::ccd_bench(ccd_files);
    if (*bench) return drench::cli::bench_coupling(bc);
  } catch (const std::exception& e) {
    std::cerr << "drench: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
