#include "drench/io/render.hpp"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string_view>

#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"
#include "drench/io/text.hpp"

namespace drench {
namespace {

namespace fs = std::filesystem;

// ---- finding the frame files ---------------------------------------------------------------------------

struct ParticipantFrames {
  std::map<int, bool> has_vtk;  // frame -> a .vtk exists
  std::map<int, bool> has_obj;  // frame -> an .obj exists
  std::map<int, bool> has_ply;  // frame -> a .ply exists (particles written as PLY only or both)
  bool mesh() const { return !has_obj.empty(); }
  // A particle participant's frames: its .vtk files, or its .ply files when it has no .vtk (output.particles
  // ply).
  const std::map<int, bool>& frames() const { return mesh() ? has_obj : has_vtk.empty() ? has_ply : has_vtk; }
  const char* extension() const { return mesh() ? ".obj" : has_vtk.empty() ? ".ply" : ".vtk"; }
  bool has(int frame) const { return frames().count(frame) > 0; }
};

// `<participant>_<frame, 5 or more digits>` -> (participant, frame); false for any other stem.
bool parse_frame_stem(const std::string& stem, std::string& participant, int& frame) {
  const auto us = stem.rfind('_');
  if (us == std::string::npos || us == 0) return false;
  const std::string_view digits(stem.data() + us + 1, stem.size() - us - 1);
  if (digits.size() < 5 || digits.size() > 9) return false;
  if (!std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) return false;
  std::from_chars(digits.data(), digits.data() + digits.size(), frame);
  participant = stem.substr(0, us);
  return true;
}

std::map<std::string, ParticipantFrames> scan_frames(const fs::path& frames_dir) {
  std::map<std::string, ParticipantFrames> out;
  std::error_code ec;
  for (fs::directory_iterator it(frames_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const fs::path& p = it->path();
    const std::string ext = p.extension().string();
    if (ext != ".vtk" && ext != ".obj" && ext != ".ply") continue;
    std::string participant;
    int frame = 0;
    if (!parse_frame_stem(p.stem().string(), participant, frame)) continue;
    ParticipantFrames& f = out[participant];
    (ext == ".vtk" ? f.has_vtk : ext == ".obj" ? f.has_obj : f.has_ply)[frame] = true;
  }
  if (ec) throw std::runtime_error(frames_dir.string() + ": cannot list the directory: " + ec.message());
  return out;
}

fs::path frame_file(const fs::path& frames_dir, const std::string& participant, int frame, const char* ext) {
  char digits[16];
  std::snprintf(digits, sizeof digits, "_%05d", frame);
  return frames_dir / (participant + digits + ext);
}

// The time of `file_name` in `<participant><series>` (".vtk.series", ".ply.series"), NaN when there is no
// series or it lacks the file.
double series_time(const fs::path& frames_dir, const std::string& participant, const std::string& file_name,
                   const char* series_extension = ".vtk.series") {
  const fs::path series = frames_dir / (participant + series_extension);
  if (!fs::exists(series)) return std::numeric_limits<double>::quiet_NaN();
  for (const FrameSeries::Entry& e : read_series(series))
    if (e.name == file_name) return e.time;
  return std::numeric_limits<double>::quiet_NaN();
}

// ---- the saturation scalar of a mesh .vtk -----------------------------------------------------------------

// Reads the one-component SCALARS array `name` of the point data of a legacy VTK POLYDATA mesh (as
// write_mesh_vtk writes it, ASCII or BINARY, float or double), skipping every other section; empty when the
// file has no such array. frames.hpp reads only particle files, hence this scanner.
class VtkScalarScanner {
 public:
  explicit VtkScalarScanner(const fs::path& file) : file_(file), in_(file, std::ios::binary) {
    if (!in_) fail("cannot open file");
    std::error_code ec;
    size_ = fs::file_size(file, ec);
    if (ec) fail("cannot read the file size: " + ec.message());
  }

  std::vector<double> find(const std::string& name) {
    std::string line;
    if (!std::getline(in_, line) || line.rfind("# vtk DataFile", 0) != 0) fail("not a legacy VTK file");
    std::getline(in_, line);  // title
    std::string encoding;
    in_ >> encoding;
    if (encoding != "BINARY" && encoding != "ASCII")
      fail("expected ASCII or BINARY, found '" + encoding + "'");
    binary_ = encoding == "BINARY";
    std::size_t attribute_count = 0;
    bool point_data = false;
    for (std::string w; in_ >> w;) {
      if (w == "DATASET") {
        const std::string type = word(w);
        if (type != "POLYDATA") fail("DATASET " + type + " is not POLYDATA");
      } else if (w == "POINTS") {
        const std::size_t n = count(w);
        skip(3 * n, width(word(w), w), w);
      } else if (w == "VERTICES" || w == "LINES" || w == "POLYGONS" || w == "TRIANGLE_STRIPS") {
        count(w);
        skip(count(w), 4, w);
      } else if (w == "POINT_DATA" || w == "CELL_DATA") {
        attribute_count = count(w);
        point_data = w == "POINT_DATA";
      } else if (w == "SCALARS") {
        const std::string array = word(w);
        const std::string where = "SCALARS " + array;
        const std::size_t bytes = width(word(where), where);
        std::string next = word(where);
        std::size_t components = 1;
        if (next != "LOOKUP_TABLE") {
          components = count_of(next, where);
          next = word(where);
        }
        if (next != "LOOKUP_TABLE") fail(where + ": expected LOOKUP_TABLE, found '" + next + "'");
        word(where);  // the table's name
        if (point_data && array == name && components == 1) return reals(attribute_count, bytes, where);
        skip(attribute_count * components, bytes, where);
      } else if (w == "VECTORS" || w == "NORMALS") {
        const std::string where = w + " " + word(w);
        skip(3 * attribute_count, width(word(where), where), where);
      } else {
        fail("unsupported section '" + w + "'");
      }
    }
    return {};
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw std::runtime_error(file_.string() + ": " + what);
  }
  std::string word(const std::string& where) {
    std::string w;
    if (!(in_ >> w)) fail(where + ": file ends inside the header");
    return w;
  }
  std::size_t count_of(const std::string& w, const std::string& where) const {
    std::size_t n = 0;
    const auto r = std::from_chars(w.data(), w.data() + w.size(), n);
    if (r.ec != std::errc() || r.ptr != w.data() + w.size()) fail(where + ": '" + w + "' is not a count");
    return n;
  }
  std::size_t count(const std::string& where) { return count_of(word(where), where); }
  std::size_t width(const std::string& type, const std::string& where) const {
    if (type == "double") return 8;
    if (type == "float" || type == "int") return 4;
    fail(where + ": data type '" + type + "' is not float, double or int");
  }
  // A binary block starts after the newline that ends its header line.
  void start_block(const std::string& where) {
    std::string rest;
    std::getline(in_, rest);
    if (rest.find_first_not_of(" \t\r") != std::string::npos)
      fail(where + ": unexpected '" + rest + "' after the header");
  }
  void skip(std::size_t n, std::size_t bytes, const std::string& where) {
    if (!binary_) {
      std::string w;
      for (std::size_t i = 0; i < n; ++i)
        if (!(in_ >> w)) fail(where + ": file ends inside the data");
      return;
    }
    start_block(where);
    const auto pos = static_cast<std::uintmax_t>(in_.tellg());
    if (n > (size_ - pos) / bytes) fail(where + ": file ends inside the binary data");
    in_.seekg(static_cast<std::streamoff>(n * bytes), std::ios::cur);
  }
  std::vector<double> reals(std::size_t n, std::size_t bytes, const std::string& where) {
    std::vector<double> out(n);
    if (!binary_) {
      for (double& x : out)
        if (!(in_ >> x)) fail(where + ": file ends inside the data or a value is not a number");
      return out;
    }
    start_block(where);
    std::string raw(n * bytes, '\0');
    in_.read(raw.data(), static_cast<std::streamsize>(raw.size()));
    if (static_cast<std::size_t>(in_.gcount()) != raw.size())
      fail(where + ": file ends inside the binary data");
    for (std::size_t i = 0; i < n; ++i) {
      char b[8];
      std::memcpy(b, &raw[bytes * i], bytes);
      if constexpr (std::endian::native == std::endian::little) std::reverse(b, b + bytes);
      if (bytes == 8) {
        std::memcpy(&out[i], b, 8);
      } else {
        float f;
        std::memcpy(&f, b, 4);
        out[i] = f;
      }
    }
    return out;
  }

  fs::path file_;
  std::ifstream in_;
  std::uintmax_t size_ = 0;
  bool binary_ = false;
};

// Median nearest-neighbour distance over a sample of particles: the rest spacing of a settled fluid.
double estimate_spacing(const std::vector<Vec3>& p) {
  if (p.size() < 2) return 0.0;
  const std::size_t samples = std::min<std::size_t>(p.size(), 64);
  std::vector<double> nearest;
  for (std::size_t s = 0; s < samples; ++s) {
    const std::size_t i = s * p.size() / samples;
    double best = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < p.size(); ++j)
      if (j != i) best = std::min(best, (p[j] - p[i]).squaredNorm());
    if (best > 0 && std::isfinite(best)) nearest.push_back(std::sqrt(best));
  }
  if (nearest.empty()) return 0.0;
  std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
  return nearest[nearest.size() / 2];
}

// ---- drawing -------------------------------------------------------------------------------------------

constexpr Rgb kBackground = {255, 255, 255};
constexpr Rgb kText = {40, 40, 48};
constexpr std::array<double, 3> kClothDry = {178, 192, 218};  // light grey-blue
constexpr std::array<double, 3> kClothWet = {62, 78, 118};    // the same cloth soaked

std::string format_number(double x, const char* format) {
  char buf[32];
  std::snprintf(buf, sizeof buf, format, x);
  return buf;
}

// Orthographic camera: screen right/up and the direction toward the viewer (larger depth = nearer).
struct Camera {
  Vec3 right, up, toward;
  double scale = 1.0;  // pixels per metre
  double u0 = 0, v0 = 0;
  double px0 = 0, py0 = 0;  // pixel position of (u0, v0)

