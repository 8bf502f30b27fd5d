// Recording directory metadata: tofgate.json and timestamps.csv from the input (split at the
// first NUL byte) beside two valid depth16 frames, then the reader and every frame.
#include <filesystem>
#include <system_error>

#include "fuzz_util.h"
#include "tofgate/recording.h"

namespace {
namespace fs = std::filesystem;

const std::string& templateDir() {
  static const std::string dir = [] {
    const std::string d = tofgate::fuzz::scratchDir() + "_template";
    fs::remove_all(d);
    tofgate::RecordingWriterOptions o;
    o.layout = tofgate::RecordingLayout::Depth16;
    o.intrinsics = tofgate::CameraIntrinsics{10, 10, 4, 3};
    tofgate::RecordingWriter w(d, o);
    for (int k = 0; k < 2; ++k) {
      tofgate::Frame f(8, 6);
      f.timestamp_s = 0.04 * k;
      f.amplitude_kind = tofgate::AmplitudeKind::Tof;
      for (int r = 0; r < 6; ++r)
        for (int c = 0; c < 8; ++c) {
          const float z = 1.0f + 0.01f * (r + c + k);
          f.at(c, r) = tofgate::Point3f{static_cast<float>(z * (c - 4) / 10), static_cast<float>(z * (r - 3) / 10), z};
          f.amplitude[static_cast<std::size_t>(r) * 8 + c] = 100.0f + c;
        }
      w.append(f);
    }
    return d;
  }();
  return dir;
}
/// fs::copy / copy_file, again when a signal interrupted the copy (libFuzzer's timers do: the
/// harness died on "cannot copy: Interrupted system call"); other errors throw as before.
template <typename Copy>
void copyRetrying(Copy copy) {
  std::error_code ec;
  for (int attempt = 0; attempt < 20; ++attempt) {
    ec.clear();
    copy(ec);
    if (ec != std::errc::interrupted) break;
  }
  if (ec) throw fs::filesystem_error("fuzz harness copy", ec);
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string in = tofgate::fuzz::text(data, size);
  const auto nul = in.find('\0');
  const std::string meta = in.substr(0, nul), ts = nul == std::string::npos ? std::string() : in.substr(nul + 1);
  const std::string dir = tofgate::fuzz::scratchDir() + "_rec";
  copyRetrying([&](std::error_code& ec) {
    fs::remove_all(dir, ec);
    if (!ec) fs::copy(templateDir(), dir, fs::copy_options::recursive, ec);
  });
  tofgate::fuzz::scratchFile(meta, "meta");
  copyRetrying([&](std::error_code& ec) {
    fs::copy_file(tofgate::fuzz::scratchDir() + "_meta", dir + "/tofgate.json", fs::copy_options::overwrite_existing,
                  ec);
  });
  tofgate::fuzz::scratchFile(ts, "ts");
  copyRetrying([&](std::error_code& ec) {
    fs::copy_file(tofgate::fuzz::scratchDir() + "_ts", dir + "/timestamps.csv", fs::copy_options::overwrite_existing,
                  ec);
  });
  try {
    tofgate::RecordingReader r(dir);
    for (std::size_t k = 0; k < r.size(); ++k) {
      tofgate::Frame f = r.read(k);
      if (f.points.size() != static_cast<std::size_t>(f.width) * f.height) std::abort();
    }
  } catch (const tofgate::RecordingError&) {
  }
  return 0;
}
