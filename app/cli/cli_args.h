#pragma once
// Tiny argument parser for tofgate-cli: positionals, --key value options and --flags.
#include <map>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace tofgate {
struct Plane;
struct PipelineConfig;
}  // namespace tofgate

namespace tofgate::cli {

/// The table plane from the first 30 frames of an empty-table recording (signals --table,
/// monitor --table); reported on stderr under the command's name.
Plane tableFromEmptyRecording(const std::string& dir, double fps, const PipelineConfig& cfg, const char* command);

/// Thrown for a usage error (exit code 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Args {
 public:
  /// value_options take a value; flag_options do not. Anything else starting with -- is an error.
  Args(int argc, char** argv, int first, const std::set<std::string>& value_options,
       const std::set<std::string>& flag_options);
  const std::vector<std::string>& positional() const { return pos_; }
  bool has(const std::string& k) const { return opts_.count(k) > 0 || flags_.count(k) > 0; }
  std::string get(const std::string& k, const std::string& def = "") const;
  double getDouble(const std::string& k, double def) const;
  long long getInt(const std::string& k, long long def) const;
  /// Every value of an option given more than once, in order (get() returns the last).
  std::vector<std::string> getAll(const std::string& k) const {
    auto it = all_.find(k);
    return it == all_.end() ? std::vector<std::string>{} : it->second;
  }

 private:
  std::vector<std::string> pos_;
  std::map<std::string, std::string> opts_;
  std::map<std::string, std::vector<std::string>> all_;
  std::set<std::string> flags_;
};

}  // namespace tofgate::cli