  // Pixel coordinates (x right, y down, pixel centres at +0.5) and depth of p.
  Vec3 project(const Vec3& p) const {
    return {px0 + (p.dot(right) - u0) * scale, py0 - (p.dot(up) - v0) * scale, p.dot(toward)};
  }
};

Camera camera_axes(View view) {
  Camera c;
  c.right = Vec3::UnitX();
  if (view == View::side) {
    c.up = Vec3::UnitY();
    c.toward = Vec3::UnitZ();
  } else {
    c.up = -Vec3::UnitZ();
    c.toward = Vec3::UnitY();
  }
  return c;
}

struct Rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
};

class Canvas {
 public:
  Canvas(int w, int h)
      : img(w, h, kBackground[0], kBackground[1], kBackground[2]),
        depth_(static_cast<std::size_t>(w) * h, -std::numeric_limits<double>::infinity()) {}

  // Writes colour c at (x, y) when depth d is nearer than what is there.
  void plot(int x, int y, double d, const Rgb& c) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    double& z = depth_[static_cast<std::size_t>(y) * img.width + x];
    if (d <= z) return;
    z = d;
    img.set(x, y, c[0], c[1], c[2]);
  }

  bool visible(int x, int y, double d) const {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return false;
    return d > depth_[static_cast<std::size_t>(y) * img.width + x];
  }

