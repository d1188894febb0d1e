// drench: the command-line entry point.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"drench: leak-free coupling of particle fluids and cloth"};
  app.require_subcommand(1);

  std::vector<std::string> ccd_files;
  auto* ccd = app.add_subcommand("ccd-bench", "run the point-triangle CCD on query files with exact answers");
  ccd->add_option("files", ccd_files, "query files (CSV, 8 rows per query)")->required()->check(CLI::ExistingFile);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (*ccd) return drench::cli::ccd_bench(ccd_files);
  } catch (const std::exception& e) {
    std::cerr << "drench: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
