#include "tofgate/recording.h"
#include "tofgate/enum_names.h"
#include "tofgate/numbers.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "png16.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/text_lines.h"

namespace fs = std::filesystem;

namespace tofgate {

namespace {
bool endsWith(const std::string& s, const std::string& suf) {
  return s.size() >= suf.size() && s.compare(s.size() - suf.size(), suf.size(), suf) == 0;
}

/// Reads the PCD header comment's t= (our writer stores it); NaN when absent.
double headerTime(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line;
  for (int i = 0; i < 4 && std::getline(in, line); ++i) {
    auto p = line.find("# TOFGATE");
    if (p != std::string::npos) {
      auto q = line.find(" t=");
      double t = NAN;
      if (q != std::string::npos && parseNumberPrefix(std::string_view(line).substr(q + 3), &t) > 0) return t;
    }
  }
  return NAN;
}

const char* amplitudeKindName(AmplitudeKind k) {
  return k == AmplitudeKind::Tof ? "tof" : k == AmplitudeKind::Luminance ? "luminance" : "none";
}

/// "key=value" from a space-separated tEXt value; NaN when absent.
double textNumber(const std::string& text, const std::string& key) {
  const std::string k = key + "=";
  size_t p = 0;
  while ((p = text.find(k, p)) != std::string::npos) {
    if (p == 0 || text[p - 1] == ' ') {
      double v = NAN;
      if (parseNumberPrefix(std::string_view(text).substr(p + k.size()), &v) > 0) return v;
      return NAN;
    }
    p += k.size();
  }
  return NAN;
}

std::string amplitudePathFor(const std::string& depth_path) {
  const fs::path d(depth_path);
  return (d.parent_path().parent_path() / "amplitude" / d.filename()).string();
}

png16::Image decodeFile(const std::string& path) {
  std::string bytes, err;
  if (!readWholeFile(path, bytes, &err)) throw RecordingError(path + ": " + err);
  try {
    return png16::decode(bytes, path);
  } catch (const std::runtime_error& e) {
    throw RecordingError(e.what());
  }
}
}  // namespace

namespace {
constexpr EnumName<RecordingLayout> kRecordingLayouts[] = {
    {RecordingLayout::Pcd, "pcd"}, {RecordingLayout::Depth16, "depth16"}, {RecordingLayout::Auto, "auto"}};
static_assert(std::size(kRecordingLayouts) == static_cast<size_t>(RecordingLayout::Auto) + 1);
}  // namespace

const char* toString(RecordingLayout l) { return enumName(kRecordingLayouts, l); }
bool parseRecordingLayout(const std::string& s, RecordingLayout* out) {
  return parseEnumName(kRecordingLayouts, s, out);
}

double pinholeDeviationM(const Frame& f, const CameraIntrinsics& in) {
  if (!in.valid()) return INFINITY;
  double worst = 0;
  for (int v = 0; v < f.height; ++v) {
    const double sy = (v - in.cy) / in.fy;
    for (int u = 0; u < f.width; ++u) {
      const Point3f& p = f.points[static_cast<size_t>(v) * f.width + u];
      if (!p.valid()) continue;
      const double sx = (u - in.cx) / in.fx;
      worst = std::max(worst, std::max(std::fabs(p.x - p.z * sx), std::fabs(p.y - p.z * sy)));
    }
  }
  return worst;
}

void checkPcdComplete(const std::string& path) {
  PcdInfo info = readPcdInfo(path);
  if (info.encoding == PcdEncoding::Ascii) {
    (void)readPcd(path);  // ascii has no length; parse it all
    return;
  }
  // Reparse the header to find the data offset and sizes, then compare with the file size.
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  auto file_size = static_cast<size_t>(in.tellg());
  in.seekg(0);
  std::string head(std::min<size_t>(file_size, 8192), '\0');
  in.read(&head[0], static_cast<std::streamsize>(head.size()));
  size_t data = head.find("\nDATA ");
  if (data == std::string::npos) throw PcdError(path + ": no DATA line");
  size_t eol = head.find('\n', data + 1);
  if (eol == std::string::npos) throw PcdError(path + ": truncated header");
  size_t offset = eol + 1;
  if (info.encoding == PcdEncoding::BinaryCompressed) {
    if (file_size < offset + 8) throw PcdError(path + ": truncated (no compressed size words)");
    std::uint32_t csize = 0;
    std::memcpy(&csize, head.data() + offset, 4);
    if (file_size < offset + 8 + csize)
      throw PcdError(path + ": truncated (" + std::to_string(file_size - offset - 8) + " of " + std::to_string(csize) +
                     " compressed bytes)");
  } else {
    // Record size is needed: decode fully, binary is cheap to check this way.
    (void)readPcd(path);
  }
}

namespace {

/// The recording's frames in name order: *.pcd, else depth/*.png (the compact layout).
void listFrames(RecordingInfo& info, const std::string& directory) {
  if (!isDirectory(directory)) throw RecordingError(directory + ": not a directory");
  std::error_code ec;
  for (auto& e : fs::directory_iterator(directory, ec)) {
    std::string name = e.path().filename().string();
    if (endsWith(name, ".pcd") && e.is_regular_file()) info.files.push_back(e.path().string());
  }
  if (ec) throw RecordingError(directory + ": " + ec.message());
  const fs::path depth_dir = fs::path(directory) / "depth";
  if (info.files.empty() && isDirectory(depth_dir.string())) {
    info.layout = RecordingLayout::Depth16;
    for (auto& e : fs::directory_iterator(depth_dir, ec)) {
      std::string name = e.path().filename().string();
      if (endsWith(name, ".png") && e.is_regular_file()) info.files.push_back(e.path().string());
    }
    if (ec) throw RecordingError(depth_dir.string() + ": " + ec.message());
  }
  std::sort(info.files.begin(), info.files.end());
  if (info.files.empty()) throw RecordingError(directory + ": no .pcd frames (nor depth/*.png) in the recording");
}

/// tofgate.json (optional): rate, source, amplitude kind, depth unit, intrinsics; a depth16
/// recording must have valid intrinsics and unit. True when it gave the rate.
bool readMetadata(RecordingInfo& info, const std::string& directory, double default_fps) {
  std::string meta_path = (fs::path(directory) / "tofgate.json").string();
  std::string meta_text;
  bool meta_fps = false;
  if (fs::exists(meta_path) && readWholeFile(meta_path, meta_text, nullptr)) {
    try {
      Json meta = Json::parse(meta_text);
      if (meta.numberOr("fps", 0) > 0) {
        info.fps = meta.numberOr("fps", default_fps);
        meta_fps = true;
      }
      info.source = meta.stringOr("source", "");
      std::int64_t rec = 0;
      if (parseUtcIso(meta.stringOr("recorded_utc", ""), &rec)) info.recorded_unix_s = rec;
      const std::string kind = meta.stringOr("amplitude_kind", "tof");
      info.amplitude_kind = kind == "none"        ? AmplitudeKind::None
                            : kind == "luminance" ? AmplitudeKind::Luminance
                                                  : AmplitudeKind::Tof;
      info.depth_unit_m = meta.numberOr("depth_unit_m", kDepth16UnitM);
      if (const Json* in = meta.find("intrinsics")) {
        info.intrinsics = CameraIntrinsics{in->numberOr("fx", 0), in->numberOr("fy", 0), in->numberOr("cx", 0),
                                           in->numberOr("cy", 0)};
      }
    } catch (const JsonError& e) {
      throw RecordingError(meta_path + ": " + e.what());
    }
  }
  if (info.layout == RecordingLayout::Depth16) {
    if (!info.intrinsics.valid())
      throw RecordingError(meta_path + ": a depth16 recording needs the camera intrinsics (fx, fy, cx, cy) here");
    if (!(info.depth_unit_m > 0 && info.depth_unit_m < 0.01))
      throw RecordingError(meta_path + ": depth_unit_m must be within (0, 0.01) m");
  }

  return meta_fps;
}

/// Every frame complete (no half-written file) and of the first frame's size.
void checkFrames(RecordingInfo& info) {
  for (const auto& f : info.files) {
    PcdInfo pi;
    if (info.layout == RecordingLayout::Depth16) {
      std::string err;
      png16::Header h;
      if (!png16::checkComplete(f, &h, &err)) throw RecordingError(err);
      if (h.bit_depth != 16 || h.color_type != 0) throw RecordingError(f + ": not a 16-bit greyscale PNG");
      if (info.amplitude_kind != AmplitudeKind::None) {
        png16::Header ha;
        if (!png16::checkComplete(amplitudePathFor(f), &ha, &err)) throw RecordingError(err);
        if (ha.width != h.width || ha.height != h.height)
          throw RecordingError(amplitudePathFor(f) + ": amplitude image size differs from its depth image");
      }
      pi.width = h.width;
      pi.height = h.height;
    } else {
      try {
        checkPcdComplete(f);
        pi = readPcdInfo(f);
      } catch (const PcdError& e) {
        throw RecordingError(e.what());
      }
    }
    if (info.width == 0) {
      info.width = pi.width;
      info.height = pi.height;
    } else if (pi.width != info.width || pi.height != info.height) {
      throw RecordingError(f + ": frame is " + std::to_string(pi.width) + "x" + std::to_string(pi.height) +
                           ", the recording's first frame is " + std::to_string(info.width) + "x" +
                           std::to_string(info.height));
    }
  }
}

/// timestamps.csv (frame,t): increasing times, one per frame (a frame renamed before its line
/// was written takes its header's time); without the file, frames at the nominal rate.
void readTimestamps(RecordingInfo& info, const std::string& directory, bool meta_fps) {
  std::string ts_path = (fs::path(directory) / "timestamps.csv").string();
  if (fs::exists(ts_path)) {
    std::string text;
    if (!readWholeFile(ts_path, text, nullptr)) throw RecordingError(ts_path + ": cannot read");
    bool header = true;
    std::vector<double> ts;
    TextLines lines(text);
    TextLine tl;
    while (lines.next(&tl)) {
      const std::string_view line = tl.text;
      const size_t lineno = tl.number;
      if (line.empty()) continue;
      if (header) {
        header = false;
        if (line.rfind("frame", 0) == 0) continue;
      }
      if (!tl.complete) break;  // a partial final line from an interrupted writer
      auto comma = line.find(',');
      double t = NAN;
      if (comma == std::string::npos || parseNumberPrefix(line.substr(comma + 1), &t) == 0 || !std::isfinite(t))
        throw RecordingError(ts_path + ": line " + std::to_string(lineno) + " is not 'frame,t'");
      if (!ts.empty() && !(t > ts.back()))
        throw RecordingError(ts_path + ": line " + std::to_string(lineno) + ": time " + formatFixed(t, 6) +
                             " s is not after the previous " + formatFixed(ts.back(), 6) +
                             " s (timestamps must increase)");
      ts.push_back(t);
    }
    if (ts.size() + 1 == info.files.size()) {
      // The writer was stopped between a frame's rename and its timestamp line.
      double t = NAN;
      if (info.layout == RecordingLayout::Depth16)
        t = textNumber(decodeFile(info.files.back()).textValue("tofgate"), "t");
      else t = headerTime(info.files.back());
      if (!std::isfinite(t) || (!ts.empty() && !(t > ts.back()))) t = (ts.empty() ? 0.0 : ts.back()) + 1.0 / info.fps;
      ts.push_back(t);
    }
    if (ts.size() != info.files.size())
      throw RecordingError(ts_path + ": has " + std::to_string(ts.size()) + " timestamps for " +
                           std::to_string(info.files.size()) + " frames");
    info.timestamps_s = ts;
    info.has_timestamps = true;
    if (!meta_fps && ts.size() > 1) info.fps = (ts.size() - 1) / (ts.back() - ts.front());
  } else {
    for (size_t i = 0; i < info.files.size(); ++i) info.timestamps_s.push_back(i / info.fps);
  }
}

}  // namespace

RecordingReader::RecordingReader(const std::string& directory, double default_fps) {
  info_.directory = directory;
  info_.fps = default_fps;
  listFrames(info_, directory);
  const bool meta_fps = readMetadata(info_, directory, default_fps);
  checkFrames(info_);
  // Another tool's recording (no recorded_utc): its first frame file's time.
  struct stat st {};
  if (info_.recorded_unix_s == 0 && ::stat(info_.files.front().c_str(), &st) == 0)
    info_.recorded_unix_s = static_cast<std::int64_t>(st.st_mtime);
  readTimestamps(info_, directory, meta_fps);
}

Frame RecordingReader::read(size_t k) const {
  if (k >= info_.files.size()) throw RecordingError("frame index out of range");
  if (info_.layout == RecordingLayout::Depth16) {
    const png16::Image d = decodeFile(info_.files[k]);
    if (d.width != info_.width || d.height != info_.height)
      throw RecordingError(info_.files[k] + ": frame size changed");
    Frame f(d.width, d.height);
    const CameraIntrinsics& in = info_.intrinsics;
    for (int v = 0; v < d.height; ++v) {
      const double sy = (v - in.cy) / in.fy;
      for (int u = 0; u < d.width; ++u) {
        const size_t i = static_cast<size_t>(v) * d.width + u;
        if (d.pixels[i] == 0) continue;  // invalid (NaN)
        const double z = d.pixels[i] * info_.depth_unit_m;
        f.points[i] =
            Point3f{static_cast<float>(z * (u - in.cx) / in.fx), static_cast<float>(z * sy), static_cast<float>(z)};
      }
    }
    f.amplitude_kind = info_.amplitude_kind;
    if (info_.amplitude_kind == AmplitudeKind::None) {
      std::fill(f.amplitude.begin(), f.amplitude.end(), 1.0f);
    } else {
      const std::string ap = amplitudePathFor(info_.files[k]);
      const png16::Image a = decodeFile(ap);
      if (a.width != d.width || a.height != d.height) throw RecordingError(ap + ": amplitude image size differs");
      const double amax = textNumber(a.textValue("tofgate"), "amplitude_max");
      if (!(amax >= 0)) throw RecordingError(ap + ": no amplitude_max in its tEXt chunk 'tofgate'");
      const double per_count = amax / 65535.0;
      for (size_t i = 0; i < a.pixels.size(); ++i) f.amplitude[i] = static_cast<float>(a.pixels[i] * per_count);
    }
    f.intrinsics = in;
    f.index = static_cast<std::int64_t>(k);
    f.timestamp_s = info_.timestamps_s[k];
    return f;
  }
  try {
    Frame f = readPcd(info_.files[k]);
    if (f.width != info_.width || f.height != info_.height)
      throw RecordingError(info_.files[k] + ": frame size changed");
    f.index = static_cast<std::int64_t>(k);
    f.timestamp_s = info_.timestamps_s[k];
    if (!f.intrinsics.valid()) f.intrinsics = info_.intrinsics;
    return f;
  } catch (const PcdError& e) {
    throw RecordingError(e.what());
  }
}

RecordingWriter::RecordingWriter(const std::string& directory, RecordingWriterOptions options)
    : dir_(directory),
      opt_(std::move(options)),
      started_unix_s_(opt_.recorded_unix_s > 0 ? opt_.recorded_unix_s : static_cast<std::int64_t>(std::time(nullptr))) {
  std::string err;
  if (isDirectory(directory)) {
    std::error_code ec;
    if (!fs::is_empty(directory, ec))
      throw RecordingError(directory + ": exists and is not empty (will not overwrite)");
  } else if (!makeDirectories(directory, &err)) {
    throw RecordingError(err);
  }
  // Patient data: the recording is its user's only (0700; files 0600, fs_util).
  if (!makePrivate(directory))
    throw RecordingError(directory + ": cannot restrict its permissions to 0700: " + std::strerror(errno));
  layout_ = opt_.layout;
  intrinsics_ = opt_.intrinsics;
  if (layout_ == RecordingLayout::Depth16 && !intrinsics_.valid())
    throw RecordingError(directory + ": the depth16 layout needs the camera intrinsics");
  // Auto decides with the first frame, and writes tofgate.json then.
  if (layout_ != RecordingLayout::Auto) writeMetadata();
  std::string ts_path = (fs::path(dir_) / "timestamps.csv").string();
  ts_fd_ = createPrivateFile(ts_path, O_APPEND);
  if (ts_fd_ < 0) throw RecordingError(ts_path + ": " + std::strerror(errno));
  if (!appendAndSync(ts_fd_, "frame,t\n", &err)) throw RecordingError(ts_path + ": " + err);
}

void RecordingWriter::writeMetadata() {
  Json meta = Json::object();
  meta.set("format", "tofgate-recording");
  meta.set("version", 1);
  meta.set("layout", toString(layout_));
  meta.set("fps", opt_.fps);
  meta.set("source", opt_.source);
  meta.set("recorded_utc", formatUtcIso(started_unix_s_));
  if (intrinsics_.valid()) {
    Json in = Json::object();
    in.set("fx", intrinsics_.fx);
    in.set("fy", intrinsics_.fy);
    in.set("cx", intrinsics_.cx);
    in.set("cy", intrinsics_.cy);
    meta.set("intrinsics", in);
  }
  // (Written as "frame_frame" before; no reader ever used the key: old recordings open as before.)
  meta.set("coordinate_frame", "camera (x right, y down, z forward), metres");
  if (layout_ == RecordingLayout::Depth16) {
    meta.set("depth_unit_m", kDepth16UnitM);
    meta.set("depth",
             "depth/<frame>.png: 16-bit grey, z along the optical axis in depth_unit_m, 0 = invalid; "
             "x = z (u - cx) / fx, y = z (v - cy) / fy");
    meta.set("amplitude_kind", amplitudeKindName(amplitude_kind_));
    if (amplitude_kind_ != AmplitudeKind::None)
      meta.set("amplitude",
               "amplitude/<frame>.png: 16-bit grey, value = count * amplitude_max / 65535 (tEXt 'tofgate')");
  }
  std::string err;
  if (!writeFileAtomic((fs::path(dir_) / "tofgate.json").string(), meta.dump(2) + "\n", &err))
    throw RecordingError(dir_ + "/tofgate.json: " + err);
}

void RecordingWriter::appendDepth16(const Frame& frame, const std::string& stem) {
  const double dev = pinholeDeviationM(frame, intrinsics_);
  if (!(dev <= 1e-5))
    throw RecordingError(dir_ + ": frame " + std::to_string(count_) +
                         " is not the pinhole image of the recording's "
                         "intrinsics (x or y off by " +
                         formatFixed(1e3 * dev, 3) + " mm): it needs the PCD layout");
  const size_t n = frame.size();
  if (amplitude_kind_ != AmplitudeKind::None) {
    png16::Image a;
    a.width = frame.width;
    a.height = frame.height;
    a.pixels.resize(n);
    float amax = 0;
    for (size_t i = 0; i < n && i < frame.amplitude.size(); ++i)
      if (frame.amplitude[i] > amax && std::isfinite(frame.amplitude[i])) amax = frame.amplitude[i];
    const double per = amax > 0 ? 65535.0 / amax : 0.0;
    for (size_t i = 0; i < n; ++i) {
      const float v = i < frame.amplitude.size() ? frame.amplitude[i] : 0.0f;
      a.pixels[i] =
          v > 0 && std::isfinite(v) ? static_cast<std::uint16_t>(std::min(65535.0, std::lround(v * per) * 1.0)) : 0;
    }
    a.text.emplace_back("tofgate", "amplitude_max=" + formatGeneral(amax, 9));
    writePng16(a, "amplitude", stem);
  }
  png16::Image d;
  d.width = frame.width;
  d.height = frame.height;
  d.pixels.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const Point3f& p = frame.points[i];
    if (!p.valid() || !(p.z > 0)) continue;
    const long q = std::lround(p.z / kDepth16UnitM);
    if (q >= 1 && q <= 65535) d.pixels[i] = static_cast<std::uint16_t>(q);
    else ++clipped_;
  }
  d.text.emplace_back("tofgate", "index=" + std::to_string(frame.index) + " t=" + formatFixed(frame.timestamp_s, 6));
  writePng16(d, "depth", stem);
}

