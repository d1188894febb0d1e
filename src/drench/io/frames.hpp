#pragma once
// Frame output that ParaView and Blender open (DESIGN.md §5, docs/formats.md): legacy VTK for particles
// (UNSTRUCTURED_GRID) and meshes (POLYDATA), PLY particles, Wavefront OBJ meshes, a `.series` per
// participant.
#include <cstdint>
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

// Particle ids as the frames write them: #P integers, the same for the same particle in every frame of a
// run (the SPH solver's ids, which follow its particles through reorders, emission and removal). Files
// store them as 32-bit ints (what VTK, ParaView, meshio and Blender all read); an id above 2^31 - 1 is
// std::invalid_argument.
using ParticleIds = std::span<const std::uint64_t>;

// Writes #P particles as legacy VTK (version 3.0) UNSTRUCTURED_GRID: POINTS (#P by 3 positions), one vertex
// cell per point (CELLS, CELL_TYPES 1: what ParaView, VTK, meshio and splashsurf all read), and POINT_DATA
// with VECTORS velocity (#P by 3), then SCALARS id int (when ids are given), then the given SCALARS. Zero
// particles give a file with the same sections, all empty, which ParaView opens. The file appears complete or
// not at all (written beside it, then renamed). Throws std::invalid_argument when velocities, ids or a scalar
// array has the wrong length or a bad name, and std::runtime_error naming the file when it cannot be created
// or written.
void write_particles_vtk(const std::filesystem::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars = {},
                         VtkEncoding encoding = VtkEncoding::binary, ParticleIds ids = {});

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

// What read_particles_vtk and read_particles_ply return: #P positions, #P velocities (empty when the file
// has no velocity array), #P ids (empty when it has no integer `id` array), and every other one-component
// array in file order.
struct ParticleFrame {
  std::vector<Vec3> positions;
  std::vector<Vec3> velocities;
  std::vector<std::int64_t> ids;
  std::vector<std::pair<std::string, std::vector<double>>> scalars;
};

// Reads a legacy VTK particle file (vtk_read.cpp) as drench, VTK 9, ParaView and SPlisHSPlasH write them:
// format versions up to 4.2 and 5.1 (cells as OFFSETS/CONNECTIVITY), DATASET POLYDATA (POINTS, optional
// VERTICES) or UNSTRUCTURED_GRID (POINTS, CELLS, CELL_TYPES of vertex cells), ASCII or BINARY, any numeric
// type; POINT_DATA as SCALARS, VECTORS, NORMALS or FIELD arrays (velocity: a 3-component array named
// `velocity`, optional; id: an integer array named `id`, optional), METADATA skipped, CELL_DATA and the
// dataset's FIELD read and dropped. Throws std::runtime_error naming the file and the section on anything
// else: a bad header, counts that disagree, polygons, lines or non-vertex cells, unknown keywords, or a file
// that ends early.
ParticleFrame read_particles_vtk(const std::filesystem::path& file);

// read_particles_vtk for `.vtk`, read_particles_ply (ply.hpp) for `.ply` (any case); std::runtime_error
// naming the file for any other extension.
ParticleFrame read_particles(const std::filesystem::path& file);

// Which files a particle frame is written as (scene key output.particles): legacy VTK (ParaView), binary
// PLY (Blender, write_particles_ply in ply.hpp), or both.
enum class ParticleFormat { vtk, ply, both };

// The frames of one participant in `<frames_dir>/<participant>_<frame, 5 digits>.vtk` (and `.obj` for
// meshes, `.ply` for particles in ParticleFormat ply or both), listed with their simulated times in
// `<frames_dir>/<participant>.vtk.series`, the JSON file ParaView opens as one animated source:
//   {"file-series-version": "1.0", "files": [{"name": "water_00010.vtk", "time": 0.01}, ...]}
// PLY particle frames are listed the same way in `<participant>.ply.series` (for scripts and other tools:
// ParaView animates legacy VTK series, so only the `.vtk.series` is for ParaView).
// The series are rewritten (atomically) after every frame, so a run that dies still leaves a valid series
// of complete frames.
//
// Meshes are written twice: OBJ because DESIGN.md promises it and Blender imports it, and VTK POLYDATA
// because ParaView's OBJ reader reads one file and does not take part in `.series` animation, while its
// legacy VTK reader does. The `.vtk.series` therefore lists only `.vtk` files, for meshes and particles
// alike.
class FrameSeries {
 public:
  struct Entry {
    int frame = 0;
    std::string name;  // file name relative to frames_dir (the .vtk, or the .ply when only PLY is written)
    double time = 0.0;
  };

  // Creates frames_dir if needed and removes series files left there by an earlier run. The participant
  // name becomes part of file names: letters, digits, '_', '-' and '.' only (std::invalid_argument
  // otherwise). Throws std::runtime_error naming the directory when it cannot be created.
  FrameSeries(std::filesystem::path frames_dir, std::string participant,
              ParticleFormat particles = ParticleFormat::vtk);

  // Writes frame `frame` (>= 0) of a particle participant at simulated time `time` and lists it in the
  // series. Writing a frame number again replaces that frame; the series stays sorted by frame.
  void write_particles(int frame, double time, std::span<const Vec3> positions,
                       std::span<const Vec3> velocities, const PointScalars& scalars = {},
                       ParticleIds ids = {});

  // Writes frame `frame` of a mesh participant as both `.obj` and `.vtk`, and lists the `.vtk` in the series.
  void write_mesh(int frame, double time, std::span<const Vec3> vertices, std::span<const Tri> triangles,
                  const PointScalars& scalars = {});

  // `<frames_dir>/<participant>_<frame, 5 digits><extension>`, extension with its dot (".vtk").
  std::filesystem::path frame_file(int frame, std::string_view extension) const;
  // The series ParaView opens (the `.ply.series` when only PLY particle frames are written).
  const std::filesystem::path& series_file() const { return series_file_; }
  const std::vector<Entry>& entries() const { return entries_; }

 private:
  void add(int frame, double time);
  void write_series(const std::filesystem::path& file, std::string_view extension) const;

  std::filesystem::path dir_;
  std::string participant_;
  ParticleFormat particles_;
  bool mesh_ = false;  // write_mesh was called: the series lists .vtk only
  std::filesystem::path series_file_;
  std::vector<Entry> entries_;  // sorted by frame
};

// The entries of a `.series` file (what FrameSeries writes; ParaView's format), in file order, with frame
// -1. Throws std::runtime_error naming the file when it cannot be read or is not such a file.
std::vector<FrameSeries::Entry> read_series(const std::filesystem::path& series_file);

// Writes a `.series` file listing `entries` (names relative to the series file's folder), atomically.
void write_series(const std::filesystem::path& series_file, const std::vector<FrameSeries::Entry>& entries);

}  // namespace drench