  RgbImage img;

 private:
  std::vector<double> depth_;
};

Rgb cloth_colour(double shade, double wet) {
  Rgb c;
  for (int k = 0; k < 3; ++k)
    c[k] = static_cast<uint8_t>(
        std::clamp(shade * (kClothDry[k] + wet * (kClothWet[k] - kClothDry[k])), 0.0, 255.0));
  return c;
}

double clamp01(double s) {
  return std::isfinite(s) ? std::clamp(s, 0.0, 1.0) : 0.0;
}

// A line from a to b (pixel coordinates with depth) stamped with a square brush of half-width `half`.
template <class ColourAt>
void draw_line(Canvas& cv, const Vec3& a, const Vec3& b, int half, ColourAt&& colour_at) {
  const double len = std::max(std::abs(b.x() - a.x()), std::abs(b.y() - a.y()));
  const int steps = std::max(1, static_cast<int>(std::ceil(len)));
  for (int i = 0; i <= steps; ++i) {
    const double t = static_cast<double>(i) / steps;
    const Vec3 p = a + t * (b - a);
    const Rgb c = colour_at(t);
    const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
    for (int dy = -half; dy <= half; ++dy)
      for (int dx = -half; dx <= half; ++dx) cv.plot(x + dx, y + dy, p.z(), c);
  }
}

