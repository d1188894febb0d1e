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

namespace drench {
namespace {

namespace fs = std::filesystem;

// ---- writing -------------------------------------------------------------------------------------------

// Writes `file` through `fill(std::ostream&)` into a sibling temporary that is renamed over `file` once it is
// complete, so a reader (ParaView reloading, a crashed run's leftovers) never sees half a file.
template <class Fill>
void write_atomically(const fs::path& file, Fill&& fill) {
  fs::path tmp = file;
  tmp += ".tmp";
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) {
    const int err = errno;
    throw std::runtime_error(file.string() + ": cannot create file" +
                             (err != 0 ? std::string(" (") + std::strerror(err) + ")" : std::string()));
  }
  std::error_code ignored;
  try {
    fill(out);
    out.close();
  } catch (...) {
    fs::remove(tmp, ignored);
    throw;
  }
  if (!out) {
    fs::remove(tmp, ignored);
    throw std::runtime_error(file.string() + ": write failed (disk full?)");
  }
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    fs::remove(tmp, ignored);
    throw std::runtime_error(file.string() + ": cannot replace file: " + ec.message());
  }
}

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

void write_vtk_header(std::ostream& out, VtkEncoding encoding, const char* title) {
  out << "# vtk DataFile Version 3.0\n"
      << title << "\n"
      << (encoding == VtkEncoding::binary ? "BINARY" : "ASCII") << "\n"
      << "DATASET POLYDATA\n";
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

void check_triangles(const fs::path& file, std::size_t vertices, std::span<const Tri> triangles) {
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int i : triangles[t])
      if (i < 0 || static_cast<std::size_t>(i) >= vertices)
        throw std::invalid_argument(file.string() + ": triangle " + std::to_string(t) + " has vertex index " +
                                    std::to_string(i) + ", outside [0, " + std::to_string(vertices) + ")");
}

// ---- reading -------------------------------------------------------------------------------------------

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

template <class T>
T from_big_endian(const char* p) {
  std::array<char, sizeof(T)> bytes;
  std::memcpy(bytes.data(), p, sizeof(T));
  if constexpr (std::endian::native == std::endian::little) std::reverse(bytes.begin(), bytes.end());
  return std::bit_cast<T>(bytes);
}

// Tokenizer over a legacy VTK file that mirrors VTK's own reader: header words are whitespace separated;
// a binary block starts after the newline that ends its header line.
class VtkReader {
 public:
  explicit VtkReader(const fs::path& file) : file_(file), in_(file, std::ios::binary) {
    if (!in_) fail("cannot open file");
    std::error_code ec;
    const auto size = fs::file_size(file, ec);
    size_ = ec ? std::numeric_limits<std::uintmax_t>::max() : size;
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(file_.string() + ": " + what);
  }

  std::string line(const std::string& what) {
    std::string s;
    if (!std::getline(in_, s)) fail("file ends before the " + what);
    if (!s.empty() && s.back() == '\r') s.pop_back();
    return s;
  }

  // Next word, or "" at the end of the file.
  std::string next_word() {
    std::string w;
    if (!(in_ >> w)) return {};
    return w;
  }
  std::string word(const std::string& where) {
    std::string w = next_word();
    if (w.empty()) fail(where + ": file ends inside the header");
    return w;
  }
  std::size_t count(const std::string& where) {
    const std::string w = word(where);
    std::size_t n = 0;
    const auto r = std::from_chars(w.data(), w.data() + w.size(), n);
    if (r.ec != std::errc() || r.ptr != w.data() + w.size()) fail(where + ": '" + w + "' is not a count");
    return n;
  }

  void set_binary(bool binary) { binary_ = binary; }

