// PNG through libpng's simplified API (png_image_*), which reports errors in
// a message string instead of longjmp-ing through C++ frames.
#include <png.h>

#include <stdexcept>
#include <string>

#include "clap/common/files.h"
#include "clap/viz/image_io.h"
#include "internal.h"

namespace clap::viz {

void detail::check_image(const robot::Image& image, const std::string& what) {
  if (image.width <= 0 || image.height <= 0) {
    throw std::invalid_argument(what + ": empty image (" + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + ")");
  }
  const std::size_t expected = static_cast<std::size_t>(image.width) * image.height * 3;
  if (image.rgb.size() != expected) {
    throw std::invalid_argument(what + ": image of " + std::to_string(image.width) + "x" +
                                std::to_string(image.height) + " has " +
                                std::to_string(image.rgb.size()) + " bytes, expected " +
                                std::to_string(expected));
  }
}

void write_png(const std::filesystem::path& path, const robot::Image& image) {
  detail::check_image(image, "write_png " + path.string());
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    png_image png{};
    png.version = PNG_IMAGE_VERSION;
    png.width = static_cast<png_uint_32>(image.width);
    png.height = static_cast<png_uint_32>(image.height);
    png.format = PNG_FORMAT_RGB;
    const int ok = png_image_write_to_file(&png, tmp.c_str(), 0, image.rgb.data(),
                                           image.width * 3, nullptr);
    if (!ok) {
      const std::string message = png.message;
      png_image_free(&png);
      throw std::runtime_error("write_png " + path.string() + ": " + message);
    }
  });
}

robot::Image read_png(const std::filesystem::path& path) {
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&png, path.c_str())) {
    const std::string message = png.message;
    png_image_free(&png);
    throw std::runtime_error("read_png " + path.string() + ": " + message);
  }
  png.format = PNG_FORMAT_RGB;  // grey, palette and 16-bit inputs are converted
  robot::Image image;
  image.width = static_cast<int>(png.width);
  image.height = static_cast<int>(png.height);
  image.rgb.resize(PNG_IMAGE_SIZE(png));
  // Alpha, if any, is composited over black.
  const png_color black{0, 0, 0};
  if (!png_image_finish_read(&png, &black, image.rgb.data(), 0, nullptr)) {
    const std::string message = png.message;
    png_image_free(&png);
    throw std::runtime_error("read_png " + path.string() + ": " + message);
  }
  return image;
}

}  // namespace clap::viz
