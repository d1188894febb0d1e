#pragma once
// The error measures of `drench study` (study.cpp): one run's frames against the reference run's, sampled at
// the run's frame times (the reference interpolated linearly in time between its nearest frames, exactly its
// own frame where the times coincide), and the observed order of convergence between settings.
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "drench/geometry/vec.hpp"
#include "drench/scene/scene.hpp"

namespace drench::cli {

// What one run's frames hold, frame by frame (times from the participants' .vtk.series files).
struct Track {
  struct Cloth {
    std::vector<double> times;              // #K frame times (s)
    std::vector<std::vector<Vec3>> frames;  // #K by #V vertex positions (the .obj frames)
    std::vector<double> masses;             // #V lumped node masses (areal density x area / 3), kg
  };
  struct Fluid {
    std::vector<double> times;   // #K frame times of frames with at least one particle
    std::vector<Vec3> centroid;  // #K mean particle positions (m)
    std::vector<double> front;   // #K largest advance along gravity over the particles, p . g/|g| (m)
  };
  std::map<std::string, Cloth> cloths;  // by participant name (solver "cloth")
  std::map<std::string, Fluid> fluids;  // by participant name (solver "sph")
};

// Reads the frames of run directory `dir` (dir/frames) of scene `s`. Throws std::runtime_error naming the
// file when a series or frame is missing or malformed.
Track load_track(const std::filesystem::path& dir, const scene::Scene& s);

// The reference's own scale: "sag" (m), the largest vertical displacement of any cloth vertex from its first
// frame over every frame, and "cloth_momentum_max" (kg m/s), the largest |cloth momentum| over the frames;
// null when the scene has no cloth.
nlohmann::json reference_scales(const Track& ref, const Vec3& gravity);

// The errors of `run` against `ref` (keys and units: measure_descriptions()), each the largest over the
// common frame times, plus "times_compared" and "t_max". A measure without a value (no cloth, no fluid, no
// common time) is null.
nlohmann::json compare_tracks(const Track& run, const Track& ref, const nlohmann::json& scales);

// {measure: {"compares": ..., "units": ...}} for every key compare_tracks writes.
nlohmann::json measure_descriptions();

// The observed order of convergence between successive settings of one varied number x (sorted ascending,
// #N >= 2): for each measure of `errors` (#N objects as compare_tracks writes), the #N-1 slopes
// log(e[k+1] / e[k]) / log(x[k+1] / x[k]); null where an error is missing, 0 or not finite.
nlohmann::json observed_order(const std::vector<double>& x, const std::vector<nlohmann::json>& errors);

}  // namespace drench::cli