  // `n` reals of VTK type `type` ("float" or "double").
  std::vector<double> reals(const std::string& type, std::size_t n, const std::string& where) {
    const std::string t = lower(type);
    if (t != "double" && t != "float") fail(where + ": data type '" + type + "' is not float or double");
    const std::size_t width = t == "double" ? 8 : 4;
    std::vector<double> out;
    if (binary_) {
      const std::string bytes = block(n, width, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i)
        out[i] = width == 8 ? from_big_endian<double>(&bytes[8 * i])
                            : static_cast<double>(from_big_endian<float>(&bytes[4 * i]));
    } else {
      reserve_text(n, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i) out[i] = text_value<double>(where);
    }
    return out;
  }

  std::vector<std::int32_t> ints(std::size_t n, const std::string& where) {
    std::vector<std::int32_t> out;
    if (binary_) {
      const std::string bytes = block(n, 4, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i) out[i] = from_big_endian<std::int32_t>(&bytes[4 * i]);
    } else {
      reserve_text(n, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i) out[i] = text_value<std::int32_t>(where);
    }
    return out;
  }

 private:
  std::uintmax_t remaining() {
    const auto pos = in_.tellg();
    if (pos < 0 || size_ == std::numeric_limits<std::uintmax_t>::max()) return size_;
    return size_ - static_cast<std::uintmax_t>(pos);
  }

  // The raw bytes of a binary block: the rest of the header line must be blank, then n * width bytes.
  std::string block(std::size_t n, std::size_t width, const std::string& where) {
    std::string rest;
    std::getline(in_, rest);
    if (rest.find_first_not_of(" \t\r") != std::string::npos)
      fail(where + ": unexpected '" + rest + "' after the header");
    if (n == 0) return {};
    if (n > remaining() / width)
      fail(where + ": file ends inside the binary data (" + std::to_string(n) + " values announced)");
    std::string bytes(n * width, '\0');
    in_.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    if (static_cast<std::size_t>(in_.gcount()) != bytes.size())
      fail(where + ": file ends inside the binary data");
    return bytes;
  }

  // Refuses a count the file cannot hold before allocating for it (every text value takes 2 bytes or more).
  void reserve_text(std::size_t n, const std::string& where) {
    if (n > remaining() / 2)
      fail(where + ": file ends before the " + std::to_string(n) + " announced values");
  }

  template <class T>
  T text_value(const std::string& where) {
    const std::string w = next_word();
    if (w.empty()) fail(where + ": file ends inside the data");
    T x{};
    const auto r = std::from_chars(w.data(), w.data() + w.size(), x);
    if (r.ec != std::errc() || r.ptr != w.data() + w.size()) fail(where + ": '" + w + "' is not a number");
    return x;
  }

  fs::path file_;
  std::ifstream in_;
  std::uintmax_t size_ = 0;
  bool binary_ = false;
};

std::vector<Vec3> to_vec3(const std::vector<double>& xyz) {
  std::vector<Vec3> out(xyz.size() / 3);
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = Vec3(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
  return out;
}

void check_vertex_cells(VtkReader& r, const std::vector<std::int32_t>& cells, std::size_t ncells,
                        std::size_t points) {
  std::size_t at = 0;
  for (std::size_t c = 0; c < ncells; ++c) {
    if (at >= cells.size() || cells[at] < 0 || cells.size() - at - 1 < static_cast<std::size_t>(cells[at]))
      r.fail("VERTICES: cell " + std::to_string(c) + " runs past the announced size");
    const std::size_t k = static_cast<std::size_t>(cells[at++]);
    for (std::size_t j = 0; j < k; ++j, ++at)
      if (cells[at] < 0 || static_cast<std::size_t>(cells[at]) >= points)
        r.fail("VERTICES: cell " + std::to_string(c) + " names point " + std::to_string(cells[at]) + " of " +
               std::to_string(points));
  }
  if (at != cells.size()) r.fail("VERTICES: size does not match the cells");
}

void read_point_data(VtkReader& r, std::size_t n, ParticleFrame& frame, bool& have_velocity) {
  for (std::string w = r.next_word(); !w.empty(); w = r.next_word()) {
    const std::string key = lower(w);
    if (key == "vectors") {
      const std::string name = r.word("VECTORS");
      const std::string type = r.word("VECTORS " + name);
      std::vector<Vec3> v = to_vec3(r.reals(type, 3 * n, "VECTORS " + name));
      if (name == "velocity" && !have_velocity) {
        frame.velocities = std::move(v);
        have_velocity = true;
      }
    } else if (key == "scalars") {
      const std::string name = r.word("SCALARS");
      const std::string where = "SCALARS " + name;
      const std::string type = r.word(where);
      std::string next = r.word(where);
      if (lower(next) != "lookup_table") {
        if (next != "1") r.fail(where + ": " + next + " components (only 1 is supported)");
        next = r.word(where);
      }
      if (lower(next) != "lookup_table") r.fail(where + ": expected LOOKUP_TABLE, found '" + next + "'");
      r.word(where);  // the table's name, usually "default"
      frame.scalars.emplace_back(name, r.reals(type, n, where));
    } else {
      r.fail("POINT_DATA: unsupported section '" + w + "'");
    }
  }
}

}  // namespace

