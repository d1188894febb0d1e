#pragma once
// Frame output that ParaView and Blender open (DESIGN.md §5): legacy VTK POLYDATA for particles and meshes,
// Wavefront OBJ for meshes, and a ParaView `.series` file per participant.
#include <filesystem>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "drench/geometry/vec.hpp"

namespace drench {

// Named per-point arrays written as VTK SCALARS (one double per point), e.g. {"speed", speeds}.
// A name must be non-empty and free of whitespace; each array has one value per point.
using PointScalars = std::vector<std::pair<std::string, std::span<const double>>>;

// Legacy VTK's BINARY is big-endian doubles and ints; ASCII writes the shortest text that reads back to the
// same double. Both keep full double precision.
enum class VtkEncoding { binary, ascii };

// Writes #P particles as legacy VTK (version 3.0) POLYDATA: POINTS (#P by 3 positions), one VERTICES cell
// per point, and POINT_DATA with VECTORS velocity (#P by 3) followed by the given SCALARS. Zero particles
// give a file with the same sections, all empty, which ParaView opens.
// The file appears complete or not at all (written beside it, then renamed).
// Throws std::invalid_argument when velocities or a scalar array has the wrong length or a bad name, and
// std::runtime_error naming the file when it cannot be created or written.
void write_particles_vtk(const std::filesystem::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars = {},
                         VtkEncoding encoding = VtkEncoding::binary);

// Writes a triangle mesh (#V by 3 vertices, #F by 3 zero-based indices) as legacy VTK POLYDATA with
// POLYGONS and optional per-vertex SCALARS, so ParaView can animate meshes through a `.series` file.
// Throws as write_particles_vtk; an index outside [0, #V) is std::invalid_argument.
void write_mesh_vtk(const std::filesystem::path& file, std::span<const Vec3> vertices,
                    std::span<const Tri> triangles, const PointScalars& scalars = {},
                    VtkEncoding encoding = VtkEncoding::binary);

// Writes a triangle mesh as Wavefront OBJ: #V `v x y z` lines (shortest round-trip decimal, so every
// double reads back exactly) and #F `f a b c` lines with one-based indices. Blender and ParaView open it.
// Throws as write_mesh_vtk.
void write_mesh_obj(const std::filesystem::path& file, std::span<const Vec3> vertices,
                    std::span<const Tri> triangles);

// What read_particles_vtk returns: #P positions, #P velocities (empty only when #P is 0 and the file has no
// velocity), and every one-component SCALARS array in file order.
struct ParticleFrame {
  std::vector<Vec3> positions;
  std::vector<Vec3> velocities;
  std::vector<std::pair<std::string, std::vector<double>>> scalars;
};

// Reads a legacy VTK POLYDATA particle file, ASCII or BINARY, float or double, as write_particles_vtk writes
// it (POINTS, optional VERTICES, POINT_DATA with VECTORS velocity and SCALARS). Throws std::runtime_error
// naming the file and the section on anything else: a bad header, counts that disagree, polygons or lines,
// unknown keywords, or a file that ends early.
ParticleFrame read_particles_vtk(const std::filesystem::path& file);

// The frames of one participant in `<frames_dir>/<participant>_<frame, 5 digits>.vtk` (and `.obj` for
// meshes), listed with their simulated times in `<frames_dir>/<participant>.vtk.series`, the JSON file
// ParaView opens as one animated source:
//   {"file-series-version": "1.0", "files": [{"name": "water_00010.vtk", "time": 0.01}, ...]}
// The series is rewritten (atomically) after every frame, so a run that dies still leaves a valid series
// of complete frames.
//
// Meshes are written twice: OBJ because DESIGN.md promises it and Blender imports it, and VTK POLYDATA
// because ParaView's OBJ reader reads one file and does not take part in `.series` animation, while its
// legacy VTK reader does. The series therefore lists only `.vtk` files, for meshes and particles alike.
class FrameSeries {
 public:
  struct Entry {
    int frame = 0;
    std::string name;  // file name relative to frames_dir
    double time = 0.0;
  };

  // Creates frames_dir if needed and removes a series file left there by an earlier run. The participant
  // name becomes part of file names: letters, digits, '_', '-' and '.' only (std::invalid_argument
  // otherwise). Throws std::runtime_error naming the directory when it cannot be created.
  FrameSeries(std::filesystem::path frames_dir, std::string participant);

  // Writes frame `frame` (>= 0) of a particle participant at simulated time `time` and lists it in the
  // series. Writing a frame number again replaces that frame; the series stays sorted by frame.
  void write_particles(int frame, double time, std::span<const Vec3> positions,
                       std::span<const Vec3> velocities, const PointScalars& scalars = {});

  // Writes frame `frame` of a mesh participant as both `.obj` and `.vtk`, and lists the `.vtk` in the series.
  void write_mesh(int frame, double time, std::span<const Vec3> vertices, std::span<const Tri> triangles,
                  const PointScalars& scalars = {});

  // `<frames_dir>/<participant>_<frame, 5 digits><extension>`, extension with its dot (".vtk").
  std::filesystem::path frame_file(int frame, std::string_view extension) const;
  const std::filesystem::path& series_file() const { return series_file_; }
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  void add(int frame, double time);
  void write_series() const;

  std::filesystem::path dir_;
  std::string participant_;
  std::filesystem::path series_file_;
  std::vector<Entry> entries_;  // sorted by frame
};

}  // namespace drench
