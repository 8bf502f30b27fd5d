#include "cli_args.h"
#include "tofgate/numbers.h"

#include <cstdio>
#include <memory>

#include "tofgate/engine/pipeline.h"
#include "tofgate/recording.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace tofgate::cli {

Args::Args(int argc, char** argv, int first, const std::set<std::string>& value_options,
           const std::set<std::string>& flag_options) {
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a.size() > 2 && a.compare(0, 2, "--") == 0) {
      std::string k = a.substr(2), v;
      auto eq = k.find('=');
      bool inline_value = eq != std::string::npos;
      if (inline_value) {
        v = k.substr(eq + 1);
        k = k.substr(0, eq);
      }
      if (value_options.count(k)) {
        if (!inline_value) {
          if (i + 1 >= argc) throw UsageError("option --" + k + " needs a value");
          v = argv[++i];
        }
        opts_[k] = v;
        all_[k].push_back(v);
      } else if (flag_options.count(k) && !inline_value) {
        flags_.insert(k);
      } else {
        throw UsageError("unknown option --" + k);
      }
    } else {
      pos_.push_back(a);
    }
  }
}

std::string Args::get(const std::string& k, const std::string& def) const {
  auto it = opts_.find(k);
  return it == opts_.end() ? def : it->second;
}

double Args::getDouble(const std::string& k, double def) const {
  auto it = opts_.find(k);
  if (it == opts_.end()) return def;
  double v = NAN;
  if (!parseNumber(it->second, &v) || !std::isfinite(v))
    throw UsageError("--" + k + " needs a number, got '" + it->second + "'");
  return v;
}

long long Args::getInt(const std::string& k, long long def) const {
  auto it = opts_.find(k);
  if (it == opts_.end()) return def;
  char* end = nullptr;
  long long v = std::strtoll(it->second.c_str(), &end, 10);
  if (it->second.empty() || *end != '\0') throw UsageError("--" + k + " needs an integer, got '" + it->second + "'");
  return v;
}

Plane tableFromEmptyRecording(const std::string& dir, double fps, const PipelineConfig& cfg, const char* command) {
  RecordingReader empty(dir, fps);
  std::vector<FramePtr> frames;
  const size_t n = std::min<size_t>(empty.size(), 30);
  for (size_t k = 0; k < n; ++k) frames.push_back(std::make_shared<Frame>(empty.read(k)));
  const Plane p = calibrateTable(frames, cfg);
  std::fprintf(stderr, "%s: table calibrated from %zu frames: n=(%.4f %.4f %.4f) d=%.4f m\n", command, n, p.normal.x(),
               p.normal.y(), p.normal.z(), p.distance_m);
  return p;
}

}  // namespace tofgate::cli