void draw_mesh(Canvas& cv, const Camera& cam, const RenderMesh& m, int line_half) {
  const Vec3 light = (0.35 * cam.right + 0.6 * cam.up + cam.toward).normalized();
  std::vector<Vec3> q(m.vertices.size());
  for (std::size_t i = 0; i < q.size(); ++i) q[i] = cam.project(m.vertices[i]);
  const bool wet = m.saturation.size() == m.vertices.size();
  for (const Tri& t : m.triangles) {
    const Vec3 n = (m.vertices[t[1]] - m.vertices[t[0]]).cross(m.vertices[t[2]] - m.vertices[t[0]]);
    const double nn = n.norm();
    if (!(nn > 0)) continue;
    const Vec3 unit = n / nn;
    const double shade = 0.45 + 0.55 * std::abs(unit.dot(light));  // two-sided
    const double s[3] = {wet ? clamp01(m.saturation[t[0]]) : 0.0, wet ? clamp01(m.saturation[t[1]]) : 0.0,
                         wet ? clamp01(m.saturation[t[2]]) : 0.0};
    const Vec3 &a = q[t[0]], &b = q[t[1]], &c = q[t[2]];
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (std::abs(area) > 1e-12) {
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
      const int x1 = std::min(cv.img.width - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
      const int y1 =
          std::min(cv.img.height - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
          const double px = x + 0.5, py = y + 0.5;
          const double w0 = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) / area;
          const double w1 = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) / area;
          const double w2 = 1.0 - w0 - w1;
          if (w0 < 0 || w1 < 0 || w2 < 0) continue;
          cv.plot(x, y, w0 * a.z() + w1 * b.z() + w2 * c.z(),
                  cloth_colour(shade, w0 * s[0] + w1 * s[1] + w2 * s[2]));
        }
    }
    // A sheet seen (nearly) edge-on covers almost no pixel centres: draw its edges so it reads as a line.
    if (std::abs(unit.dot(cam.toward)) < 0.25)
      for (int e = 0; e < 3; ++e) {
        const int i = t[e], j = t[(e + 1) % 3];
        const double si = s[e], sj = s[(e + 1) % 3];
        draw_line(cv, q[i], q[j], line_half,
                  [&](double u) { return cloth_colour(shade, si + u * (sj - si)); });
      }
  }
}

// Particles are points: one shows when its centre is in front of the meshes drawn so far. Testing the disc
// pixel by pixel instead would let the lower half of a disc as wide as the spacing poke through a sheet seen
// at a grazing angle, which the particle rests on much closer than its radius.
std::vector<char> centres_visible(const Canvas& cv, const Camera& cam, const RenderParticles& p) {
  std::vector<char> out(p.positions.size());
  for (std::size_t i = 0; i < out.size(); ++i) {
    const Vec3 c = cam.project(p.positions[i]);
    out[i] = c.allFinite() &&
             cv.visible(static_cast<int>(std::floor(c.x())), static_cast<int>(std::floor(c.y())), c.z());
  }
  return out;
}

void draw_particles(Canvas& cv, const Camera& cam, const RenderParticles& p, const std::vector<char>& visible,
                    double radius, double lo, double hi) {
  const double r2 = radius * radius;
  const int reach = static_cast<int>(std::ceil(radius));
  for (std::size_t i = 0; i < p.positions.size(); ++i) {
    if (!visible[i]) continue;
    const Vec3 c = cam.project(p.positions[i]);
    const double speed = i < p.velocities.size() ? p.velocities[i].norm() : lo;
    const Rgb colour = speed_colour(hi > lo ? (speed - lo) / (hi - lo) : 0.0);
    const int cx = static_cast<int>(std::floor(c.x())), cy = static_cast<int>(std::floor(c.y()));
    cv.plot(cx, cy, c.z() + radius / cam.scale, colour);  // a disc below a pixel still shows
    for (int y = cy - reach; y <= cy + reach; ++y)
      for (int x = cx - reach; x <= cx + reach; ++x) {
        const double dx = x + 0.5 - c.x(), dy = y + 0.5 - c.y();
        const double d2 = dx * dx + dy * dy;
        if (d2 > r2) continue;
        cv.plot(x, y, c.z() + std::sqrt(r2 - d2) / cam.scale, colour);  // the front of a sphere
      }
  }
}

