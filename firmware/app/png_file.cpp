#include "png_file.hpp"

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace phomo {

namespace {

struct File {
  std::FILE* f = nullptr;
  ~File() {
    if (f) std::fclose(f);
  }
};

// libpng reports errors by longjmp: the message is kept for the exception thrown after it
struct ErrorText {
  char text[256] = "";
};
void on_error(png_structp png, png_const_charp msg) {
  auto* e = static_cast<ErrorText*>(png_get_error_ptr(png));
  std::snprintf(e->text, sizeof e->text, "%s", msg);
  png_longjmp(png, 1);
}
void on_warning(png_structp, png_const_charp) {}

// OpenCV's RGB -> gray (cvtColor): BT.601, in 15-bit fixed point for 8-bit images and in
// float for 16-bit ones, rounded to nearest: the same values it gives
constexpr std::uint32_t kR8 = 9798, kG8 = 19235, kB8 = 3735;

}  // namespace

// The libpng calls, each phase in a function of its own whose frame holds no C++ object:
// libpng's errors longjmp back to its setjmp (then: false, the message in err).
struct Header {
  int width = 0, height = 0, channels = 0, bytes = 0;
  std::size_t rowbytes = 0;
};
static bool read_header(png_structp png, png_infop info, std::FILE* f, Header* h) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_init_io(png, f);
  png_set_sig_bytes(png, 8);
  png_read_info(png, info);
  const int depth = png_get_bit_depth(png, info), colour = png_get_color_type(png, info);
  if (colour == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (colour == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  png_set_strip_alpha(png);            // alpha is ignored, as OpenCV's BGRA2GRAY does
  if (depth == 16) png_set_swap(png);  // PNG stores big-endian; the view reads native
  png_read_update_info(png, info);
  h->width = static_cast<int>(png_get_image_width(png, info));
  h->height = static_cast<int>(png_get_image_height(png, info));
  h->channels = png_get_channels(png, info);
  h->bytes = png_get_bit_depth(png, info) == 16 ? 2 : 1;
  h->rowbytes = png_get_rowbytes(png, info);
  return true;
}
static bool read_body(png_structp png, png_bytepp rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_image(png, rows);
  png_read_end(png, nullptr);
  return true;
}

GrayImage read_png_gray(const std::string& path) {
  File file;
  file.f = std::fopen(path.c_str(), "rb");
  if (!file.f) throw std::runtime_error(path + ": cannot read image");
  unsigned char sig[8];
  if (std::fread(sig, 1, 8, file.f) != 8 || png_sig_cmp(sig, 0, 8) != 0)
    throw std::runtime_error(path + ": not a PNG file (phomo-ctl reads PNG)");
  ErrorText err;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) throw std::runtime_error(path + ": out of memory");
  struct Release {
    png_structp* png;
    png_infop* info;
    ~Release() { png_destroy_read_struct(png, info, nullptr); }
  } release{&png, &info};
  Header h;
  if (!read_header(png, info, file.f, &h)) throw std::runtime_error(path + ": damaged PNG (" + err.text + ")");
  if (h.width <= 0 || h.height <= 0 || (h.channels != 1 && h.channels != 3) ||
      static_cast<std::size_t>(h.width) * h.height > (1u << 28))
    throw std::runtime_error(path + ": unsupported PNG layout");
  std::vector<std::uint8_t> pixels(h.rowbytes * h.height);
  std::vector<png_bytep> rows(h.height);
  for (int v = 0; v < h.height; ++v) rows[v] = pixels.data() + h.rowbytes * v;
  if (!read_body(png, rows.data())) throw std::runtime_error(path + ": damaged PNG (" + err.text + ")");

  GrayImage out;
  out.width = h.width;
  out.height = h.height;
  out.type = h.bytes == 2 ? PixelType::u16 : PixelType::u8;
  out.storage.assign((static_cast<std::size_t>(out.width) * out.height * h.bytes + 1) / 2, 0);
  std::uint8_t* dst = out.data();
  for (int v = 0; v < out.height; ++v) {
    const std::uint8_t* src = rows[v];
    if (h.channels == 1) {
      std::memcpy(dst + out.stride() * v, src, out.stride());
      continue;
    }
    for (int u = 0; u < out.width; ++u) {
      if (h.bytes == 1) {
        const std::uint8_t* p = src + 3 * u;  // PNG's order: R G B
        dst[out.stride() * v + u] = static_cast<std::uint8_t>((kR8 * p[0] + kG8 * p[1] + kB8 * p[2] + (1u << 14)) >> 15);
      } else {
        const std::uint16_t* p = reinterpret_cast<const std::uint16_t*>(src) + 3 * u;
        const float y = p[0] * 0.299f + p[1] * 0.587f + p[2] * 0.114f;
        reinterpret_cast<std::uint16_t*>(dst + out.stride() * v)[u] =
            static_cast<std::uint16_t>(std::min(65535L, std::max(0L, std::lrint(y))));
      }
    }
  }
  return out;
}

namespace {
bool write_all(png_structp png, png_infop info, std::FILE* f, const ImageView* image) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_init_io(png, f);
  const bool wide = image->type == PixelType::u16;
  png_set_IHDR(png, info, image->width, image->height, wide ? 16 : 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  if (wide) png_set_swap(png);
  for (int v = 0; v < image->height; ++v) png_write_row(png, const_cast<png_bytep>(image->row(v)));
  png_write_end(png, nullptr);
  return true;
}
}  // namespace

void write_png_gray(const std::string& path, const ImageView& image) {
  if (!image.consistent() || (image.type != PixelType::u8 && image.type != PixelType::u16))
    throw std::runtime_error(path + ": only 8- and 16-bit gray images are written");
  File file;
  file.f = std::fopen(path.c_str(), "wb");
  if (!file.f) throw std::runtime_error(path + ": cannot write");
  ErrorText err;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &err, on_error, on_warning);
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!info) throw std::runtime_error(path + ": out of memory");
  const bool ok = write_all(png, info, file.f, &image);
  png_destroy_write_struct(&png, &info);
  if (!ok) throw std::runtime_error(path + ": cannot write PNG (" + std::string(err.text) + ")");
  if (std::fflush(file.f) != 0 || std::ferror(file.f)) throw std::runtime_error(path + ": cannot write");
}

}  // namespace phomo
