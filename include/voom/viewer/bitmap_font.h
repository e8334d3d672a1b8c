#pragma once
// A built-in 5x7 bitmap font for legends and captions, drawn straight into an image
// (no font files, no text rendering library; deterministic to the pixel).
#include <string>

#include <opencv2/core/mat.hpp>

namespace voom::viewer {

constexpr int kGlyphWidth = 5;
constexpr int kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6;  // glyph width plus one column of spacing

// True when `c` has a glyph (A-Z a-z 0-9 space and . , : ; - _ ( ) / + = # % ' ! ? * < > [ ]);
// other characters draw as a hollow box.
bool HasGlyph(char c);
// Whether the pixel (x, y) of the glyph of `c` is set, x in [0, 5), y in [0, 7).
bool GlyphPixel(char c, int x, int y);

// Draws `text` on a BGR image with its top-left corner at (x, y), each font pixel a
// scale x scale block; pixels outside the image are clipped. Returns the text width in
// image pixels.
int DrawText(cv::Mat& image_bgr, const std::string& text, int x, int y, int scale, const cv::Vec3b& color_bgr);
int TextWidth(const std::string& text, int scale);

}  // namespace voom::viewer