void draw_legend(RgbImage& img, const Rect& area, int font, double lo, double hi) {
  const std::string title = "m/s";
  const int bar_w = 8 * font;
  const int top = area.y0 + 2 * kGlyphHeight * font;
  const int bottom = area.y1 - kGlyphHeight * font / 2;
  const int bar_h = std::min(bottom - top, std::max(40, (area.y1 - area.y0) * 2 / 3));
  if (bar_h < 8) return;
  const int x = area.x0;
  draw_text(img, x, area.y0, title, font, kText);
  for (int y = 0; y < bar_h; ++y) {
    const Rgb c = speed_colour(1.0 - static_cast<double>(y) / std::max(1, bar_h - 1));
    fill_rect(img, x, top + y, x + bar_w, top + y + 1, c);
  }
  fill_rect(img, x - 1, top - 1, x + bar_w + 1, top, kText);
  fill_rect(img, x - 1, top + bar_h, x + bar_w + 1, top + bar_h + 1, kText);
  fill_rect(img, x - 1, top, x, top + bar_h, kText);
  fill_rect(img, x + bar_w, top, x + bar_w + 1, top + bar_h, kText);
  const int label_x = x + bar_w + 3 * font;
  draw_text(img, label_x, top - kGlyphHeight * font / 2, format_number(hi, "%.3g"), font, kText);
  draw_text(img, label_x, top + bar_h - kGlyphHeight * font / 2, format_number(lo, "%.3g"), font, kText);
}

}  // namespace

std::array<uint8_t, 3> speed_colour(double t) {
  static constexpr std::array<std::array<double, 3>, 4> ramp = {{
      {30, 60, 200},   // blue
      {0, 200, 230},   // cyan
      {250, 220, 40},  // yellow
      {215, 40, 30},   // red
  }};
  t = clamp01(t) * 3.0;
  const int k = std::min(2, static_cast<int>(t));
  const double f = t - k;
  std::array<uint8_t, 3> c;
  for (int i = 0; i < 3; ++i)
    c[i] = static_cast<uint8_t>(std::lround(ramp[k][i] + f * (ramp[k + 1][i] - ramp[k][i])));
  return c;
}

RenderScene load_frame(const fs::path& dir, int frame) {
  if (frame < -1)
    throw std::invalid_argument("frame " + std::to_string(frame) + ": expected >= 0, or -1 for the last");
  if (!fs::is_directory(dir)) throw std::runtime_error(dir.string() + ": no such directory");
  const fs::path frames_dir = fs::is_directory(dir / "frames") ? dir / "frames" : dir;
  const auto participants = scan_frames(frames_dir);
  if (participants.empty())
    throw std::runtime_error(frames_dir.string() + ": no frame files (<participant>_<frame, 5 digits>.vtk, .ply or .obj)");

  if (frame == -1) {
    const ParticipantFrames& first = participants.begin()->second;
    const auto& candidates = first.frames();
    for (auto it = candidates.rbegin(); it != candidates.rend() && frame == -1; ++it)
      if (std::all_of(participants.begin(), participants.end(),
                      [&](const auto& p) { return p.second.has(it->first); }))
        frame = it->first;
    if (frame == -1) throw std::runtime_error(frames_dir.string() + ": no frame that every participant has");
  }

  RenderScene scene;
  scene.frame = frame;
  for (const auto& [name, files] : participants) {
    const fs::path file = frame_file(frames_dir, name, frame, files.extension());
    if (!fs::is_regular_file(file))
      throw std::runtime_error(file.string() + ": missing (frame " + std::to_string(frame) +
                               " of participant '" + name + "')");
    const fs::path vtk = frame_file(frames_dir, name, frame, ".vtk");
    if (std::isnan(scene.time))
      scene.time = file.extension() == ".ply" ? series_time(frames_dir, name, file.filename().string(), ".ply.series")
                                              : series_time(frames_dir, name, vtk.filename().string());
    if (files.mesh()) {
      ObjMesh obj = read_mesh_obj(file);
      RenderMesh m{name, std::move(obj.vertices), std::move(obj.triangles), {}};
      if (fs::is_regular_file(vtk)) {
        m.saturation = VtkScalarScanner(vtk).find("saturation");
        if (!m.saturation.empty() && m.saturation.size() != m.vertices.size())
          throw std::runtime_error(vtk.string() + ": " + std::to_string(m.saturation.size()) +
                                   " saturation values for the " + std::to_string(m.vertices.size()) +
                                   " vertices of " + file.filename().string());
      }
      scene.meshes.push_back(std::move(m));
    } else {
      ParticleFrame pf = read_particles(file);
      if (pf.velocities.size() != pf.positions.size())
        throw std::runtime_error(file.string() + ": no velocity array");
      const double spacing = estimate_spacing(pf.positions);
      scene.particles.push_back({name, std::move(pf.positions), std::move(pf.velocities), spacing});
    }
  }
  return scene;
}

