#include "command.h"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>

#include "tofgate/engine/pipeline.h"
#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/recording.h"

namespace tofgate::cli {

namespace {
std::string keyOf(const std::string& name) { return name.compare(0, 2, "--") == 0 ? name.substr(2) : name; }
}  // namespace

Command::Slot& Command::declare(const std::string& name) {
  const std::string key = keyOf(name);
  if (slots_.count(key)) throw std::logic_error(app_->get_name() + ": option " + name + " declared twice");
  return slots_[key];
}

Command& Command::positional(const std::string& name, const std::string& help) {
  positionals_.emplace_back(nullptr, std::string());
  positionals_.back().first = app_->add_option(name, positionals_.back().second, help)->type_name("")->required();
  return *this;
}

Command& Command::optionalPositional(const std::string& name, const std::string& help) {
  positionals_.emplace_back(nullptr, std::string());
  positionals_.back().first = app_->add_option(name, positionals_.back().second, help)->type_name("");
  return *this;
}

Command& Command::option(const std::string& name, const std::string& value_name, const std::string& help,
                         const std::string& default_value) {
  Slot& s = declare(name);
  s.default_value = default_value;
  s.option = app_->add_option(name, s.value, help)->type_name(value_name);
  if (!default_value.empty()) s.option->default_str(default_value);
  return *this;
}

Command& Command::required(const std::string& name, const std::string& value_name, const std::string& help) {
  option(name, value_name, help);
  slots_.at(keyOf(name)).option->required();
  return *this;
}

Command& Command::flag(const std::string& name, const std::string& help) {
  declare(name).option = app_->add_flag(name, help);
  return *this;
}

Command& Command::repeated(const std::string& name, const std::string& value_name, const std::string& help) {
  Slot& s = declare(name);
  // One value per occurrence (a vector option would otherwise swallow the positionals after it).
  s.option = app_->add_option(name, s.values, help)
                 ->type_name(value_name)
                 ->allow_extra_args(false)
                 ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  return *this;
}

Command& Command::exclusive(const std::vector<std::string>& names) {
  for (size_t i = 0; i < names.size(); ++i)
    for (size_t k = i + 1; k < names.size(); ++k)
      slots_.at(keyOf(names[i])).option->excludes(slots_.at(keyOf(names[k])).option);
  return *this;
}

const std::string& Command::name() const { return app_->get_name(); }

const Command::Slot& Command::slot(const std::string& key) const {
  auto it = slots_.find(key);
  if (it == slots_.end()) throw std::logic_error(name() + ": option --" + key + " is not declared");
  return it->second;
}

bool Command::has(const std::string& key) const { return slot(key).option->count() > 0; }

std::string Command::get(const std::string& key, const std::string& fallback) const {
  const Slot& s = slot(key);
  if (s.option->count() > 0) return s.value;
  return s.default_value.empty() ? fallback : s.default_value;
}

double Command::getDouble(const std::string& key) const {
  const Slot& s = slot(key);
  if (s.option->count() == 0 && s.default_value.empty())
    throw std::logic_error(name() + ": --" + key + " has no declared default");
  return getDouble(key, NAN);
}

double Command::getDouble(const std::string& key, double fallback) const {
  const std::string v = get(key);
  if (v.empty() && !has(key)) return fallback;
  double d = NAN;
  if (!parseNumber(v, &d) || !std::isfinite(d)) throw UsageError("--" + key + " needs a number, got '" + v + "'");
  return d;
}

long long Command::getInt(const std::string& key) const {
  const Slot& s = slot(key);
  if (s.option->count() == 0 && s.default_value.empty())
    throw std::logic_error(name() + ": --" + key + " has no declared default");
  return getInt(key, 0);
}

long long Command::getInt(const std::string& key, long long fallback) const {
  const std::string v = get(key);
  if (v.empty() && !has(key)) return fallback;
  long long n = 0;
  const char* end = v.data() + v.size();
  const auto r = std::from_chars(v.data() + (!v.empty() && v[0] == '+'), end, n);
  if (v.empty() || r.ec != std::errc() || r.ptr != end)
    throw UsageError("--" + key + " needs an integer, got '" + v + "'");
  return n;
}

std::vector<std::string> Command::getAll(const std::string& key) const { return slot(key).values; }

int Command::run() {
  positional_values_.clear();
  for (auto& [opt, value] : positionals_)
    if (opt->count() > 0) positional_values_.push_back(value);
  return run_(*this);
}

Commands::Commands(const std::string& description) : app_(std::make_unique<CLI::App>(description, "tofgate-cli")) {
  app_->require_subcommand(1);
  app_->set_help_all_flag("--help-all", "Every command with its arguments");
  app_->footer(
      "tofgate-cli COMMAND --help: that command's arguments. Each command prints progress on stderr\n"
      "and, as its last stdout line, one JSON object summarising the run. Exit codes: 0 done,\n"
      "1 bad input (one line on stderr naming the file), 2 usage.");
  app_->get_formatter()->column_width(36);
}

Commands::~Commands() = default;

Command& Commands::add(const std::string& name, const std::string& description, Run run) {
  return commands_.emplace_back(app_->add_subcommand(name, description), run);
}

int Commands::main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: tofgate-cli COMMAND [ARGS]   (tofgate-cli --help: the commands)\n%s",
                 app_->help().c_str());
    return 2;
  }
  const std::string cmd = argv[1];
  const bool known = std::any_of(commands_.begin(), commands_.end(), [&](const Command& c) { return c.name() == cmd; });
  if (!known && cmd[0] != '-') {
    std::fprintf(stderr, "tofgate-cli: unknown command '%s' (tofgate-cli --help lists the commands)\n", cmd.c_str());
    return 2;
  }
  try {
    app_->parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app_->exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app_->exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "tofgate-cli %s: %s   (tofgate-cli %s --help)\n", cmd.c_str(), e.what(),
                 known ? cmd.c_str() : "");
    return 2;
  }
  for (Command& c : commands_) {
    if (c.name() != cmd) continue;
    try {
      return c.run();
    } catch (const UsageError& e) {
      std::fprintf(stderr, "tofgate-cli %s: %s\n", cmd.c_str(), e.what());
      return 2;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "tofgate-cli %s: error: %s\n", cmd.c_str(), e.what());
      return 1;
    }
  }
  return 2;  // not reached: require_subcommand(1) and the known-command check
}

double steadyNowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

void writeTextOrThrow(const std::string& path, const std::string& text) {
  std::string err;
  if (!writeFileAtomic(path, text, &err)) throw std::runtime_error(path + ": " + err);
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

std::vector<double> numberList(const std::string& text, size_t n, const std::string& option,
                               const std::string& example) {
  std::vector<double> v;
  size_t pos = 0;
  for (size_t k = 0; k < n; ++k) {
    const size_t comma = text.find(',', pos);
    const size_t end = k + 1 < n ? comma : text.size();
    double x = NAN;
    if (end == std::string::npos || (k + 1 == n && comma != std::string::npos && comma >= pos) ||
        !parseNumber(std::string_view(text).substr(pos, end - pos), &x) || !std::isfinite(x))
      throw UsageError(option + " needs " + std::to_string(n) + " numbers, e.g. " + example);
    v.push_back(x);
    pos = end + 1;
  }
  return v;
}

}  // namespace tofgate::cli
