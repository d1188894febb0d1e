#pragma once
#include <stdexcept>
#include <string>
#include <vector>

namespace drench::cli {

// Input that is not what it should be (a file the user named, an option): the command exits 2 with its
// message. Any other exception reaching main is an internal error: exit 5 (DESIGN: exit codes).
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Runs f (reading or writing a file the user named, checking options) and reports what it throws as
// BadInput, so that a bad file is told apart from a failure of drench itself.
template <class F>
decltype(auto) as_input(F&& f) {
  try {
    return f();
  } catch (const BadInput&) {
    throw;
  } catch (const std::exception& e) {
    throw BadInput(e.what());
  }
}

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
  bool legacy = false;  // the coupler as of drench 3d045a7 (legacy_coupler.hpp), for comparison
};
int bench_coupling(const BenchCouplingOptions& options);

// drench reconstruct (reconstruct.cpp): option names and units after splashsurf.
struct ReconstructOptions {
  std::string particles;           // .vtk or .ply; with `{}`: a frame sequence (io/frame_pattern.hpp)
  std::string output;              // .obj, .ply or .vtk; with `{}` when particles has one
  double particle_radius = 0.0;    // -r (m)
  double smoothing_length = 2.0;   // -l (× r); kernel support 2 l r
  double cube_size = 1.0;          // -c (× r)
  double surface_threshold = 0.0;  // -t
  std::string cloth;               // --cloth MESH.obj
  double contact_delta = -1.0;     // --contact-delta (m); < 0: half a cell
  bool contact_delta_set = false;
  bool no_contact = false;
  bool no_guarantee = false;
  bool dense = false;  // --dense: the dense-grid field and marching cubes (for comparison)
  bool json = false;
  std::string section_png;  // plain against contact-aware cross-section picture
  std::string section_axis = "z";
  double section_at = 0.0;
  int section_width = 480;
};
int reconstruct(const ReconstructOptions& options);

// drench intersections (intersections.cpp): intersecting triangle pairs between two OBJ meshes.
int intersections(const std::string& a, const std::string& b, bool json);

}  // namespace drench::cli