RgbImage render(const RenderScene& scene, View view, int width, int height, const RenderStyle& style) {
  if (width < 1 || height < 1)
    throw std::invalid_argument("render: image size " + std::to_string(width) + " x " +
                                std::to_string(height) + " must be positive");
  Canvas cv(width, height);
  Camera cam = camera_axes(view);

  // Bounds in screen coordinates (u right, v up), particles inflated by half their spacing.
  Aabb box;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const RenderParticles& p : scene.particles)
    for (std::size_t i = 0; i < p.positions.size(); ++i) {
      const Vec3 s(p.positions[i].dot(cam.right), p.positions[i].dot(cam.up), 0.0);
      if (!s.allFinite()) continue;
      Aabb one;
      one.add(s);
      one.inflate(0.5 * p.spacing);
      box.add(one.lo);
      box.add(one.hi);
      const double speed = i < p.velocities.size() ? p.velocities[i].norm() : 0.0;
      if (std::isfinite(speed)) lo = std::min(lo, speed), hi = std::max(hi, speed);
    }
  const bool have_particles = hi >= lo;
  for (const RenderMesh& m : scene.meshes)
    for (const Vec3& v : m.vertices)
      if (v.allFinite()) box.add(Vec3(v.dot(cam.right), v.dot(cam.up), 0.0));
  if (box.empty()) return std::move(cv.img);

  // Layout: caption on top, colour bar on the right, the rest for the picture; dropped when too small.
  const int font = std::max(1, std::min(width, height) / 300);
  const int margin = std::max(2, std::min(width, height) / 25);
  std::string caption;
  if (style.caption && scene.frame >= 0) {
    caption = "frame " + std::to_string(scene.frame);
    if (std::isfinite(scene.time)) caption += "   t = " + format_number(scene.time, "%.4g") + " s";
  }
  const int caption_h = caption.empty() ? 0 : (kGlyphHeight + 4) * font;
  int legend_w = 0;
  if (style.legend && have_particles)
    legend_w = 11 * font +
               std::max({text_width(format_number(lo, "%.3g"), font),
                         text_width(format_number(hi, "%.3g"), font), text_width("m/s", font)}) +
               margin;
  Rect plot{margin, margin + caption_h, width - margin - legend_w, height - margin};
  if (plot.width() < width / 2 || plot.height() < height / 2) {
    caption.clear();
    legend_w = 0;
    plot = {margin, margin, width - margin, height - margin};
  }
  if (plot.width() < 1 || plot.height() < 1) plot = {0, 0, width, height};

  const double du = box.hi.x() - box.lo.x(), dv = box.hi.y() - box.lo.y();
  if (du > 0 || dv > 0)
    cam.scale = std::min(du > 0 ? plot.width() / du : std::numeric_limits<double>::infinity(),
                         dv > 0 ? plot.height() / dv : std::numeric_limits<double>::infinity());
  cam.u0 = 0.5 * (box.lo.x() + box.hi.x());
  cam.v0 = 0.5 * (box.lo.y() + box.hi.y());
  cam.px0 = 0.5 * (plot.x0 + plot.x1);
  cam.py0 = 0.5 * (plot.y0 + plot.y1);

  const int line_half = std::max(1, font / 2);
  for (const RenderMesh& m : scene.meshes) draw_mesh(cv, cam, m, line_half);
  const double max_radius = std::max(2.0, 0.015 * std::min(width, height));
  std::vector<std::vector<char>> visible;
  for (const RenderParticles& p : scene.particles) visible.push_back(centres_visible(cv, cam, p));
  for (std::size_t k = 0; k < scene.particles.size(); ++k) {
    const RenderParticles& p = scene.particles[k];
    const double radius = p.spacing > 0 ? std::clamp(0.5 * p.spacing * cam.scale, 1.5, max_radius) : 2.0;
    draw_particles(cv, cam, p, visible[k], radius, lo, hi);
  }

  if (!caption.empty()) draw_text(cv.img, margin, margin / 2, caption, font, kText);
  if (legend_w > 0) draw_legend(cv.img, {plot.x1 + margin, plot.y0, width - margin, plot.y1}, font, lo, hi);
  return std::move(cv.img);
}

}  // namespace drench
