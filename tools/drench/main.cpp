// drench: the command-line entry point.
#include <CLI/CLI.hpp>
#include <iostream>

#include "commands.hpp"
#include "drench/version.h"
#include "render.hpp"
#include "run.hpp"
#include "study.hpp"

int main(int argc, char** argv) {
  CLI::App app{"drench: leak-free coupling of particle fluids and cloth"};
  app.set_version_flag("--version", "drench " DRENCH_VERSION_STRING);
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
  bench->add_flag("--legacy", bc.legacy,
                  "run the coupler as it was at drench 3d045a7 (before-and-after figures)");

  drench::cli::ReconstructOptions ro;
  auto* rec = app.add_subcommand("reconstruct",
                                 "surface mesh of a particle file, contact-aware against a cloth (paper 4)");
  rec->add_option(
         "particles", ro.particles,
         "particle file (.vtk or .ply), or a sequence with {} for the frame number: 'frames/water_{}.vtk'")
      ->required();
  rec->add_option("-o,--output-file", ro.output, "surface mesh (.obj, .ply or .vtk); with {} for a sequence")
      ->required();
  rec->add_option("-r,--particle-radius", ro.particle_radius, "particle radius (m)")
      ->required()
      ->check(CLI::PositiveNumber);
  rec->add_option("-l,--smoothing-length", ro.smoothing_length,
                  "smoothing length in multiples of the radius; the kernel support is twice it")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  rec->add_option("-c,--cube-size", ro.cube_size, "marching-cubes cell edge in multiples of the radius")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  rec->add_option("-t,--surface-threshold", ro.surface_threshold,
                  "normalised density (1 in the bulk) at and below which particles add no radius, in [0, 1)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 0.999999));
  rec->add_option("--cloth", ro.cloth,
                  "cloth mesh (.obj) the surface must not cut; with {}: each frame's own");
  auto* delta = rec->add_option("--contact-delta", ro.contact_delta,
                                "delta (m): nodes this close to the cloth are reset; default half a cell");
  rec->add_flag("--no-contact", ro.no_contact, "plain reconstruction (the cloth only counts intersections)");
  rec->add_flag("--no-guarantee", ro.no_guarantee,
                "skip the exact check-and-repair pass after marching cubes (the paper's two steps only)");
  rec->add_flag("--dense", ro.dense,
                "field and marching cubes over the whole grid (the first implementation, to compare)");
  rec->add_flag("--json", ro.json, "print statistics as JSON");
  rec->add_option("--section-png", ro.section_png,
                  "also write a cross-section picture, plain | contact-aware");
  rec->add_option("--section-axis", ro.section_axis, "x | y | z: the section plane's normal")
      ->capture_default_str()
      ->check(CLI::IsMember({"x", "y", "z"}));
  rec->add_option("--section-at", ro.section_at, "the section plane's coordinate (m)")->capture_default_str();
  rec->add_option("--section-width", ro.section_width, "picture width of each panel (pixels)")
      ->capture_default_str()
      ->check(CLI::Range(16, 8192));

  std::string inter_a, inter_b;
  bool inter_json = false;
  auto* inter =
      app.add_subcommand("intersections", "number of intersecting triangle pairs between two meshes");
  inter->add_option("a", inter_a, "first mesh (.obj)")->required()->check(CLI::ExistingFile);
  inter->add_option("b", inter_b, "second mesh (.obj)")->required()->check(CLI::ExistingFile);
  inter->add_flag("--json", inter_json, "print a JSON object instead of the bare number");

  drench::cli::RunOptions run_opts;
  auto* run = app.add_subcommand("run", "run a coupled scene: drench-coupler plus one process per participant");
  run->add_option("scene", run_opts.scene, "scene file (JSON)")->required()->check(CLI::ExistingFile);
  run->add_option("--transport", run_opts.transport, "shm | dds")
      ->capture_default_str()
      ->check(CLI::IsMember({"shm", "dds"}));
  run->add_option("--out", run_opts.out, "output directory (default: the scene's output.dir)");
  run->add_option("--set", run_opts.overrides, "override a scene key: key.path=value (repeatable)")
      ->allow_extra_args(false);
  run->add_flag("--no-verify", [&](int64_t) { run_opts.verify = false; }, "skip the independent leak verifier");
  run->add_flag("--quiet", run_opts.quiet, "print errors only");

  drench::cli::RunOptions check_opts;
  auto* check = app.add_subcommand(
      "check", "drench run's validation alone: the scene, its meshes, the resource estimate");
  check->add_option("scene", check_opts.scene, "scene file (JSON)")->required()->check(CLI::ExistingFile);
  check->add_option("--set", check_opts.overrides, "override a scene key: key.path=value (repeatable)")
      ->allow_extra_args(false);

  drench::cli::RenderOptions render_opts;
  auto* render = app.add_subcommand("render", "a PNG picture of a frame of a run (particles by speed, cloth shaded)");
  render->add_option("dir", render_opts.dir, "the run's output directory (or its frames/)")->required();
  render->add_option("--frame", render_opts.frame, "frame number; -1 = the last complete frame")->capture_default_str();
  render->add_option("--view", render_opts.view, "side | top")
      ->capture_default_str()
      ->check(CLI::IsMember({"side", "top"}));
  render->add_option("-o,--output", render_opts.output, "the PNG file to write")->required();
  render->add_option("--width", render_opts.width, "pixels")->capture_default_str();
  render->add_option("--height", render_opts.height, "pixels")->capture_default_str();

  drench::cli::StudyOptions study_opts;
  auto* study = app.add_subcommand(
      "study", "a scene over a grid of settings against a reference: error against wall time");
  study->add_option("scene", study_opts.scene, "scene file (JSON)")->required()->check(CLI::ExistingFile);
  study
      ->add_option("--vary", study_opts.vary,
                   "key=v1,v2,...: a setting to vary (repeatable; the grid is every combination)")
      ->required();
  study->add_option("--reference", study_opts.reference,
                    "key=value: the reference run (repeatable; default: the smallest varied time.dt halved)");
  study->add_option("--set", study_opts.sets,
                    "override a scene key in every run: key.path=value (repeatable)");
  study->add_option("--out", study_opts.out, "output directory (default: the scene's output.dir/study)");
  study->add_option("--jobs", study_opts.jobs, "runs at the same time")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  study->add_flag("--quiet", study_opts.quiet, "print errors and the final table only");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    if (*run) return drench::cli::run_scene(run_opts);
    if (*check) return drench::cli::check_scene(check_opts);
    if (*render) return drench::cli::render_command(render_opts);
    if (*study) return drench::cli::study(study_opts);
    if (*ccd) return drench::cli::ccd_bench(ccd_files);
    if (*bench) return drench::cli::bench_coupling(bc);
    if (*rec) {
      ro.contact_delta_set = delta->count() > 0;
      return drench::cli::reconstruct(ro);
    }
    if (*inter) return drench::cli::intersections(inter_a, inter_b, inter_json);
  } catch (const drench::cli::BadInput& e) {
    std::cerr << "drench: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "drench: internal error: " << e.what() << "\n";
    return 5;
  }
  return 0;
}
