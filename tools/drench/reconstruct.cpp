// drench reconstruct: surface reconstruction of a particle file or a `{}` sequence of them, contact-aware
// against a cloth mesh (paper §4); option names, units and sequences after splashsurf.
#include "drench/surface/reconstruct.hpp"

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "commands.hpp"
#include "drench/geometry/triangle_triangle.hpp"
#include "drench/io/frame_pattern.hpp"
#include "drench/io/frames.hpp"
#include "drench/io/obj.hpp"
#include "drench/io/ply.hpp"
#include "drench/io/png.hpp"
#include "drench/surface/cross_section.hpp"

namespace drench::cli {
namespace {

std::string lower_extension(const std::filesystem::path& p) {
  std::string e = p.extension().string();
  for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
  return e;
}

void write_surface(const std::filesystem::path& file, const SurfaceMesh& m) {
  const std::string e = lower_extension(file);
  if (e == ".obj") return write_mesh_obj(file, m.vertices, m.triangles);
  if (e == ".ply") return write_mesh_ply(file, m.vertices, m.triangles);
  if (e == ".vtk") return write_mesh_vtk(file, m.vertices, m.triangles);
  throw std::invalid_argument("output " + file.string() + ": unknown extension '" + e +
                              "' (expected .obj, .ply or .vtk)");
}

int axis_of(const std::string& a) {
  if (a == "x") return 0;
  if (a == "y") return 1;
  if (a == "z") return 2;
  throw std::invalid_argument("--section-axis: expected x, y or z, got '" + a + "'");
}

// Checks the options and turns them into ReconstructParams (before any file is read).
ReconstructParams params_of(const ReconstructOptions& o) {
  const std::string out_ext = lower_extension(o.output);
  if (out_ext != ".obj" && out_ext != ".ply" && out_ext != ".vtk")
    throw std::invalid_argument("-o " + o.output + ": unknown extension '" + out_ext +
                                "' (expected .obj, .ply or .vtk)");
  if (!o.section_png.empty()) axis_of(o.section_axis);
  if (is_frame_pattern(o.particles) != is_frame_pattern(o.output))
    throw std::invalid_argument("'" + o.particles + "' -o '" + o.output +
                                "': a frame sequence needs '{}' in both the particle files and -o");
  if (is_frame_pattern(o.particles) && !o.section_png.empty())
    throw std::invalid_argument("--section-png takes a single particle file, not the sequence '" +
                                o.particles + "'");
  if (!is_frame_pattern(o.particles) && !std::filesystem::is_regular_file(o.particles))
    throw std::invalid_argument("particle file " + o.particles + " does not exist");
  if (is_frame_pattern(o.cloth) && !is_frame_pattern(o.particles))
    throw std::invalid_argument("--cloth " + o.cloth +
                                ": a '{}' cloth needs a '{}' sequence of particle files");
  if (!o.cloth.empty() && !is_frame_pattern(o.cloth) && !std::filesystem::is_regular_file(o.cloth))
    throw std::invalid_argument("--cloth " + o.cloth + ": no such file");
  ReconstructParams p;
  p.particle_radius = o.particle_radius;
  p.smoothing_length = o.smoothing_length;
  p.cube_size = o.cube_size;
  p.surface_threshold = o.surface_threshold;
  p.contact_aware = !o.no_contact;
  p.guarantee = !o.no_guarantee;
  p.sparse = !o.dense;
  p.contact_delta = o.contact_delta;
  if (o.contact_delta_set && !(o.contact_delta >= 0))
    throw std::invalid_argument("--contact-delta must be >= 0 (got " + std::to_string(o.contact_delta) + ")");
  return p;
}

nlohmann::json stats_json(const Reconstruction& rec, bool contact_aware) {
  const ReconstructStats& s = rec.stats;
  return {{"particles", s.particles},
          {"vertices", rec.mesh.vertices.size()},
          {"triangles", rec.mesh.triangles.size()},
          {"contact_aware", contact_aware},
          {"grid_nodes", s.grid_nodes},
          {"blocks", s.blocks},
          {"stored_nodes", s.stored_nodes},
          {"computed_nodes", s.computed_nodes},
          {"near_cloth_nodes", s.near_cloth_nodes},
          {"delta_reset_nodes", s.delta_reset_nodes},
          {"tested_contributions", s.tested_contributions},
          {"occluded_contributions", s.occluded_contributions},
          {"repair_passes", s.repair_passes},
          {"repair_reset_nodes", s.repair_reset_nodes},
          {"seconds", s.seconds_total},
          {"cpu_seconds", s.cpu_seconds},
          {"seconds_field", s.seconds_field},
          {"seconds_marching", s.seconds_marching},
          {"seconds_repair", s.seconds_repair}};
}

// Plain (left) against contact-aware (right), cut by the plane x[axis] = at.
void write_section(const ReconstructOptions& o, const ReconstructParams& p,
                   const std::vector<Vec3>& particles, const ObjMesh& cloth, const Reconstruction& rec) {
  SectionView view;
  view.axis = axis_of(o.section_axis);
  view.at = o.section_at;
  Aabb box;
  for (const Vec3& x : particles) box.add(x);
  box.inflate(4 * o.particle_radius);
  view.lo = box.lo;
  view.hi = box.hi;
  view.width = o.section_width;
  ReconstructParams other = p;
  other.contact_aware = !p.contact_aware;
  const Reconstruction rec2 = reconstruct(particles, other, cloth.vertices, cloth.triangles);
  const Reconstruction& plain = p.contact_aware ? rec2 : rec;
  const Reconstruction& aware = p.contact_aware ? rec : rec2;
  auto picture = [&](const Reconstruction& r) {
    return cross_section(view, particles, o.particle_radius,
                         {{cloth.vertices, cloth.triangles, {0, 0, 0}, 3},
                          {r.mesh.vertices, r.mesh.triangles, {20, 70, 200}, 2}});
  };
  write_png(o.section_png, side_by_side(picture(plain), picture(aware)));
}

// One particle file to one surface file; prints its line (or JSON object).
void reconstruct_file(const ReconstructOptions& o, const ReconstructParams& p, const ObjMesh& cloth,
                      const std::filesystem::path& in, const std::filesystem::path& out) {
  const std::vector<Vec3> particles = as_input([&] { return read_particles(in).positions; });
  const Reconstruction rec = reconstruct(particles, p, cloth.vertices, cloth.triangles);
  as_input([&] { write_surface(out, rec.mesh); });
  nlohmann::json j = stats_json(rec, p.contact_aware && !cloth.triangles.empty());
  if (!cloth.triangles.empty())
    j["intersections"] =
        count_intersecting_pairs(rec.mesh.vertices, rec.mesh.triangles, cloth.vertices, cloth.triangles);
  if (!o.section_png.empty()) {
    as_input([&] { write_section(o, p, particles, cloth, rec); });
    j["section_png"] = o.section_png;
  }
  if (o.json) {
    j["input"] = in.string();
    j["output"] = out.string();
    std::cout << j.dump() << "\n";
    return;
  }
  std::printf("%s: %zu particles -> %zu triangles in %.3f s (%s)", out.string().c_str(), rec.stats.particles,
              rec.mesh.triangles.size(), rec.stats.seconds_total,
              j["contact_aware"].get<bool>() ? "contact-aware" : "plain");
  if (j.contains("intersections"))
    std::printf(", %zu intersecting pairs with the cloth", j["intersections"].get<std::size_t>());
  std::printf("\n");
}

// A splashsurf-style sequence: every existing file of the pattern, each to -o's pattern with the same
// number (against --cloth's file of that number when it has a `{}`), then a series of the outputs with the
// inputs' times (from their series; else the frame number).
void reconstruct_sequence(const ReconstructOptions& o, const ReconstructParams& p, const ObjMesh& cloth) {
  const std::vector<PatternMatch> frames = as_input([&] { return match_frame_pattern(o.particles); });
  if (frames.empty()) throw BadInput("no particle file matches '" + o.particles + "'");
  const std::filesystem::path in_series = frame_pattern_series(o.particles);
  const auto times = as_input([&] {
    return std::filesystem::exists(in_series) ? read_series(in_series) : std::vector<FrameSeries::Entry>{};
  });
  std::vector<FrameSeries::Entry> listed;
  for (const PatternMatch& m : frames) {
    const std::filesystem::path out = fill_frame_pattern(o.output, m.number);
    if (!out.parent_path().empty()) as_input([&] { std::filesystem::create_directories(out.parent_path()); });
    if (is_frame_pattern(o.cloth)) {  // the cloth of the same frame
      const std::filesystem::path c = fill_frame_pattern(o.cloth, m.number);
      if (!std::filesystem::is_regular_file(c))
        throw BadInput("--cloth " + c.string() + ": no such file");
      reconstruct_file(o, p, as_input([&] { return read_mesh_obj(c); }), m.file, out);
    } else {
      reconstruct_file(o, p, cloth, m.file, out);
    }
    double time = std::stod(m.number);
    for (const auto& e : times)
      if (e.name == m.file.filename().string()) time = e.time;
    listed.push_back({-1, out.filename().string(), time});
    as_input([&] { write_series(frame_pattern_series(o.output), listed); });
  }
  if (!o.json)
    std::printf("%zu frames; series: %s\n", frames.size(), frame_pattern_series(o.output).string().c_str());
}

}  // namespace

int reconstruct(const ReconstructOptions& o) {
  // Everything checked before reading files or computing.
  const ReconstructParams p = as_input([&] { return params_of(o); });
  ObjMesh cloth;
  if (!o.cloth.empty() && !is_frame_pattern(o.cloth)) cloth = as_input([&] { return read_mesh_obj(o.cloth); });
  if (is_frame_pattern(o.particles))
    reconstruct_sequence(o, p, cloth);
  else
    reconstruct_file(o, p, cloth, o.particles, o.output);
  return 0;
}

}  // namespace drench::cli
