// PNG files with libpng, for the controller (which links no image library beyond it): the
// taught image read as gray, 8- or 16-bit as stored; colour converted to gray with OpenCV's
// BT.601 weights and rounding (so the tools, which read other formats with OpenCV, agree).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "image.hpp"

namespace phomo {

struct GrayImage {
  int width = 0, height = 0;
  PixelType type = PixelType::u8;  // u8 or u16
  std::vector<std::uint16_t> storage;  // 16-bit aligned; an 8-bit image packs two pixels per entry
  const std::uint8_t* data() const { return reinterpret_cast<const std::uint8_t*>(storage.data()); }
  std::uint8_t* data() { return reinterpret_cast<std::uint8_t*>(storage.data()); }
  std::size_t stride() const { return static_cast<std::size_t>(width) * pixel_bytes(type); }
  ImageView view() const { return ImageView{data(), width, height, stride(), type}; }
};

// Throws std::runtime_error with one line naming the file: missing, not a PNG, damaged.
GrayImage read_png_gray(const std::string& path);
// An 8- or 16-bit gray view (u8 or u16) to path; throws on failure.
void write_png_gray(const std::string& path, const ImageView& image);

}  // namespace phomo
