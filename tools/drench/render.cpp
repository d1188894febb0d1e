// drench render: a picture of one frame of a run (particles coloured by speed, cloth shaded), for the README
// and for a quick look without ParaView.
#include "render.hpp"

#include <cctype>
#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "commands.hpp"
#include "drench/io/png.hpp"
#include "drench/io/render.hpp"

namespace drench::cli {
namespace {

View parse_view(const std::string& view) {
  if (view == "side") return View::side;
  if (view == "top") return View::top;
  throw std::invalid_argument("--view: expected side or top, got '" + view + "'");
}

void check_options(const RenderOptions& o) {
  if (o.dir.empty()) throw std::invalid_argument("DIR: the run directory is missing");
  if (o.frame < -1)
    throw std::invalid_argument("--frame: expected a frame number >= 0, got " + std::to_string(o.frame));
  parse_view(o.view);
  if (o.output.empty()) throw std::invalid_argument("-o: the output file is missing");
  std::string ext = std::filesystem::path(o.output).extension().string();
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (ext != ".png") throw std::invalid_argument("-o " + o.output + ": expected a .png file");
  constexpr int kMaxSide = 16384;
  if (o.width < 16 || o.width > kMaxSide)
    throw std::invalid_argument("--width: expected 16 to 16384 pixels, got " + std::to_string(o.width));
  if (o.height < 16 || o.height > kMaxSide)
    throw std::invalid_argument("--height: expected 16 to 16384 pixels, got " + std::to_string(o.height));
}

}  // namespace

int render_command(const RenderOptions& o) {
  try {
    as_input([&] { check_options(o); });
    const RenderScene scene = as_input([&] { return load_frame(o.dir, o.frame); });
    const RgbImage picture = render(scene, parse_view(o.view), o.width, o.height);
    as_input([&] { write_png(o.output, picture); });
    std::size_t particles = 0, triangles = 0;
    for (const RenderParticles& p : scene.particles) particles += p.positions.size();
    for (const RenderMesh& m : scene.meshes) triangles += m.triangles.size();
    std::cout << "wrote " << o.output << ": frame " << scene.frame << ", " << o.view << " view, " << particles
              << " particles, " << triangles << " triangles\n";
    return 0;
  } catch (const BadInput& e) {
    std::cerr << "drench render: " << e.what() << "\n";
    return 2;
  }
}

}  // namespace drench::cli