void RecordingWriter::writePng16(const png16::Image& img, const char* subdir, const std::string& stem) {
  std::string bytes, err;
  try {
    bytes = png16::encode(img, opt_.png_level);
  } catch (const std::runtime_error& e) {
    throw RecordingError(dir_ + ": " + e.what());
  }
  const std::string path = (fs::path(dir_) / subdir / (stem + ".png")).string();
  if (!writeFileAtomic(path, bytes, &err)) throw RecordingError(path + ": " + err);  // .part, fsync, rename
  bytes_ += bytes.size();
}

RecordingWriter::~RecordingWriter() { close(); }

void RecordingWriter::close() {
  if (ts_fd_ >= 0) {
    ::close(ts_fd_);
    ts_fd_ = -1;
  }
}

void RecordingWriter::append(const Frame& frame) {
  if (ts_fd_ < 0) throw RecordingError(dir_ + ": recording is closed");
  if (count_ == 0) {
    width_ = frame.width;
    height_ = frame.height;
  } else if (frame.width != width_ || frame.height != height_) {
    throw RecordingError(dir_ + ": frame size " + std::to_string(frame.width) + "x" + std::to_string(frame.height) +
                         " differs from the recording's");
  }
  if (!(frame.timestamp_s > last_t_)) throw RecordingError(dir_ + ": frame timestamp does not increase");
  std::string err;
  if (count_ == 0) {
    if (!intrinsics_.valid()) intrinsics_ = frame.intrinsics;
    amplitude_kind_ = frame.amplitude_kind;
    if (layout_ == RecordingLayout::Auto) {
      layout_ = pinholeDeviationM(frame, intrinsics_) <= 1e-5 ? RecordingLayout::Depth16 : RecordingLayout::Pcd;
      writeMetadata();
    } else if (layout_ == RecordingLayout::Depth16) {
      writeMetadata();  // with the amplitude kind of the first frame
    }
    if (layout_ == RecordingLayout::Depth16)
      for (const char* sub : {"depth", "amplitude"})
        if (!makeDirectories((fs::path(dir_) / sub).string(), &err)) throw RecordingError(err);
  }
  char name[32];
  std::snprintf(name, sizeof name, "frame_%06zu", count_);
  if (layout_ == RecordingLayout::Depth16) {
    appendDepth16(frame, name);
  } else {
    std::string path = (fs::path(dir_) / (std::string(name) + ".pcd")).string();
    try {
      writePcd(path, frame, opt_.encoding, /*atomic=*/true);
    } catch (const PcdError& e) {
      throw RecordingError(e.what());
    }
    std::error_code ec;
    bytes_ += fs::file_size(path, ec);
  }
  const std::string line = std::to_string(count_) + ',' + formatFixed(frame.timestamp_s, 6) + '\n';
  if (!appendAndSync(ts_fd_, line, &err)) throw RecordingError(dir_ + "/timestamps.csv: " + err);
  last_t_ = frame.timestamp_s;
  ++count_;
}

}  // namespace tofgate
