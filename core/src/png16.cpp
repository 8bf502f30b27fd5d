#include "png16.h"

#include <png.h>

#include <cstring>
#include <fstream>
#include <stdexcept>

namespace tofgate::png16 {

namespace {

// libpng reports errors through a callback that must not return: it records the message and
// longjmps back to the setjmp in encode/decode (every C++ object there is created before it).
struct ErrorSink {
  std::string message;
};
void onError(png_structp png, png_const_charp msg) {
  auto* sink = static_cast<ErrorSink*>(png_get_error_ptr(png));
  if (sink) sink->message = msg ? msg : "libpng error";
  png_longjmp(png, 1);
}
void onWarning(png_structp, png_const_charp) {}

struct WriteBuffer {
  std::string* out;
};
void writeBytes(png_structp png, png_bytep data, png_size_t n) {
  auto* b = static_cast<WriteBuffer*>(png_get_io_ptr(png));
  b->out->append(reinterpret_cast<const char*>(data), n);
}
void flushBytes(png_structp) {}

struct ReadBuffer {
  const std::string* in;
  size_t pos;
};
void readBytes(png_structp png, png_bytep data, png_size_t n) {
  auto* b = static_cast<ReadBuffer*>(png_get_io_ptr(png));
  if (b->pos + n > b->in->size()) png_error(png, "truncated PNG data");
  std::memcpy(data, b->in->data() + b->pos, n);
  b->pos += n;
}

std::uint32_t be32(const unsigned char* p) {
  return (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3];
}

}  // namespace

// The libpng calls, each in a frame of its own that holds no C++ object with a destructor
// (setjmp/longjmp must not skip one): they return false with sink->message on an error.
[[gnu::noinline]] static bool encodeRaw(const Image* image, int zlib_level, png_text* texts, int ntext, WriteBuffer* wb,
                                        ErrorSink* sink) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, sink, onError, onWarning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, wb, writeBytes, flushBytes);
  png_set_compression_level(png, zlib_level);
  // The "up" filter alone: the smallest files on ToF depth and amplitude (62.7 KB per 176x144
  // frame against 67.5 with libpng's adaptive choice, and faster; make bench).
  png_set_filter(png, 0, PNG_FILTER_UP);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image->width), static_cast<png_uint_32>(image->height), 16,
               PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  if (ntext > 0) png_set_text(png, info, texts, ntext);
  png_write_info(png, info);
  png_set_swap(png);  // host order (little endian) -> PNG's network order
  for (int r = 0; r < image->height; ++r)
    png_write_row(png, reinterpret_cast<png_const_bytep>(image->pixels.data() + static_cast<size_t>(r) * image->width));
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return true;
}

std::string encode(const Image& image, int zlib_level) {
  if (image.width <= 0 || image.height <= 0 || image.pixels.size() != static_cast<size_t>(image.width) * image.height)
    throw std::runtime_error("png16: image size does not match its pixels");
  std::string out;
  out.reserve(image.pixels.size());
  WriteBuffer wb{&out};
  ErrorSink sink;
  std::vector<png_text> texts(image.text.size());
  for (size_t i = 0; i < image.text.size(); ++i) {
    texts[i] = png_text{};
    texts[i].compression = PNG_TEXT_COMPRESSION_NONE;
    texts[i].key = const_cast<char*>(image.text[i].first.c_str());
    texts[i].text = const_cast<char*>(image.text[i].second.c_str());
    texts[i].text_length = image.text[i].second.size();
  }
  if (!encodeRaw(&image, zlib_level, texts.data(), static_cast<int>(texts.size()), &wb, &sink))
    throw std::runtime_error("png16: cannot encode: " +
                             (sink.message.empty() ? std::string("out of memory") : sink.message));
  return out;
}

namespace {
struct DecodeState {
  Image* img;
  std::vector<png_bytep>* rows;
};
// Called by decodeRaw between reading the header and the rows (C++ allocations happen here,
// outside the setjmp frame). false: not an image we decode.
bool prepareRows(png_structp png, png_infop info, DecodeState* st) {
  if (png_get_bit_depth(png, info) != 16 || png_get_color_type(png, info) != PNG_COLOR_TYPE_GRAY ||
      png_get_interlace_type(png, info) != PNG_INTERLACE_NONE)
    return false;
  st->img->width = static_cast<int>(png_get_image_width(png, info));
  st->img->height = static_cast<int>(png_get_image_height(png, info));
  st->img->pixels.resize(static_cast<size_t>(st->img->width) * st->img->height);
  st->rows->resize(static_cast<size_t>(st->img->height));
  for (int r = 0; r < st->img->height; ++r)
    (*st->rows)[static_cast<size_t>(r)] =
        reinterpret_cast<png_bytep>(st->img->pixels.data() + static_cast<size_t>(r) * st->img->width);
  return true;
}
void collectText(png_structp png, png_infop info, Image* img) {
  png_textp text = nullptr;
  int n = 0;
  png_get_text(png, info, &text, &n);
  for (int i = 0; i < n; ++i) img->text.emplace_back(text[i].key, std::string(text[i].text, text[i].text_length));
}
}  // namespace

[[gnu::noinline]] static bool decodeRaw(ReadBuffer* rb, DecodeState* st, ErrorSink* sink) {
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, sink, onError, onWarning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  png_set_read_fn(png, rb, readBytes);
  png_set_user_limits(png, 16384, 16384);
  png_read_info(png, info);
  if (!prepareRows(png, info, st)) png_error(png, "not a 16-bit greyscale, non-interlaced PNG");
  png_set_swap(png);
  png_read_update_info(png, info);
  png_read_image(png, st->rows->data());
  png_read_end(png, info);
  collectText(png, info, st->img);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

Image decode(const std::string& bytes, const std::string& what) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0)
    throw std::runtime_error(what + ": not a PNG file");
  Image img;
  std::vector<png_bytep> rows;
  ReadBuffer rb{&bytes, 0};
  ErrorSink sink;
  DecodeState st{&img, &rows};
  if (!decodeRaw(&rb, &st, &sink))
    throw std::runtime_error(what + ": " + (sink.message.empty() ? std::string("cannot decode") : sink.message));
  return img;
}

bool checkComplete(const std::string& path, Header* header, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = path + ": " + why;
    return false;
  };
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) return fail("cannot open");
  const auto size = static_cast<long long>(in.tellg());
  unsigned char head[33], tail[12];
  if (size < 33 + 12) return fail("truncated PNG (" + std::to_string(size) + " bytes)");
  in.seekg(0);
  in.read(reinterpret_cast<char*>(head), sizeof head);
  in.seekg(size - 12);
  in.read(reinterpret_cast<char*>(tail), sizeof tail);
  if (!in) return fail("cannot read");
  if (png_sig_cmp(head, 0, 8) != 0) return fail("not a PNG file");
  if (be32(head + 8) != 13 || std::memcmp(head + 12, "IHDR", 4) != 0) return fail("PNG without an IHDR chunk");
  static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
  if (std::memcmp(tail, kIend, 12) != 0) return fail("truncated PNG (no IEND chunk at the end)");
  if (header) {
    header->width = static_cast<int>(be32(head + 16));
    header->height = static_cast<int>(be32(head + 20));
    header->bit_depth = head[24];
    header->color_type = head[25];
  }
  return true;
}

}  // namespace tofgate::png16
