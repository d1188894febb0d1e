#pragma once
// Log-log line plots as pictures (the `drench study` picture: error against wall time), drawn with the
// project's own raster code (text.hpp) and written with write_png.
#include <string>
#include <vector>

#include "drench/io/png.hpp"

namespace drench {

// One curve: #N points (x[i], y[i]), joined in the given order and marked.
struct PlotSeries {
  std::string label;
  std::vector<double> x, y;  // same length
};

struct PlotSpec {
  std::string title, x_label, y_label;
  std::vector<PlotSeries> series;
  bool legend = true;  // a legend box in the top-right corner of the plot area
};

// Draws the series on log-log axes fitted to whole decades around every positive, finite point (points with
// a coordinate <= 0 or not finite cannot be placed and are left out), with decade grid lines and labels,
// one colour per series and a legend. An empty plot (no point to place) still has its frame, title and the
// note "no positive values". Throws std::invalid_argument when width or height is below 120 or a series'
// x and y differ in length.
RgbImage plot_loglog(const PlotSpec& spec, int width, int height);

}  // namespace drench
