// read_particles_vtk: the legacy VTK particle files drench, VTK 9, ParaView and SPlisHSPlasH write.
#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <stdexcept>
#include <string>
#include <system_error>

#include "drench/io/frames.hpp"

namespace drench {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// A legacy VTK data type: its width in binary files and how its bits read.
struct VtkType {
  enum Kind { real, signed_int, unsigned_int } kind = real;
  std::size_t width = 0;  // 0: not a type drench reads
};

VtkType vtk_type(const std::string& name) {
  static const std::pair<const char*, VtkType> table[] = {
      {"float", {VtkType::real, 4}},
      {"double", {VtkType::real, 8}},
      {"vtktypefloat32", {VtkType::real, 4}},
      {"vtktypefloat64", {VtkType::real, 8}},
      {"char", {VtkType::signed_int, 1}},
      {"short", {VtkType::signed_int, 2}},
      {"int", {VtkType::signed_int, 4}},
      {"long", {VtkType::signed_int, 8}},  // what VTK writes for a 64-bit long (and meshio reads so)
      {"vtkidtype", {VtkType::signed_int, 8}},
      {"vtktypeint8", {VtkType::signed_int, 1}},
      {"vtktypeint16", {VtkType::signed_int, 2}},
      {"vtktypeint32", {VtkType::signed_int, 4}},
      {"vtktypeint64", {VtkType::signed_int, 8}},
      {"unsigned_char", {VtkType::unsigned_int, 1}},
      {"unsigned_short", {VtkType::unsigned_int, 2}},
      {"unsigned_int", {VtkType::unsigned_int, 4}},
      {"unsigned_long", {VtkType::unsigned_int, 8}},
      {"vtktypeuint8", {VtkType::unsigned_int, 1}},
      {"vtktypeuint16", {VtkType::unsigned_int, 2}},
      {"vtktypeuint32", {VtkType::unsigned_int, 4}},
      {"vtktypeuint64", {VtkType::unsigned_int, 8}},
  };
  const std::string t = lower(name);
  for (const auto& [n, type] : table)
    if (t == n) return type;
  return {};
}

// One big-endian binary value of type t as a double (reals) or an int64 (integers).
template <class T>
T decode(const char* p, const VtkType& t) {
  std::array<unsigned char, 8> b{};
  constexpr bool swap = std::endian::native == std::endian::little;
  for (std::size_t i = 0; i < t.width; ++i) b[i] = static_cast<unsigned char>(p[swap ? t.width - 1 - i : i]);
  auto as = [&]<class U>(U) {
    U u;
    std::memcpy(&u, b.data(), sizeof u);
    return static_cast<T>(u);
  };
  if (t.kind == VtkType::real) return t.width == 4 ? as(float{}) : as(double{});
  if (t.kind == VtkType::signed_int) {
    switch (t.width) {
      case 1:
        return as(std::int8_t{});
      case 2:
        return as(std::int16_t{});
      case 4:
        return as(std::int32_t{});
      default:
        return as(std::int64_t{});
    }
  }
  switch (t.width) {
    case 1:
      return as(std::uint8_t{});
    case 2:
      return as(std::uint16_t{});
    case 4:
      return as(std::uint32_t{});
    default:
      return as(std::uint64_t{});
  }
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

  // VTK's METADATA block (component names, information keys): lines up to the next empty line.
  void skip_metadata() {
    std::string s;
    std::getline(in_, s);  // the rest of the METADATA line
    while (std::getline(in_, s))
      if (s.find_first_not_of(" \t\r") == std::string::npos) return;
  }

  // `n` values of VTK type `type` as T (double for any type; an integer type for integer data only).
  template <class T>
  std::vector<T> values(const std::string& type, std::size_t n, const std::string& where) {
    const VtkType t = vtk_type(type);
    if (t.width == 0) fail(where + ": data type '" + type + "' is not a numeric VTK type");
    if (std::is_integral_v<T> && t.kind == VtkType::real)
      fail(where + ": data type '" + type + "' is not an integer type");
    std::vector<T> out;
    if (binary_) {
      const std::string bytes = block(n, t.width, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i) out[i] = decode<T>(&bytes[t.width * i], t);
    } else {
      reserve_text(n, where);
      out.resize(n);
      for (std::size_t i = 0; i < n; ++i) out[i] = text_value<T>(where);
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

// What the file's header says and what the sections found so far.
struct VtkFile {
  int major = 0;  // format version: 5 and up write cells as OFFSETS and CONNECTIVITY
  bool unstructured = false;
  bool have_points = false;
  std::size_t points = 0;
  std::size_t cells = 0;  // of VERTICES / CELLS, for CELL_TYPES and CELL_DATA
};

void read_header(VtkReader& r, VtkFile& f) {
  const std::string version = r.line("version line");
  const std::string prefix = "# vtk DataFile Version";
  if (version.compare(0, prefix.size(), prefix) != 0)
    r.fail("not a legacy VTK file (first line '" + version.substr(0, 60) + "')");
  const char* vp = version.data() + prefix.size();
  while (*vp == ' ') ++vp;
  std::from_chars(vp, version.data() + version.size(), f.major);
  r.line("title line");
  const std::string encoding = lower(r.word("file type"));
  if (encoding != "ascii" && encoding != "binary")
    r.fail("file type '" + encoding + "' is not ASCII or BINARY");
  r.set_binary(encoding == "binary");
  if (lower(r.word("DATASET")) != "dataset") r.fail("expected DATASET after the file type");
  const std::string dataset = lower(r.word("DATASET"));
  if (dataset != "polydata" && dataset != "unstructured_grid")
    r.fail("DATASET " + dataset + " is not POLYDATA or UNSTRUCTURED_GRID");
  f.unstructured = dataset == "unstructured_grid";
}

// VERTICES (POLYDATA) or CELLS (UNSTRUCTURED_GRID), both forms: up to version 4, `cells size` and per cell
// its point count and points; from version 5, `offsets connectivity` counts, then OFFSETS and CONNECTIVITY.
void read_cells(VtkReader& r, VtkFile& f, const std::string& section) {
  if (!f.have_points) r.fail(section + " before POINTS");
  const std::size_t a = r.count(section), b = r.count(section);
  auto check_point = [&](std::int64_t p, std::size_t cell) {
    if (p < 0 || static_cast<std::uint64_t>(p) >= f.points)
      r.fail(section + ": cell " + std::to_string(cell) + " names point " + std::to_string(p) + " of " +
             std::to_string(f.points));
  };
  if (f.major >= 5) {
    if (lower(r.word(section)) != "offsets") r.fail(section + ": expected OFFSETS (format version 5)");
    const auto offsets = r.values<std::int64_t>(r.word(section + " OFFSETS"), a, section + " OFFSETS");
    if (lower(r.word(section)) != "connectivity") r.fail(section + ": expected CONNECTIVITY after OFFSETS");
    const auto conn = r.values<std::int64_t>(r.word(section + " CONNECTIVITY"), b, section + " CONNECTIVITY");
    if (a > 0 && (offsets.front() != 0 || offsets.back() != static_cast<std::int64_t>(b)))
      r.fail(section + ": OFFSETS do not span the CONNECTIVITY");
    for (std::size_t c = 0; c + 1 < a; ++c) {
      if (offsets[c + 1] < offsets[c]) r.fail(section + ": OFFSETS decrease at cell " + std::to_string(c));
      for (auto k = offsets[c]; k < offsets[c + 1]; ++k) check_point(conn[static_cast<std::size_t>(k)], c);
    }
    f.cells = a > 0 ? a - 1 : 0;
    return;
  }
  const auto cells = r.values<std::int64_t>("int", b, section);
  std::size_t at = 0;
  for (std::size_t c = 0; c < a; ++c) {
    if (at >= cells.size() || cells[at] < 0 || cells.size() - at - 1 < static_cast<std::size_t>(cells[at]))
      r.fail(section + ": cell " + std::to_string(c) + " runs past the announced size");
    const std::size_t k = static_cast<std::size_t>(cells[at++]);
    for (std::size_t j = 0; j < k; ++j, ++at) check_point(cells[at], c);
  }
  if (at != cells.size()) r.fail(section + ": size does not match the cells");
  f.cells = a;
}

// CELL_TYPES of an UNSTRUCTURED_GRID: particles are vertex (1) or poly-vertex (2) cells.
void read_cell_types(VtkReader& r, const VtkFile& f) {
  const std::size_t n = r.count("CELL_TYPES");
  if (n != f.cells) r.fail("CELL_TYPES " + std::to_string(n) + " for " + std::to_string(f.cells) + " cells");
  const auto types = r.values<std::int64_t>("int", n, "CELL_TYPES");
  for (std::size_t c = 0; c < n; ++c)
    if (types[c] != 1 && types[c] != 2)
      r.fail("CELL_TYPES: cell " + std::to_string(c) + " has type " + std::to_string(types[c]) +
             ", not a vertex (1) or poly-vertex (2): a mesh, not a particle file");
}

// One data array of POINT_DATA (tuples = #points) or of CELL_DATA / the dataset's FIELD (kept = false).
// Kept: `velocity` with 3 components (VECTORS or FIELD, any case), `id` of an integer type, and every
// other one-component array as a scalar.
struct ArraySink {
  ParticleFrame* frame = nullptr;  // nullptr: read and drop
  bool have_velocity = false;
};

void read_array(VtkReader& r, ArraySink& sink, const std::string& name, const std::string& type,
                std::size_t components, std::size_t tuples, const std::string& where) {
  const bool integer = vtk_type(type).kind != VtkType::real && vtk_type(type).width > 0;
  if (sink.frame && lower(name) == "id" && components == 1 && integer && sink.frame->ids.empty()) {
    sink.frame->ids = r.values<std::int64_t>(type, tuples, where);
    return;
  }
  std::vector<double> v = r.values<double>(type, components * tuples, where);
  if (!sink.frame) return;
  if (lower(name) == "velocity" && components == 3 && !sink.have_velocity) {
    sink.frame->velocities = to_vec3(v);
    sink.have_velocity = true;
  } else if (components == 1) {
    sink.frame->scalars.emplace_back(name, std::move(v));
  }
}

// FIELD name k: k arrays `name components tuples type` (or NULL_ARRAY), each maybe followed by METADATA.
void read_field(VtkReader& r, ArraySink& sink, std::size_t tuples) {
  r.word("FIELD");  // the field's name, "FieldData" as VTK writes it
  const std::size_t k = r.count("FIELD");
  for (std::size_t a = 0; a < k; ++a) {
    std::string name = r.word("FIELD");
    while (lower(name) == "metadata") {
      r.skip_metadata();
      name = r.word("FIELD");
    }
    if (lower(name) == "null_array") continue;
    const std::string where = "FIELD array " + name;
    const std::size_t components = r.count(where), n = r.count(where);
    if (tuples != std::numeric_limits<std::size_t>::max() && n != tuples)
      r.fail(where + ": " + std::to_string(n) + " tuples for " + std::to_string(tuples) + " points or cells");
    read_array(r, sink, name, r.word(where), components, n, where);
  }
}

// The attributes of POINT_DATA or CELL_DATA (n tuples) up to the next dataset-level section, which it
// returns (lower case, "" at the end of the file).
std::string read_attributes(VtkReader& r, ArraySink& sink, std::size_t n, const std::string& section) {
  for (std::string w = r.next_word(); !w.empty(); w = r.next_word()) {
    const std::string key = lower(w);
    if (key == "point_data" || key == "cell_data") return key;
    if (key == "metadata") {
      r.skip_metadata();
    } else if (key == "field") {
      read_field(r, sink, n);
    } else if (key == "vectors" || key == "normals") {
      const std::string name = r.word(w), where = w + " " + name;
      read_array(r, sink, key == "vectors" ? name : "", r.word(where), 3, n, where);
    } else if (key == "scalars") {
      const std::string name = r.word("SCALARS"), where = "SCALARS " + name;
      const std::string type = r.word(where);
      std::string next = r.word(where);
      std::size_t components = 1;
      if (lower(next) != "lookup_table") {
        const auto c = std::from_chars(next.data(), next.data() + next.size(), components);
        if (c.ec != std::errc() || components < 1 || components > 4)
          r.fail(where + ": '" + next + "' components (1 to 4)");
        next = r.word(where);
      }
      if (lower(next) != "lookup_table") r.fail(where + ": expected LOOKUP_TABLE, found '" + next + "'");
      r.word(where);  // the table's name, usually "default"
      read_array(r, sink, name, type, components, n, where);
    } else {
      r.fail(section + ": unsupported section '" + w + "'");
    }
  }
  return {};
}

}  // namespace

ParticleFrame read_particles_vtk(const fs::path& file) {
  VtkReader r(file);
  VtkFile f;
  read_header(r, f);
  ParticleFrame frame;
  ArraySink points{&frame, false}, dropped;
  std::string w = r.next_word();
  while (!w.empty()) {
    const std::string key = lower(w);
    std::string next;
    if (key == "points") {
      if (f.have_points) r.fail("POINTS appears twice");
      f.points = r.count("POINTS");
      frame.positions = to_vec3(r.values<double>(r.word("POINTS"), 3 * f.points, "POINTS"));
      f.have_points = true;
    } else if (key == (f.unstructured ? "cells" : "vertices")) {
      read_cells(r, f, w);
    } else if (f.unstructured && key == "cell_types") {
      read_cell_types(r, f);
    } else if (key == "lines" || key == "polygons" || key == "triangle_strips") {
      r.fail("has " + w + ": a mesh, not a particle file");
    } else if (key == "metadata") {
      r.skip_metadata();
    } else if (key == "field") {  // the dataset's own field data (VTK's TimeValue)
      read_field(r, dropped, std::numeric_limits<std::size_t>::max());
    } else if (key == "point_data" || key == "cell_data") {
      if (!f.have_points) r.fail(w + " before POINTS");
      const std::size_t m = r.count(w), want = key == "point_data" ? f.points : f.cells;
      if (m != want)
        r.fail(w + " " + std::to_string(m) + " for " + std::to_string(want) + " " +
               (key == "point_data" ? "points" : "cells"));
      next = read_attributes(r, key == "point_data" ? points : dropped, m, w);
      if (next.empty()) break;
      w = next;
      continue;
    } else {
      r.fail("unsupported section '" + w + "'");
    }
    w = r.next_word();
  }
  if (!f.have_points) r.fail("no POINTS");
  return frame;
}

}  // namespace drench
