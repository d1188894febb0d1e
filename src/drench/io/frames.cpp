#include "drench/io/frames.hpp"

#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <system_error>

#include "drench/io/ply.hpp"
#include "drench/io/write_atomically.hpp"

namespace drench {
namespace {

namespace fs = std::filesystem;
using io_detail::write_atomically;

// ---- writing -------------------------------------------------------------------------------------------

// Shortest decimal that reads back to the same double (what %.17g guarantees, without the noise digits).
void append_real(std::string& s, double x) {
  std::array<char, 32> buf;
  const auto r = std::to_chars(buf.data(), buf.data() + buf.size(), x);
  s.append(buf.data(), r.ptr);
}

template <class T>
void append_big_endian(std::string& s, T x) {
  auto bytes = std::bit_cast<std::array<char, sizeof(T)>>(x);
  if constexpr (std::endian::native == std::endian::little) std::reverse(bytes.begin(), bytes.end());
  s.append(bytes.data(), bytes.size());
}

// One data block of a legacy VTK file: values in big-endian binary, or text with `per_line` values a line.
// A binary block ends with a newline, as VTK's own writer does; readers skip it as whitespace.
class VtkBlock {
 public:
  VtkBlock(VtkEncoding encoding, int per_line, std::size_t values)
      : binary_(encoding == VtkEncoding::binary), per_line_(per_line) {
    s_.reserve(values * (binary_ ? 8 : 24) + 1);
  }
  void real(double x) {
    if (binary_) {
      append_big_endian(s_, x);
    } else {
      append_real(s_, x);
      separate();
    }
  }
  void integer(std::int32_t i) {
    if (binary_) {
      append_big_endian(s_, i);
    } else {
      s_ += std::to_string(i);
      separate();
    }
  }
  void write_to(std::ostream& out) {
    if (binary_) s_ += '\n';
    out.write(s_.data(), static_cast<std::streamsize>(s_.size()));
  }

 private:
  void separate() { s_ += ++column_ % per_line_ == 0 ? '\n' : ' '; }

