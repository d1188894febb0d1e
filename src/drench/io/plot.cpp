#include "drench/io/plot.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>

#include "drench/io/text.hpp"

namespace drench {
namespace {

constexpr Rgb kInk = {40, 40, 48};
constexpr Rgb kGrid = {225, 225, 232};
constexpr Rgb kPalette[] = {{31, 119, 180}, {214, 39, 40},  {44, 160, 44}, {148, 103, 189},
                            {255, 127, 14}, {23, 190, 207}, {140, 86, 75}, {227, 119, 194}};

bool placeable(double x, double y) {
  return std::isfinite(x) && std::isfinite(y) && x > 0 && y > 0;
}

// [lo, hi] in log10, whole decades, at least one decade wide.
struct Decades {
  int lo = 0, hi = 1;
  double at(double v) const { return (std::log10(v) - lo) / (hi - lo); }  // 0..1 across the axis
};

Decades fit(double lo, double hi) {
  if (!(lo <= hi)) return {};
  Decades d{static_cast<int>(std::floor(std::log10(lo))), static_cast<int>(std::ceil(std::log10(hi)))};
  if (d.hi <= d.lo) d.hi = d.lo + 1;
  return d;
}

std::string decade_label(int k) {
  if (k >= -3 && k <= 3) {
    char buf[16];
    std::snprintf(buf, sizeof buf, "%g", std::pow(10.0, k));
    return buf;
  }
  return "1e" + std::to_string(k);
}

std::string tick_label(double v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

// A line of `half`-pixel half width from (x0, y0) to (x1, y1).
void draw_segment(RgbImage& img, double x0, double y0, double x1, double y1, int half, const Rgb& c) {
  const int steps = std::max(1, static_cast<int>(std::ceil(std::max(std::abs(x1 - x0), std::abs(y1 - y0)))));
  for (int s = 0; s <= steps; ++s) {
    const double t = static_cast<double>(s) / steps;
    const int x = static_cast<int>(std::lround(x0 + t * (x1 - x0))),
              y = static_cast<int>(std::lround(y0 + t * (y1 - y0)));
    fill_rect(img, x - half, y - half, x + half + 1, y + half + 1, c);
  }
}

struct Frame {
  int x0, y0, x1, y1;  // the plot area in pixels
  Decades dx, dy;
  double px(double x) const { return x0 + dx.at(x) * (x1 - x0); }
  double py(double y) const { return y1 - dy.at(y) * (y1 - y0); }
};

// Grid lines at 1..9 x 10^k, labels at the decades (and at 2 and 5 when the axis spans at most two decades).
void draw_axes(RgbImage& img, const Frame& f, int font) {
  constexpr Rgb kMinor = {242, 242, 246};
  const bool few_x = f.dx.hi - f.dx.lo <= 2, few_y = f.dy.hi - f.dy.lo <= 2;
  for (int k = f.dx.lo; k <= f.dx.hi; ++k)
    for (int m = 1; m <= (k < f.dx.hi ? 9 : 1); ++m) {
      const double v = m * std::pow(10.0, k);
      const int x = static_cast<int>(std::lround(f.px(v)));
      fill_rect(img, x, f.y0, x + 1, f.y1, m == 1 ? kGrid : kMinor);
      if (m != 1 && !(few_x && (m == 2 || m == 5))) continue;
      const std::string l = m == 1 ? decade_label(k) : tick_label(v);
      draw_text(img, x - text_width(l, font) / 2, f.y1 + 3 * font, l, font, kInk);
    }
  for (int k = f.dy.lo; k <= f.dy.hi; ++k)
    for (int m = 1; m <= (k < f.dy.hi ? 9 : 1); ++m) {
      const double v = m * std::pow(10.0, k);
      const int y = static_cast<int>(std::lround(f.py(v)));
      fill_rect(img, f.x0, y, f.x1, y + 1, m == 1 ? kGrid : kMinor);
      if (m != 1 && !(few_y && (m == 2 || m == 5))) continue;
      const std::string l = m == 1 ? decade_label(k) : tick_label(v);
      draw_text(img, f.x0 - text_width(l, font) - 2 * font, y - kGlyphHeight * font / 2, l, font, kInk);
    }
  fill_rect(img, f.x0, f.y0, f.x1 + 1, f.y0 + 1, kInk);
  fill_rect(img, f.x0, f.y1, f.x1 + 1, f.y1 + 1, kInk);
  fill_rect(img, f.x0, f.y0, f.x0 + 1, f.y1 + 1, kInk);
  fill_rect(img, f.x1, f.y0, f.x1 + 1, f.y1 + 1, kInk);
}

void draw_series(RgbImage& img, const Frame& f, const PlotSeries& s, const Rgb& c, int font) {
  bool have_last = false;
  double lx = 0, ly = 0;
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    if (!placeable(s.x[i], s.y[i])) {
      have_last = false;
      continue;
    }
    const double x = f.px(s.x[i]), y = f.py(s.y[i]);
    if (have_last) draw_segment(img, lx, ly, x, y, std::max(1, font / 2), c);
    const int m = 2 * font + 1;
    fill_rect(img, static_cast<int>(x) - m, static_cast<int>(y) - m, static_cast<int>(x) + m + 1,
              static_cast<int>(y) + m + 1, c);
    lx = x, ly = y, have_last = true;
  }
}

void draw_legend(RgbImage& img, const Frame& f, const std::vector<PlotSeries>& series, int font) {
  int w = 0;
  for (const auto& s : series) w = std::max(w, text_width(s.label, font));
  const int line = (kGlyphHeight + 4) * font, swatch = 4 * font;
  const int x = f.x1 - w - swatch - 6 * font, y = f.y0 + 2 * font;
  fill_rect(img, x - 2 * font, y - 2 * font, f.x1 - font, y + line * static_cast<int>(series.size()) + font,
            {255, 255, 255});
  for (std::size_t i = 0; i < series.size(); ++i) {
    const Rgb& c = kPalette[i % std::size(kPalette)];
    const int yy = y + static_cast<int>(i) * line;
    fill_rect(img, x, yy + font, x + swatch, yy + font + swatch, c);
    draw_text(img, x + swatch + 2 * font, yy, series[i].label, font, kInk);
  }
}

}  // namespace

RgbImage plot_loglog(const PlotSpec& spec, int width, int height) {
  if (width < 120 || height < 120)
    throw std::invalid_argument("plot_loglog: a picture of at least 120 x 120 pixels");
  double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
  for (const auto& s : spec.series) {
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("plot_loglog: series '" + s.label + "': x and y differ in length");
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!placeable(s.x[i], s.y[i])) continue;
      xlo = std::min(xlo, s.x[i]), xhi = std::max(xhi, s.x[i]);
      ylo = std::min(ylo, s.y[i]), yhi = std::max(yhi, s.y[i]);
    }
  }
  const int font = std::max(1, std::min(width, height) / 300);
  RgbImage img(width, height);
  const int label_w = text_width("1e-10", font) + 4 * font, line = (kGlyphHeight + 4) * font;
  Frame f{label_w + 2 * font, 3 * line,      width - label_w / 2 - 2 * font,
          height - 3 * line,  fit(xlo, xhi), fit(ylo, yhi)};
  draw_text(img, f.x0, font * 2, spec.title, font, kInk);
  draw_text(img, 2 * font, 2 * font + line, spec.y_label, font, kInk);
  draw_text(img, (f.x0 + f.x1 - text_width(spec.x_label, font)) / 2, height - line, spec.x_label, font, kInk);
  draw_axes(img, f, font);
  if (!(xlo <= xhi)) {
    const std::string note = "no positive values";
    draw_text(img, (f.x0 + f.x1 - text_width(note, font)) / 2, (f.y0 + f.y1) / 2, note, font, kInk);
    return img;
  }
  for (std::size_t i = 0; i < spec.series.size(); ++i)
    draw_series(img, f, spec.series[i], kPalette[i % std::size(kPalette)], font);
  if (spec.legend) draw_legend(img, f, spec.series, font);
  return img;
}

}  // namespace drench
