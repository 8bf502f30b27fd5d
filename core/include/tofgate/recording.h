#pragma once
// Recordings (DESIGN.md "Interchange contracts"): a directory of organized PCD files whose
// names sort in time order, plus optional timestamps.csv (`frame,t`, t in seconds from the
// recording's start). Without timestamps, frames are spaced by 1/fps. tofgate also writes
// tofgate.json (fps, size, intrinsics, source); other tools may ignore it.
//
// The writer is crash-safe: each frame is written to "<name>.part", fsynced and renamed, then
// its timestamp line is appended and fsynced. A SIGKILL at any instant leaves a recording that
// opens with every frame completed before the kill (the reader accepts a last frame whose
// timestamp line was not yet written, taking its time from the PCD's own header comment).

#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/pcd_io.h"

namespace tofgate {

class RecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RecordingInfo {
  std::string directory;
  std::vector<std::string> files;   ///< full paths, in time order
  std::vector<double> timestamps_s; ///< one per file
  int width = 0, height = 0;
  double fps = 20.0;                ///< nominal (metadata, --fps, or from timestamps)
  bool has_timestamps = false;
  CameraIntrinsics intrinsics;      ///< from tofgate.json when present
  std::string source;               ///< from tofgate.json when present
  double durationS() const {
    return timestamps_s.empty() ? 0.0 : timestamps_s.back() - timestamps_s.front();
  }
};

/// Opens and validates a recording directory: every PCD's header is read and checked for size
/// consistency and truncation; timestamps are checked to be strictly increasing.
/// Throws RecordingError whose message names the offending file.
class RecordingReader {
 public:
  explicit RecordingReader(const std::string& directory, double default_fps = 20.0);
  const RecordingInfo& info() const { return info_; }
  size_t size() const { return info_.files.size(); }
  /// Loads frame k (index and timestamp set from the recording). Throws RecordingError.
  Frame read(size_t k) const;

 private:
  RecordingInfo info_;
};

struct RecordingWriterOptions {
  double fps = 20.0;
  PcdEncoding encoding = PcdEncoding::BinaryCompressed;
  std::string source = "unknown";
  CameraIntrinsics intrinsics;
};

class RecordingWriter {
 public:
  /// Creates the directory (must be absent or empty). Throws RecordingError.
  RecordingWriter(const std::string& directory, RecordingWriterOptions options);
  ~RecordingWriter();
  RecordingWriter(const RecordingWriter&) = delete;
  RecordingWriter& operator=(const RecordingWriter&) = delete;
  /// Writes one frame durably. Frame size must match the first frame; timestamps must increase.
  void append(const Frame& frame);
  size_t framesWritten() const { return count_; }
  const std::string& directory() const { return dir_; }
  void close();

 private:
  std::string dir_;
  RecordingWriterOptions opt_;
  int ts_fd_ = -1;
  size_t count_ = 0;
  int width_ = 0, height_ = 0;
  double last_t_ = -1e300;
};

/// Checks that a PCD file is complete (header valid, data length as declared) without decoding
/// all of it where the encoding allows. Throws PcdError.
void checkPcdComplete(const std::string& path);

}  // namespace tofgate
