#pragma once
// tofgate-cli's command line on CLI11: each command declares its positionals, options and flags
// with their help (the help text is generated from these declarations: `tofgate-cli --help`,
// `tofgate-cli COMMAND --help`, `tofgate-cli --help-all`), CLI11 parses and checks them, and
// the command reads the values by name. Numbers are read with the locale-free parser of
// tofgate/numbers.h. Exit codes: 0 done, 1 bad input (std::exception), 2 usage (UsageError and
// every CLI11 parse error).
#include <deque>
#include <list>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace CLI {
class App;
class Option;
}  // namespace CLI

namespace tofgate {
struct Plane;
struct PipelineConfig;
}  // namespace tofgate

namespace tofgate::cli {

/// Thrown for a usage error (exit code 2).
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Command;
using Run = int (*)(const Command&);

/// One command: its declarations (before parsing) and its values (after).
class Command {
 public:
  Command(CLI::App* app, Run run) : app_(app), run_(run) {}
  Command(const Command&) = delete;
  Command& operator=(const Command&) = delete;

  // -- declarations: NAME is "--name" for options, an upper-case placeholder for positionals.
  Command& positional(const std::string& name, const std::string& help);          ///< required
  Command& optionalPositional(const std::string& name, const std::string& help);  ///< may be left out
  /// An option with a value; `default_value` (shown in the help) is what get() returns when
  /// the option is not given.
  Command& option(const std::string& name, const std::string& value_name, const std::string& help,
                  const std::string& default_value = "");
  Command& required(const std::string& name, const std::string& value_name, const std::string& help);
  Command& flag(const std::string& name, const std::string& help);
  /// An option that may be given more than once, one value each time (getAll()).
  Command& repeated(const std::string& name, const std::string& value_name, const std::string& help);
  /// Usage error unless at most one of these options is given.
  Command& exclusive(const std::vector<std::string>& names);
  const std::string& name() const;

  // -- values, by the option's name without "--".
  const std::vector<std::string>& positional() const { return positional_values_; }
  bool has(const std::string& key) const;
  /// The value given, else the declared default, else `fallback`.
  std::string get(const std::string& key, const std::string& fallback = "") const;
  /// The value (or the declared default) as a finite number; UsageError otherwise.
  double getDouble(const std::string& key) const;
  double getDouble(const std::string& key, double fallback) const;
  long long getInt(const std::string& key) const;
  long long getInt(const std::string& key, long long fallback) const;
  std::vector<std::string> getAll(const std::string& key) const;

  /// After a successful parse: gathers the positionals given and runs the command.
  int run();

 private:
  struct Slot {
    CLI::Option* option = nullptr;
    std::string value;
    std::vector<std::string> values;
    std::string default_value;
  };
  const Slot& slot(const std::string& key) const;
  Slot& declare(const std::string& name);

  CLI::App* app_;
  Run run_;
  std::map<std::string, Slot> slots_;  // by key; map nodes stay put, CLI11 binds to their strings
  std::list<std::pair<CLI::Option*, std::string>> positionals_;
  std::vector<std::string> positional_values_;
};

/// The program: every command, the parse, and the mapping of errors to exit codes.
class Commands {
 public:
  explicit Commands(const std::string& description);
  ~Commands();
  Command& add(const std::string& name, const std::string& description, Run run);
  int main(int argc, char** argv);

 private:
  std::unique_ptr<CLI::App> app_;
  std::deque<Command> commands_;
};

/// Seconds on the steady clock (durations, deadlines).
double steadyNowS();

/// Writes `text` to `path` atomically (fs_util.h); std::runtime_error naming the path otherwise.
void writeTextOrThrow(const std::string& path, const std::string& text);

/// The table plane from the first 30 frames of an empty-table recording (signals --table,
/// monitor --table); reported on stderr under the command's name.
Plane tableFromEmptyRecording(const std::string& dir, double fps, const PipelineConfig& cfg, const char* command);

/// n comma-separated finite numbers ("3,-5,2"); UsageError "<option> needs n numbers, e.g.
/// <example>" otherwise (the CLI's triples and pairs: --shift-mm, --origin-mm, --dibh ...).
std::vector<double> numberList(const std::string& text, size_t n, const std::string& option,
                               const std::string& example);

}  // namespace tofgate::cli
