#pragma once
// PCD (Point Cloud Data, PCL's format, v0.7) reading and writing for organized clouds.
//
// Reads DATA ascii, binary and binary_compressed (LZF); fields x y z required, optional
// intensity (-> Frame::amplitude, kind Tof) or rgb / rgba (-> luminance, kind Luminance).
// Other fields are skipped. Every size in the header is checked against the file: a truncated
// or corrupt file gives a PcdError naming the file, never a crash.
// Writes x y z intensity float32, organized (WIDTH x HEIGHT), atomically when asked (tmp+rename).

#include <stdexcept>
#include <string>

#include "tofgate/frame.h"

namespace tofgate {

class PcdError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

enum class PcdEncoding { Ascii, Binary, BinaryCompressed };

/// Header facts of a PCD file without reading the data.
struct PcdInfo {
  int width = 0, height = 0;
  size_t points = 0;
  PcdEncoding encoding = PcdEncoding::Binary;
  std::string fields;  ///< space-separated field names
};

PcdInfo readPcdInfo(const std::string& path);

/// Reads a PCD into a Frame. Throws PcdError with the path in the message.
Frame readPcd(const std::string& path);

/// Parses an in-memory PCD (name used in error messages).
Frame parsePcd(const std::string& bytes, const std::string& name);

/// Serialises a frame as PCD bytes.
std::string serializePcd(const Frame& frame, PcdEncoding encoding);

/// Writes a PCD. With atomic, writes "<path>.part", fsyncs, and renames over path, so a
/// reader (or a crash) never sees a half-written file.
void writePcd(const std::string& path, const Frame& frame, PcdEncoding encoding = PcdEncoding::BinaryCompressed,
              bool atomic = true);

const char* toString(PcdEncoding e);
/// "ascii", "binary" or "binary_compressed" (the words of the DATA line); false otherwise.
bool parsePcdEncoding(const std::string& s, PcdEncoding* out);

}  // namespace tofgate
