#include "drench/io/ply.hpp"

#include <algorithm>
#include <bit>
#include <climits>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>

#include "drench/io/write_atomically.hpp"

namespace drench {
namespace {

enum class Format { ascii, little, big };

struct Property {
  std::string name, type;  // type empty for lists
  bool list = false;
  std::string count_type, item_type;
};

struct Element {
  std::string name;
  std::size_t count = 0;
  std::vector<Property> properties;
};

int type_size(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double decode(const unsigned char* p, const std::string& t, bool swap) {
  unsigned char b[8];
  const int n = type_size(t);
  for (int i = 0; i < n; ++i) b[i] = swap ? p[n - 1 - i] : p[i];
  auto as = [&]<class T>(T) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return double(v);
  };
  if (t == "char" || t == "int8") return as(int8_t{});
  if (t == "uchar" || t == "uint8") return as(uint8_t{});
  if (t == "short" || t == "int16") return as(int16_t{});
  if (t == "ushort" || t == "uint16") return as(uint16_t{});
  if (t == "int" || t == "int32") return as(int32_t{});
  if (t == "uint" || t == "uint32") return as(uint32_t{});
  if (t == "float" || t == "float32") return as(float{});
  return as(double{});
}

}  // namespace

namespace {

// The vertex element's columns, one per property (lists skipped), in property order.
struct VertexColumns {
  std::vector<std::string> names, types;
  std::vector<std::vector<double>> values;
};

int column(const VertexColumns& c, const char* name) {
  for (std::size_t k = 0; k < c.names.size(); ++k)
    if (c.names[k] == name) return static_cast<int>(k);
  return -1;
}

bool integer_type(const std::string& t) {
  return t != "float" && t != "float32" && t != "double" && t != "float64";
}

ParticleFrame to_frame(VertexColumns& c) {
  ParticleFrame f;
  const int x = column(c, "x"), y = column(c, "y"), z = column(c, "z");
  const int vx = column(c, "vx"), vy = column(c, "vy"), vz = column(c, "vz"), id = column(c, "id");
  const std::size_t n = c.values.empty() ? 0 : c.values[0].size();
  f.positions.resize(n);
  for (std::size_t i = 0; i < n; ++i) f.positions[i] = Vec3(c.values[x][i], c.values[y][i], c.values[z][i]);
  if (vx >= 0 && vy >= 0 && vz >= 0) {
    f.velocities.resize(n);
    for (std::size_t i = 0; i < n; ++i)
      f.velocities[i] = Vec3(c.values[vx][i], c.values[vy][i], c.values[vz][i]);
  }
  const bool ids = id >= 0 && integer_type(c.types[id]);
  if (ids) f.ids.assign(c.values[id].begin(), c.values[id].end());
  for (std::size_t k = 0; k < c.names.size(); ++k) {
    const int kk = static_cast<int>(k);
    const bool position = kk == x || kk == y || kk == z;
    const bool velocity = !f.velocities.empty() && (kk == vx || kk == vy || kk == vz);
    if (!position && !velocity && !(ids && kk == id))
      f.scalars.emplace_back(c.names[k], std::move(c.values[k]));
  }
  return f;
}

}  // namespace

namespace {

struct Header {
  Format format = Format::ascii;
  std::vector<Element> elements;
};

Header read_header(std::istream& in, const std::function<void(const std::string&)>& fail) {
  std::string line;
  if (!std::getline(in, line) || line.rfind("ply", 0) != 0) fail("not a PLY file (no 'ply' magic)");
  Header h;
  for (;;) {
    if (!std::getline(in, line)) fail("header ends before end_header");
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream s(line);
    std::string key;
    s >> key;
    if (key == "end_header") return h;
    if (key == "format") {
      std::string f;
      s >> f;
      if (f == "ascii")
        h.format = Format::ascii;
      else if (f == "binary_little_endian")
        h.format = Format::little;
      else if (f == "binary_big_endian")
        h.format = Format::big;
      else
        fail("unknown format '" + f + "'");
    } else if (key == "element") {
      Element e;
      if (!(s >> e.name >> e.count)) fail("bad element line '" + line + "'");
      h.elements.push_back(e);
    } else if (key == "property") {
      if (h.elements.empty()) fail("property before any element");
      Property p;
      std::string t;
      s >> t;
      if (t == "list") {
        p.list = true;
        s >> p.count_type >> p.item_type >> p.name;
        if (!type_size(p.count_type) || !type_size(p.item_type)) fail("bad list property '" + line + "'");
      } else {
        p.type = t;
        s >> p.name;
        if (!type_size(t)) fail("unknown property type '" + t + "'");
      }
      h.elements.back().properties.push_back(p);
    }
  }
}

// Reads (or, keep = false, skips) the e.count items of element e into one column per property.
void read_element(std::istream& in, Format format, const Element& e, bool keep, VertexColumns& c,
                  const std::function<void(const std::string&)>& fail) {
  if (keep) {
    for (const Property& p : e.properties) {
      c.names.push_back(p.name);
      c.types.push_back(p.type);
      c.values.emplace_back(e.count);
    }
  }
  const bool swap = (format == Format::big) != (std::endian::native == std::endian::big);
  std::string line;
  for (std::size_t i = 0; i < e.count; ++i) {
    if (format == Format::ascii) {
      if (!std::getline(in, line)) fail("file ends inside element " + e.name);
      if (!keep) continue;
      std::istringstream s(line);
      for (std::size_t k = 0; k < e.properties.size(); ++k)
        if (e.properties[k].list || !(s >> c.values[k][i])) fail("bad vertex line " + std::to_string(i));
      continue;
    }
    for (std::size_t k = 0; k < e.properties.size(); ++k) {
      const Property& p = e.properties[k];
      unsigned char buf[8];
      if (p.list) {
        if (!in.read(reinterpret_cast<char*>(buf), type_size(p.count_type))) fail("file ends early");
        const auto n = std::size_t(decode(buf, p.count_type, swap));
        in.ignore(std::streamsize(n) * type_size(p.item_type));
        continue;
      }
      if (!in.read(reinterpret_cast<char*>(buf), type_size(p.type)))
        fail("file ends inside element " + e.name);
      if (keep) c.values[k][i] = decode(buf, p.type, swap);
    }
  }
}

}  // namespace

ParticleFrame read_particles_ply(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open particle file " + file.string());
  const std::function<void(const std::string&)> fail = [&](const std::string& what) {
    throw std::runtime_error(file.string() + ": " + what);
  };
  const Header h = read_header(in, fail);
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(file, ec);
  VertexColumns c;
  for (const Element& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    if (is_vertex) {
      bool has[3] = {false, false, false};
      for (const Property& p : e.properties) {
        if (p.list) fail("vertex element has a list property '" + p.name + "'");
        if (p.name == "x" || p.name == "y" || p.name == "z") has[p.name[0] - 'x'] = true;
      }
      if (!(has[0] && has[1] && has[2])) fail("vertex element lacks x, y or z");
      if (!ec && e.count > bytes)
        fail("element vertex " + std::to_string(e.count) + ": more than the file holds");
    } else {
      for (const Property& p : e.properties)
        if (p.list) fail("element " + e.name + " with lists before the vertices");
    }
    read_element(in, h.format, e, is_vertex, c, fail);
    if (is_vertex) return to_frame(c);
  }
  fail("no vertex element");
  return {};
}

std::vector<Vec3> read_points_ply(const std::filesystem::path& file) {
  return read_particles_ply(file).positions;
}

void write_mesh_ply(const std::filesystem::path& file, std::span<const Vec3> vertices,
                    std::span<const Tri> triangles) {
  for (const Tri& t : triangles)
    for (int v : t)
      if (v < 0 || std::size_t(v) >= vertices.size())
        throw std::invalid_argument("write_mesh_ply: index " + std::to_string(v) + " outside the vertices");
  std::ofstream out(file, std::ios::binary);
  if (!out) throw std::runtime_error("cannot create " + file.string());
  out << "ply\nformat binary_little_endian 1.0\nelement vertex " << vertices.size()
      << "\nproperty double x\nproperty double y\nproperty double z\nelement face " << triangles.size()
      << "\nproperty list uchar int vertex_indices\nend_header\n";
  auto put = [&](auto v) {
    if constexpr (std::endian::native == std::endian::big) {
      char b[sizeof v];
      std::memcpy(b, &v, sizeof v);
      for (std::size_t i = 0; i < sizeof v / 2; ++i) std::swap(b[i], b[sizeof v - 1 - i]);
      out.write(b, sizeof v);
    } else {
      out.write(reinterpret_cast<const char*>(&v), sizeof v);
    }
  };
  for (const Vec3& p : vertices) {
    put(p[0]);
    put(p[1]);
    put(p[2]);
  }
  for (const Tri& t : triangles) {
    put(uint8_t{3});
    put(int32_t(t[0]));
    put(int32_t(t[1]));
    put(int32_t(t[2]));
  }
  if (!out) throw std::runtime_error("cannot write " + file.string());
}

}  // namespace drench