  bool binary_;
  int per_line_;
  int column_ = 0;
  std::string s_;
};

void write_vec3_block(std::ostream& out, VtkEncoding encoding, std::span<const Vec3> v) {
  VtkBlock b(encoding, 3, 3 * v.size());
  for (const Vec3& p : v)
    for (int c = 0; c < 3; ++c) b.real(p[c]);
  b.write_to(out);
}

void write_vtk_header(std::ostream& out, VtkEncoding encoding, const char* title,
                      const char* dataset = "POLYDATA") {
  out << "# vtk DataFile Version 3.0\n"
      << title << "\n"
      << (encoding == VtkEncoding::binary ? "BINARY" : "ASCII") << "\n"
      << "DATASET " << dataset << "\n";
}

void write_points(std::ostream& out, VtkEncoding encoding, std::span<const Vec3> points) {
  out << "POINTS " << points.size() << " double\n";
  write_vec3_block(out, encoding, points);
}

void write_scalars(std::ostream& out, VtkEncoding encoding, const PointScalars& scalars) {
  for (const auto& [name, values] : scalars) {
    out << "SCALARS " << name << " double 1\nLOOKUP_TABLE default\n";
    VtkBlock b(encoding, 1, values.size());
    for (double x : values) b.real(x);
    b.write_to(out);
  }
}

// Legacy VTK stores counts and indices as 32-bit ints; cells of `ints_per_item` ints must fit.
void check_vtk_size(const fs::path& file, std::size_t items, std::size_t ints_per_item, const char* what) {
  if (items > static_cast<std::size_t>(INT32_MAX) / ints_per_item)
    throw std::invalid_argument(file.string() + ": " + std::to_string(items) + " " + what +
                                " do not fit legacy VTK's 32-bit counts");
}

bool valid_array_name(const std::string& name) {
  if (name.empty()) return false;
  // VTK splits header lines at whitespace and decodes %XX in names.
  return std::all_of(name.begin(), name.end(), [](char c) { return c > ' ' && c < 127 && c != '%'; });
}

void check_scalars(const fs::path& file, std::size_t points, const PointScalars& scalars) {
  for (const auto& [name, values] : scalars) {
    if (!valid_array_name(name))
      throw std::invalid_argument(file.string() + ": scalar array name '" + name +
                                  "' must be non-empty printable ASCII without spaces or '%'");
    if (values.size() != points)
      throw std::invalid_argument(file.string() + ": scalar array '" + name + "' has " +
                                  std::to_string(values.size()) + " values for " + std::to_string(points) +
                                  " points");
  }
}

void check_ids(const fs::path& file, std::size_t points, ParticleIds ids) {
  if (ids.empty()) return;
  if (ids.size() != points)
    throw std::invalid_argument(file.string() + ": " + std::to_string(ids.size()) + " ids for " +
                                std::to_string(points) + " points");
  for (const std::uint64_t id : ids)
    if (id > static_cast<std::uint64_t>(INT32_MAX))
      throw std::invalid_argument(file.string() + ": particle id " + std::to_string(id) +
                                  " does not fit the files' 32-bit id array");
}

void check_triangles(const fs::path& file, std::size_t vertices, std::span<const Tri> triangles) {
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int i : triangles[t])
      if (i < 0 || static_cast<std::size_t>(i) >= vertices)
        throw std::invalid_argument(file.string() + ": triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(i) + ", outside [0, " + std::to_string(vertices) + ")");
}

}  // namespace

// ---- public API ----------------------------------------------------------------------------------------

void write_particles_vtk(const fs::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars, VtkEncoding encoding,
                         ParticleIds ids) {
  const std::size_t n = positions.size();
  if (velocities.size() != n)
    throw std::invalid_argument(file.string() + ": " + std::to_string(velocities.size()) +
                                " velocities for " + std::to_string(n) + " positions");
  check_scalars(file, n, scalars);
  check_ids(file, n, ids);
  check_vtk_size(file, n, 2, "particles");
  write_atomically(file, [&](std::ostream& out) {
    write_vtk_header(out, encoding, "drench particles", "UNSTRUCTURED_GRID");
    write_points(out, encoding, positions);
    out << "CELLS " << n << " " << 2 * n << "\n";
    VtkBlock cells(encoding, 2, 2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      cells.integer(1);
      cells.integer(static_cast<std::int32_t>(i));
    }
    cells.write_to(out);
    out << "CELL_TYPES " << n << "\n";
    VtkBlock types(encoding, 1, n);
    for (std::size_t i = 0; i < n; ++i) types.integer(1);  // VTK_VERTEX
    types.write_to(out);
    out << "POINT_DATA " << n << "\nVECTORS velocity double\n";
    write_vec3_block(out, encoding, velocities);
    if (!ids.empty()) {
      out << "SCALARS id int 1\nLOOKUP_TABLE default\n";
      VtkBlock b(encoding, 1, n);
      for (const std::uint64_t id : ids) b.integer(static_cast<std::int32_t>(id));
      b.write_to(out);
    }
    write_scalars(out, encoding, scalars);
  });
}

void write_mesh_vtk(const fs::path& file, std::span<const Vec3> vertices, std::span<const Tri> triangles,
                    const PointScalars& scalars, VtkEncoding encoding) {
  check_triangles(file, vertices.size(), triangles);
  check_scalars(file, vertices.size(), scalars);
  check_vtk_size(file, vertices.size(), 1, "vertices");
  check_vtk_size(file, triangles.size(), 4, "triangles");
  write_atomically(file, [&](std::ostream& out) {
    write_vtk_header(out, encoding, "drench mesh");
    write_points(out, encoding, vertices);
    out << "POLYGONS " << triangles.size() << " " << 4 * triangles.size() << "\n";
    VtkBlock cells(encoding, 4, 4 * triangles.size());
    for (const Tri& t : triangles) {
      cells.integer(3);
      for (int i : t) cells.integer(i);
    }
    cells.write_to(out);
    if (!scalars.empty()) {
      out << "POINT_DATA " << vertices.size() << "\n";
      write_scalars(out, encoding, scalars);
    }
  });
}

void write_mesh_obj(const fs::path& file, std::span<const Vec3> vertices, std::span<const Tri> triangles) {
  check_triangles(file, vertices.size(), triangles);
  write_atomically(file, [&](std::ostream& out) {
    std::string s;
    s.reserve(vertices.size() * 64 + triangles.size() * 24 + 64);
    s += "# drench mesh: " + std::to_string(vertices.size()) + " vertices, " +
         std::to_string(triangles.size()) + " triangles\n";
    for (const Vec3& v : vertices) {
      s += 'v';
      for (int c = 0; c < 3; ++c) {
        s += ' ';
        append_real(s, v[c]);
      }
      s += '\n';
    }
    for (const Tri& t : triangles)
      s += "f " + std::to_string(t[0] + 1) + " " + std::to_string(t[1] + 1) + " " + std::to_string(t[2] + 1) +
           "\n";
    out.write(s.data(), static_cast<std::streamsize>(s.size()));
  });
}

ParticleFrame read_particles(const fs::path& file) {
  std::string e = file.extension().string();
  for (char& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (e == ".vtk") return read_particles_vtk(file);
  if (e == ".ply") return read_particles_ply(file);
  throw std::runtime_error("particle file " + file.string() + ": unknown extension '" + e +
                           "' (expected .vtk or .ply)");
}

// ---- series files --------------------------------------------------------------------------------------

std::vector<FrameSeries::Entry> read_series(const fs::path& series_file) {
  std::ifstream in(series_file);
  if (!in) throw std::runtime_error(series_file.string() + ": cannot open the series file");
  std::vector<FrameSeries::Entry> out;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    for (const auto& e : j.at("files"))
      out.push_back({-1, e.at("name").get<std::string>(), e.at("time").get<double>()});
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error(series_file.string() + ": malformed series file: " + e.what());
  }
  return out;
}

void write_series(const fs::path& series_file, const std::vector<FrameSeries::Entry>& entries) {
  nlohmann::ordered_json files = nlohmann::ordered_json::array();
  for (const FrameSeries::Entry& e : entries) files.push_back({{"name", e.name}, {"time", e.time}});
  const nlohmann::ordered_json series = {{"file-series-version", "1.0"}, {"files", std::move(files)}};
  const std::string text = series.dump(2) + "\n";
  write_atomically(series_file, [&](std::ostream& out) { out << text; });
}

// ---- FrameSeries ---------------------------------------------------------------------------------------

FrameSeries::FrameSeries(fs::path frames_dir, std::string participant, ParticleFormat particles)
    : dir_(std::move(frames_dir)), participant_(std::move(participant)), particles_(particles) {
  const bool ok = !participant_.empty() && std::all_of(participant_.begin(), participant_.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
  if (!ok)
    throw std::invalid_argument("participant name '" + participant_ +
                                "' cannot name frame files (use letters, digits, '_', '-', '.')");
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw std::runtime_error(dir_.string() + ": cannot create directory: " + ec.message());
  // A stale series would list another run's frames.
  fs::remove(dir_ / (participant_ + ".vtk.series"), ec);
  fs::remove(dir_ / (participant_ + ".ply.series"), ec);
  series_file_ = dir_ / (participant_ + (particles_ == ParticleFormat::ply ? ".ply.series" : ".vtk.series"));
}

fs::path FrameSeries::frame_file(int frame, std::string_view extension) const {
  std::array<char, 16> number;
  std::snprintf(number.data(), number.size(), "%05d", frame);
  return dir_ / (participant_ + "_" + number.data() + std::string(extension));
}

void FrameSeries::write_particles(int frame, double time, std::span<const Vec3> positions,
                                  std::span<const Vec3> velocities, const PointScalars& scalars,
                                  ParticleIds ids) {
  if (frame < 0 || !std::isfinite(time))
    throw std::invalid_argument(participant_ + ": frame " + std::to_string(frame) + " at time " +
                                std::to_string(time) + " (frames are >= 0, times finite)");
  if (particles_ != ParticleFormat::ply)
    write_particles_vtk(frame_file(frame, ".vtk"), positions, velocities, scalars, VtkEncoding::binary, ids);
  if (particles_ != ParticleFormat::vtk)
    write_particles_ply(frame_file(frame, ".ply"), positions, velocities, scalars, ids);
  add(frame, time);
}

void FrameSeries::write_mesh(int frame, double time, std::span<const Vec3> vertices,
                             std::span<const Tri> triangles, const PointScalars& scalars) {
  if (frame < 0 || !std::isfinite(time))
    throw std::invalid_argument(participant_ + ": frame " + std::to_string(frame) + " at time " +
                                std::to_string(time) + " (frames are >= 0, times finite)");
  write_mesh_obj(frame_file(frame, ".obj"), vertices, triangles);
  write_mesh_vtk(frame_file(frame, ".vtk"), vertices, triangles, scalars);
  mesh_ = true;
  series_file_ = dir_ / (participant_ + ".vtk.series");
  add(frame, time);
}

void FrameSeries::add(int frame, double time) {
  auto it = std::lower_bound(entries_.begin(), entries_.end(), frame,
                             [](const Entry& e, int f) { return e.frame < f; });
  const bool vtk = mesh_ || particles_ != ParticleFormat::ply;
  Entry e{frame, frame_file(frame, vtk ? ".vtk" : ".ply").filename().string(), time};
  if (it != entries_.end() && it->frame == frame)
    *it = std::move(e);
  else
    entries_.insert(it, std::move(e));
  if (vtk) write_series(dir_ / (participant_ + ".vtk.series"), ".vtk");
  if (!mesh_ && particles_ != ParticleFormat::vtk)
    write_series(dir_ / (participant_ + ".ply.series"), ".ply");
}

void FrameSeries::write_series(const fs::path& file, std::string_view extension) const {
  std::vector<Entry> listed = entries_;
  for (Entry& e : listed) e.name = frame_file(e.frame, extension).filename().string();
  drench::write_series(file, listed);
}

}  // namespace drench
