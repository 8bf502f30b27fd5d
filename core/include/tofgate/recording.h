#pragma once
// Recordings (DESIGN.md "Interchange contracts"), in one of two layouts:
//  - PCD: a directory of organized PCD files (x y z intensity, floats) whose names sort in time
//    order - opens in pcl_viewer and CloudCompare, and any tool's PCD directory opens here.
//  - depth16 (compact, issue 17 §7): depth/frame_NNNNNN.png, 16-bit greyscale, z along the
//    optical axis in units of depth_unit_m (0.1 mm; 0 = invalid; max error 0.05 mm), and
//    amplitude/frame_NNNNNN.png, 16-bit, counts x amplitude_max / 65535 (amplitude_max in the
//    PNG's tEXt "tofgate"), with the intrinsics in tofgate.json: x = z (u - cx) / fx,
//    y = z (v - cy) / fy (the pinhole convention of the TUM RGB-D benchmark's depth images,
//    finer unit). About 40-60 KB per 176x144 frame instead of ~400 KB. Written only for
//    frames that are the pinhole image of their intrinsics (checked per frame to 0.01 mm).
//    `tofgate-cli export-pcd` turns it into the PCD layout.
// Both have optional timestamps.csv (`frame,t`, t in seconds from the recording's start);
// without it, frames are spaced by 1/fps. tofgate also writes tofgate.json (layout, fps,
// size, intrinsics, source, recorded_utc: when the writer started, ISO 8601 UTC); other tools
// may ignore it.
//
// The writer is crash-safe: each frame file is written to "<name>.part", fsynced and renamed
// (depth16: the amplitude image first, then the depth image, which makes the frame exist),
// then its timestamp line is appended and fsynced. A SIGKILL at any instant leaves a
// recording that opens with every frame completed before the kill (the reader accepts a last
// frame whose timestamp line was not yet written, taking its time from the frame's own header
// comment / tEXt chunk).

#include <cstdint>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/pcd_io.h"

namespace tofgate {
namespace png16 {
struct Image;  // core/src/png16.h
}  // namespace png16

class RecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// How a recording stores its frames (see the top of this file).
enum class RecordingLayout {
  Pcd,
  Depth16,
  Auto,  ///< writer only: Depth16 when the first frame is the pinhole image of valid intrinsics, else Pcd
};
const char* toString(RecordingLayout layout);
/// "pcd", "depth16", "auto"; false for anything else.
bool parseRecordingLayout(const std::string& s, RecordingLayout* out);

/// The depth16 layout's unit of z (m per count): 0.1 mm.
constexpr double kDepth16UnitM = 1e-4;

/// Largest |x - z (u - cx) / fx| and |y - z (v - cy) / fy| over the frame's valid pixels (m):
/// how far the frame is from the pinhole image of `in`. 0 without valid pixels; +inf when `in`
/// is not valid.
double pinholeDeviationM(const Frame& frame, const CameraIntrinsics& in);

struct RecordingInfo {
  std::string directory;
  RecordingLayout layout = RecordingLayout::Pcd;
  std::vector<std::string> files;    ///< full paths, in time order (depth16: the depth images)
  std::vector<double> timestamps_s;  ///< one per file
  int width = 0, height = 0;
  double fps = 20.0;  ///< nominal (metadata, --fps, or from timestamps)
  bool has_timestamps = false;
  CameraIntrinsics intrinsics;                        ///< from tofgate.json when present
  std::string source;                                 ///< from tofgate.json when present
  AmplitudeKind amplitude_kind = AmplitudeKind::Tof;  ///< depth16: from tofgate.json
  double depth_unit_m = kDepth16UnitM;                ///< depth16: from tofgate.json
  /// When it was recorded (s since 1970 UTC): tofgate.json's recorded_utc, else the first frame
  /// file's modification time; 0 when neither is known.
  std::int64_t recorded_unix_s = 0;
  double durationS() const { return timestamps_s.empty() ? 0.0 : timestamps_s.back() - timestamps_s.front(); }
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
  RecordingLayout layout = RecordingLayout::Pcd;
  PcdEncoding encoding = PcdEncoding::BinaryCompressed;  ///< PCD layout
  int png_level = 1;  ///< depth16: zlib level 0..9 (1: 4 % larger than 6, 1.6x faster)
  std::string source = "unknown";
  CameraIntrinsics intrinsics;
  /// tofgate.json's recorded_utc (s since 1970 UTC); 0: when the writer starts. export-pcd keeps
  /// the original's.
  std::int64_t recorded_unix_s = 0;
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
  /// The layout in use: as asked, or (Auto) as decided by the first frame.
  RecordingLayout layout() const { return layout_; }
  /// depth16: valid pixels whose z did not fit 16 bits (beyond 6.5535 m), stored invalid.
  std::uint64_t clippedPixels() const { return clipped_; }
  /// Bytes of frame files written so far (not counting tofgate.json and timestamps.csv).
  std::uint64_t bytesWritten() const { return bytes_; }
  const std::string& directory() const { return dir_; }
  void close();

 private:
  void writeMetadata();
  void appendDepth16(const Frame& frame, const std::string& stem);
  /// Encodes and writes SUBDIR/STEM.png atomically (.part, fsync, rename), counting its bytes.
  void writePng16(const png16::Image& img, const char* subdir, const std::string& stem);
  std::string dir_;
  RecordingWriterOptions opt_;
  std::int64_t started_unix_s_ = 0;  ///< tofgate.json's recorded_utc
  RecordingLayout layout_ = RecordingLayout::Pcd;
  CameraIntrinsics intrinsics_;
  AmplitudeKind amplitude_kind_ = AmplitudeKind::Tof;
  std::uint64_t clipped_ = 0, bytes_ = 0;
  int ts_fd_ = -1;
  size_t count_ = 0;
  int width_ = 0, height_ = 0;
  double last_t_ = -1e300;
};

/// Checks that a PCD file is complete (header valid, data length as declared) without decoding
/// all of it where the encoding allows. Throws PcdError.
void checkPcdComplete(const std::string& path);

}  // namespace tofgate
