#pragma once
// Text and filled rectangles on an RgbImage, for the captions and legends of `drench render` and the
// study plots: a 5 x 7 bitmap font of the digits, the lower-case letters and a little punctuation.
#include <array>
#include <cstdint>
#include <string>

#include "drench/io/png.hpp"

namespace drench {

using Rgb = std::array<uint8_t, 3>;

constexpr int kGlyphAdvance = 6;  // columns per character, including the gap (× scale)
constexpr int kGlyphHeight = 7;   // rows per character (× scale)

// Width in pixels of `s` drawn at `scale`.
int text_width(const std::string& s, int scale);

// Draws `s` with its top-left corner at (x, y), each font pixel a scale x scale square. Upper-case letters
// are drawn as lower-case ones; characters outside the font (space among them) are left blank.
void draw_text(RgbImage& img, int x, int y, const std::string& s, int scale, const Rgb& colour);

// Fills the pixels x0 <= x < x1, y0 <= y < y1 (clipped to the image).
void fill_rect(RgbImage& img, int x0, int y0, int x1, int y1, const Rgb& c);

}  // namespace drench
