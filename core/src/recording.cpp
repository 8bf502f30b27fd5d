#include "tofgate/recording.h"
#include "tofgate/numbers.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tofgate/fs_util.h"
#include "tofgate/json.h"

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
}  // namespace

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
      throw PcdError(path + ": truncated (" + std::to_string(file_size - offset - 8) + " of " +
                     std::to_string(csize) + " compressed bytes)");
  } else {
    // Record size is needed: decode fully, binary is cheap to check this way.
    (void)readPcd(path);
  }
}

RecordingReader::RecordingReader(const std::string& directory, double default_fps) {
  info_.directory = directory;
  info_.fps = default_fps;
  if (!isDirectory(directory)) throw RecordingError(directory + ": not a directory");
  std::error_code ec;
  for (auto& e : fs::directory_iterator(directory, ec)) {
    std::string name = e.path().filename().string();
    if (endsWith(name, ".pcd") && e.is_regular_file()) info_.files.push_back(e.path().string());
  }
  if (ec) throw RecordingError(directory + ": " + ec.message());
  std::sort(info_.files.begin(), info_.files.end());
  if (info_.files.empty()) throw RecordingError(directory + ": no .pcd frames in the recording");

  // Metadata (optional).
  std::string meta_path = (fs::path(directory) / "tofgate.json").string();
  std::string meta_text;
  bool meta_fps = false;
  if (fs::exists(meta_path) && readWholeFile(meta_path, meta_text, nullptr)) {
    try {
      Json meta = Json::parse(meta_text);
      if (meta.numberOr("fps", 0) > 0) {
        info_.fps = meta.numberOr("fps", default_fps);
        meta_fps = true;
      }
      info_.source = meta.stringOr("source", "");
      if (const Json* in = meta.find("intrinsics")) {
        info_.intrinsics = CameraIntrinsics{in->numberOr("fx", 0), in->numberOr("fy", 0),
                                            in->numberOr("cx", 0), in->numberOr("cy", 0)};
      }
    } catch (const JsonError& e) {
      throw RecordingError(meta_path + ": " + e.what());
    }
  }
  (void)meta_fps;

  // Every frame: complete and of one size.
  for (const auto& f : info_.files) {
    PcdInfo pi;
    try {
      checkPcdComplete(f);
      pi = readPcdInfo(f);
    } catch (const PcdError& e) {
      throw RecordingError(e.what());
    }
    if (info_.width == 0) {
      info_.width = pi.width;
      info_.height = pi.height;
    } else if (pi.width != info_.width || pi.height != info_.height) {
      throw RecordingError(f + ": frame is " + std::to_string(pi.width) + "x" +
                           std::to_string(pi.height) + ", the recording's first frame is " +
                           std::to_string(info_.width) + "x" + std::to_string(info_.height));
    }
  }

  // Timestamps.
  std::string ts_path = (fs::path(directory) / "timestamps.csv").string();
  if (fs::exists(ts_path)) {
    std::string text;
    if (!readWholeFile(ts_path, text, nullptr)) throw RecordingError(ts_path + ": cannot read");
    std::istringstream is(text);
    std::string line;
    bool header = true;
    std::vector<double> ts;
    size_t lineno = 0;
    size_t consumed = 0;
    while (std::getline(is, line)) {
      ++lineno;
      consumed += line.size() + 1;
      bool complete = consumed <= text.size();  // false: last line without '\n' (crash)
      if (!line.empty() && line.back() == '\r') line.pop_back();
      if (line.empty()) continue;
      if (header) {
        header = false;
        if (line.rfind("frame", 0) == 0) continue;
      }
      if (!complete) break;  // a partial final line from an interrupted writer
      auto comma = line.find(',');
      double t = NAN;
      if (comma == std::string::npos || parseNumberPrefix(std::string_view(line).substr(comma + 1), &t) == 0 ||
          !std::isfinite(t))
        throw RecordingError(ts_path + ": line " + std::to_string(lineno) + " is not 'frame,t'");
      if (!ts.empty() && !(t > ts.back()))
        throw RecordingError(ts_path + ": line " + std::to_string(lineno) + ": time " +
                             std::to_string(t) + " s is not after the previous " +
                             std::to_string(ts.back()) + " s (timestamps must increase)");
      ts.push_back(t);
    }
    if (ts.size() + 1 == info_.files.size()) {
      // The writer was stopped between a frame's rename and its timestamp line.
      double t = headerTime(info_.files.back());
      if (!std::isfinite(t) || (!ts.empty() && !(t > ts.back())))
        t = (ts.empty() ? 0.0 : ts.back()) + 1.0 / info_.fps;
      ts.push_back(t);
    }
    if (ts.size() != info_.files.size())
      throw RecordingError(ts_path + ": has " + std::to_string(ts.size()) +
                           " timestamps for " + std::to_string(info_.files.size()) + " frames");
    info_.timestamps_s = ts;
    info_.has_timestamps = true;
    if (!meta_fps && ts.size() > 1) info_.fps = (ts.size() - 1) / (ts.back() - ts.front());
  } else {
    for (size_t i = 0; i < info_.files.size(); ++i) info_.timestamps_s.push_back(i / info_.fps);
  }
}