// ---- public API ----------------------------------------------------------------------------------------

void write_particles_vtk(const fs::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars,
                         VtkEncoding encoding) {
  const std::size_t n = positions.size();
  if (velocities.size() != n)
    throw std::invalid_argument(file.string() + ": " + std::to_string(velocities.size()) +
                                " velocities for " + std::to_string(n) + " positions");
  check_scalars(file, n, scalars);
  check_vtk_size(file, n, 2, "particles");
  write_atomically(file, [&](std::ostream& out) {
    write_vtk_header(out, encoding, "drench particles");
    write_points(out, encoding, positions);
    out << "VERTICES " << n << " " << 2 * n << "\n";
    VtkBlock cells(encoding, 2, 2 * n);
    for (std::size_t i = 0; i < n; ++i) {
      cells.integer(1);
      cells.integer(static_cast<std::int32_t>(i));
    }
    cells.write_to(out);
    out << "POINT_DATA " << n << "\nVECTORS velocity double\n";
    write_vec3_block(out, encoding, velocities);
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

ParticleFrame read_particles_vtk(const fs::path& file) {
  VtkReader r(file);
  const std::string version = r.line("version line");
  const std::string prefix = "# vtk DataFile Version";
  if (version.compare(0, prefix.size(), prefix) != 0)
    r.fail("not a legacy VTK file (first line '" + version.substr(0, 60) + "')");
  int major = 0;
  const char* vp = version.data() + prefix.size();
  while (*vp == ' ') ++vp;
  std::from_chars(vp, version.data() + version.size(), major);
  r.line("title line");

  const std::string encoding = lower(r.word("file type"));
  if (encoding != "ascii" && encoding != "binary")
    r.fail("file type '" + encoding + "' is not ASCII or BINARY");
  r.set_binary(encoding == "binary");
  if (lower(r.word("DATASET")) != "dataset") r.fail("expected DATASET after the file type");
  const std::string dataset = r.word("DATASET");
  if (lower(dataset) != "polydata") r.fail("DATASET " + dataset + " is not POLYDATA");

  ParticleFrame frame;
  bool have_points = false;
  bool have_velocity = false;
  std::size_t n = 0;
  for (std::string w = r.next_word(); !w.empty(); w = r.next_word()) {
    const std::string key = lower(w);
    if (key == "points") {
      if (have_points) r.fail("POINTS appears twice");
      n = r.count("POINTS");
      frame.positions = to_vec3(r.reals(r.word("POINTS"), 3 * n, "POINTS"));
      have_points = true;
    } else if (key == "vertices") {
      if (!have_points) r.fail("VERTICES before POINTS");
      if (major >= 5) r.fail("VERTICES in format version 5 (OFFSETS/CONNECTIVITY) is not supported");
      const std::size_t ncells = r.count("VERTICES");
      const std::size_t size = r.count("VERTICES");
      check_vertex_cells(r, r.ints(size, "VERTICES"), ncells, n);
    } else if (key == "lines" || key == "polygons" || key == "triangle_strips") {
      r.fail("has " + w + ": a mesh, not a particle file");
    } else if (key == "point_data") {
      if (!have_points) r.fail("POINT_DATA before POINTS");
      const std::size_t m = r.count("POINT_DATA");
      if (m != n) r.fail("POINT_DATA " + std::to_string(m) + " for " + std::to_string(n) + " points");
      read_point_data(r, n, frame, have_velocity);
    } else {
      r.fail("unsupported section '" + w + "'");
    }
  }
  if (!have_points) r.fail("no POINTS");
  if (n > 0 && !have_velocity) r.fail("no VECTORS velocity in POINT_DATA");
  return frame;
}

// ---- FrameSeries ---------------------------------------------------------------------------------------

FrameSeries::FrameSeries(fs::path frames_dir, std::string participant)
    : dir_(std::move(frames_dir)), participant_(std::move(participant)) {
  const bool ok = !participant_.empty() && std::all_of(participant_.begin(), participant_.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
  if (!ok)
    throw std::invalid_argument("participant name '" + participant_ +
                                "' cannot name frame files (use letters, digits, '_', '-', '.')");
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw std::runtime_error(dir_.string() + ": cannot create directory: " + ec.message());
  series_file_ = dir_ / (participant_ + ".vtk.series");
  fs::remove(series_file_, ec);  // a stale series would list another run's frames
}

fs::path FrameSeries::frame_file(int frame, std::string_view extension) const {
  std::array<char, 16> number;
  std::snprintf(number.data(), number.size(), "%05d", frame);
  return dir_ / (participant_ + "_" + number.data() + std::string(extension));
}

void FrameSeries::write_particles(int frame, double time, std::span<const Vec3> positions,
                                  std::span<const Vec3> velocities, const PointScalars& scalars) {
  if (frame < 0 || !std::isfinite(time))
    throw std::invalid_argument(participant_ + ": frame " + std::to_string(frame) + " at time " +
                                std::to_string(time) + " (frames are >= 0, times finite)");
  write_particles_vtk(frame_file(frame, ".vtk"), positions, velocities, scalars);
  add(frame, time);
}

void FrameSeries::write_mesh(int frame, double time, std::span<const Vec3> vertices,
                             std::span<const Tri> triangles, const PointScalars& scalars) {
  if (frame < 0 || !std::isfinite(time))
    throw std::invalid_argument(participant_ + ": frame " + std::to_string(frame) + " at time " +
                                std::to_string(time) + " (frames are >= 0, times finite)");
  write_mesh_obj(frame_file(frame, ".obj"), vertices, triangles);
  write_mesh_vtk(frame_file(frame, ".vtk"), vertices, triangles, scalars);
  add(frame, time);
}

void FrameSeries::add(int frame, double time) {
  auto it = std::lower_bound(entries_.begin(), entries_.end(), frame,
                             [](const Entry& e, int f) { return e.frame < f; });
  Entry e{frame, frame_file(frame, ".vtk").filename().string(), time};
  if (it != entries_.end() && it->frame == frame)
    *it = std::move(e);
  else
    entries_.insert(it, std::move(e));
  write_series();
}

void FrameSeries::write_series() const {
  nlohmann::ordered_json files = nlohmann::ordered_json::array();
  for (const Entry& e : entries_) files.push_back({{"name", e.name}, {"time", e.time}});
  const nlohmann::ordered_json series = {{"file-series-version", "1.0"}, {"files", std::move(files)}};
  const std::string text = series.dump(2) + "\n";
  write_atomically(series_file_, [&](std::ostream& out) { out << text; });
}

}  // namespace drench