namespace drench {

void write_particles_ply(const std::filesystem::path& file, std::span<const Vec3> positions,
                         std::span<const Vec3> velocities, const PointScalars& scalars, ParticleIds ids) {
  const std::size_t n = positions.size();
  if (velocities.size() != n || (!ids.empty() && ids.size() != n))
    throw std::invalid_argument(file.string() + ": " + std::to_string(velocities.size()) +
                                " velocities and " + std::to_string(ids.size()) + " ids for " +
                                std::to_string(n) + " positions");
  for (const auto& [name, values] : scalars)
    if (values.size() != n || name.empty() || name.find_first_of(" \t\r\n") != std::string::npos)
      throw std::invalid_argument(file.string() + ": scalar array '" + name + "' (" +
                                  std::to_string(values.size()) + " values for " + std::to_string(n) +
                                  " points)");
  for (const std::uint64_t id : ids)
    if (id > static_cast<std::uint64_t>(INT32_MAX))
      throw std::invalid_argument(file.string() + ": particle id " + std::to_string(id) +
                                  " does not fit the files' 32-bit id array");
  std::string header = "ply\nformat binary_little_endian 1.0\ncomment drench particles\nelement vertex " +
                       std::to_string(n) +
                       "\nproperty double x\nproperty double y\nproperty double z\n"
                       "property double vx\nproperty double vy\nproperty double vz\n";
  if (!ids.empty()) header += "property int id\n";
  for (const auto& s : scalars) header += "property double " + s.first + "\n";
  header += "end_header\n";
  std::string body;
  body.reserve(n * (48 + 4 + 8 * scalars.size()));
  auto put = [&](auto v) {
    char b[sizeof v];
    std::memcpy(b, &v, sizeof v);
    if constexpr (std::endian::native == std::endian::big) std::reverse(b, b + sizeof v);
    body.append(b, sizeof v);
  };
  for (std::size_t i = 0; i < n; ++i) {
    for (int c = 0; c < 3; ++c) put(positions[i][c]);
    for (int c = 0; c < 3; ++c) put(velocities[i][c]);
    if (!ids.empty()) put(static_cast<std::int32_t>(ids[i]));
    for (const auto& s : scalars) put(s.second[i]);
  }
  io_detail::write_atomically(file, [&](std::ostream& out) {
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(body.data(), static_cast<std::streamsize>(body.size()));
  });
}

}  // namespace drench