Frame RecordingReader::read(size_t k) const {
  if (k >= info_.files.size()) throw RecordingError("frame index out of range");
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
    : dir_(directory), opt_(std::move(options)) {
  std::string err;
  if (isDirectory(directory)) {
    std::error_code ec;
    if (!fs::is_empty(directory, ec))
      throw RecordingError(directory + ": exists and is not empty (will not overwrite)");
  } else if (!makeDirectories(directory, &err)) {
    throw RecordingError(err);
  }
  Json meta = Json::object();
  meta.set("format", "tofgate-recording");
  meta.set("version", 1);
  meta.set("fps", opt_.fps);
  meta.set("source", opt_.source);
  if (opt_.intrinsics.valid()) {
    Json in = Json::object();
    in.set("fx", opt_.intrinsics.fx);
    in.set("fy", opt_.intrinsics.fy);
    in.set("cx", opt_.intrinsics.cx);
    in.set("cy", opt_.intrinsics.cy);
    meta.set("intrinsics", in);
  }
  meta.set("frame_frame", "camera (x right, y down, z forward), metres");
  if (!writeFileAtomic((fs::path(dir_) / "tofgate.json").string(), meta.dump(2) + "\n", &err))
    throw RecordingError(dir_ + "/tofgate.json: " + err);
  std::string ts_path = (fs::path(dir_) / "timestamps.csv").string();
  ts_fd_ = ::open(ts_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_APPEND | O_CLOEXEC, 0644);
  if (ts_fd_ < 0) throw RecordingError(ts_path + ": " + std::strerror(errno));
  if (!appendAndSync(ts_fd_, "frame,t\n", &err)) throw RecordingError(ts_path + ": " + err);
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
    throw RecordingError(dir_ + ": frame size " + std::to_string(frame.width) + "x" +
                         std::to_string(frame.height) + " differs from the recording's");
  }
  if (!(frame.timestamp_s > last_t_))
    throw RecordingError(dir_ + ": frame timestamp does not increase");
  char name[32];
  std::snprintf(name, sizeof name, "frame_%06zu.pcd", count_);
  std::string path = (fs::path(dir_) / name).string();
  try {
    writePcd(path, frame, opt_.encoding, /*atomic=*/true);
  } catch (const PcdError& e) {
    throw RecordingError(e.what());
  }
  const std::string line = std::to_string(count_) + ',' + formatFixed(frame.timestamp_s, 6) + '\n';
  std::string err;
  if (!appendAndSync(ts_fd_, line, &err)) throw RecordingError(dir_ + "/timestamps.csv: " + err);
  last_t_ = frame.timestamp_s;
  ++count_;
}

}  // namespace tofgate
