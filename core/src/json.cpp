#include "tofgate/json.h"

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"

#include <cmath>
#include <cstdint>

#include <nlohmann/json.hpp>

namespace tofgate {

double Json::number() const {
  if (type_ != Type::Number) throw JsonError("JSON value is not a number");
  return d_;
}
bool Json::boolean() const {
  if (type_ != Type::Bool) throw JsonError("JSON value is not a boolean");
  return b_;
}
const std::string& Json::string() const {
  if (type_ != Type::String) throw JsonError("JSON value is not a string");
  return s_;
}
const std::vector<Json>& Json::items() const {
  if (type_ != Type::Array) throw JsonError("JSON value is not an array");
  return a_;
}
const std::vector<std::pair<std::string, Json>>& Json::members() const {
  if (type_ != Type::Object) throw JsonError("JSON value is not an object");
  return o_;
}
const Json* Json::find(const std::string& key) const {
  if (type_ != Type::Object) return nullptr;
  for (auto& kv : o_)
    if (kv.first == key) return &kv.second;
  return nullptr;
}
const Json& Json::at(const std::string& key) const {
  const Json* j = find(key);
  if (!j) throw JsonError("JSON object has no member '" + key + "'");
  return *j;
}
double Json::numberOr(const std::string& key, double fallback) const {
  const Json* j = find(key);
  return j && j->isNumber() ? j->d_ : fallback;
}
std::string Json::stringOr(const std::string& key, const std::string& fallback) const {
  const Json* j = find(key);
  return j && j->isString() ? j->s_ : fallback;
}
Json& Json::push(Json v) {
  if (type_ == Type::Null) type_ = Type::Array;
  if (type_ != Type::Array) throw JsonError("push on a non-array");
  a_.push_back(std::move(v));
  return a_.back();
}
Json& Json::set(const std::string& key, Json v) {
  if (type_ == Type::Null) type_ = Type::Object;
  if (type_ != Type::Object) throw JsonError("set on a non-object");
  for (auto& kv : o_)
    if (kv.first == key) return kv.second = std::move(v);
  o_.emplace_back(key, std::move(v));
  return o_.back().second;
}

namespace {
// Parsing and serialisation are nlohmann/json's (RFC 8259: surrogate pairs, strict literals and
// escapes, numbers independent of the process locale). Json stays the value type the code uses:
// object members in insertion order and tofgate's number policy on output (integers below 1e15
// as integers, everything else to 10 significant digits).

/// Builds a Json tree straight from nlohmann's SAX events (no intermediate document).
class TreeBuilder {
 public:
  using nl = nlohmann::json;
  static constexpr size_t kMaxDepth = 200;  // Json's destructor recurses: bound the nesting

  bool null() { return add(Json()); }
  bool boolean(bool v) { return add(Json(v)); }
  bool number_integer(nl::number_integer_t v) { return add(Json(static_cast<long long>(v))); }
  bool number_unsigned(nl::number_unsigned_t v) { return add(Json(static_cast<unsigned long long>(v))); }
  bool number_float(nl::number_float_t v, const nl::string_t&) {
    if (!std::isfinite(v)) return fail("number out of range");
    return add(Json(v));
  }
  bool string(nl::string_t& v) { return add(Json(std::move(v))); }
  bool binary(nl::binary_t&) { return fail("binary value"); }
  bool start_object(std::size_t) { return open(Json::object()); }
  bool key(nl::string_t& k) {
    key_ = std::move(k);
    return true;
  }
  bool end_object() { return close(); }
  bool start_array(std::size_t) { return open(Json::array()); }
  bool end_array() { return close(); }
  bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& ex) {
    // ex.what() is "[json.exception.parse_error.101] parse error at line L, column C: ...".
    std::string what = ex.what();
    const auto at = what.find("] ");
    error_ = "JSON parse error at offset " + std::to_string(position) + ": " +
             (at == std::string::npos ? what : what.substr(at + 2));
    return false;
  }

  Json take() { return std::move(root_); }
  const std::string& error() const { return error_; }

 private:
  bool fail(const std::string& what) {
    if (error_.empty()) error_ = "JSON parse error: " + what;
    return false;
  }
  Json* place(Json v) {
    if (path_.empty()) {
      root_ = std::move(v);
      return &root_;
    }
    Json& parent = *path_.back();
    return parent.isArray() ? &parent.push(std::move(v)) : &parent.set(key_, std::move(v));
  }
  bool add(Json v) {
    place(std::move(v));
    return true;
  }
  bool open(Json container) {
    if (path_.size() >= kMaxDepth) return fail("nesting too deep");
    // Only the open containers are on the path; a sibling is added after its elder closed, so
    // no pointer on the path is ever invalidated by a vector growing.
    path_.push_back(place(std::move(container)));
    return true;
  }
  bool close() {
    path_.pop_back();
    return true;
  }

  Json root_;
  std::vector<Json*> path_;
  std::string key_;
  std::string error_;
};

nlohmann::ordered_json toNlohmann(const Json& j) {
  switch (j.type()) {
    case Json::Type::Null: return nullptr;
    case Json::Type::Bool: return j.boolean();
    case Json::Type::Number: {
      const double d = j.number();
      if (!std::isfinite(d)) return nullptr;
      // 10 significant digits: the double nearest to the rounded decimal, whose shortest
      // round-trip form nlohmann prints is that decimal. Whole numbers below 1e15 (also those
      // the rounding made whole: 1700000371.2 s) are written as integers, without ".0".
      double rounded = d;
      if (d != std::floor(d) || std::fabs(d) >= 1e15) parseNumber(formatGeneral(d, 10), &rounded);
      if (rounded == std::floor(rounded) && std::fabs(rounded) < 1e15) return static_cast<std::int64_t>(rounded);
      return rounded;
    }
    case Json::Type::String: return j.string();
    case Json::Type::Array: {
      auto out = nlohmann::ordered_json::array();
      for (const Json& e : j.items()) out.push_back(toNlohmann(e));
      return out;
    }
    case Json::Type::Object: {
      auto out = nlohmann::ordered_json::object();
      for (const auto& [k, v] : j.members()) out[k] = toNlohmann(v);
      return out;
    }
  }
  return nullptr;
}
}  // namespace

std::string Json::dump(int indent) const {
  // Invalid UTF-8 in a string (a file name in a foreign encoding) becomes U+FFFD instead of an
  // exception half-way through a report.
  return toNlohmann(*this).dump(indent, ' ', false, nlohmann::ordered_json::error_handler_t::replace);
}

Json Json::parseFile(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw JsonError(path + ": " + err);
  try {
    return parse(text);
  } catch (const JsonError& e) {
    throw JsonError(path + ": not valid JSON (" + e.what() + ")");
  }
}

Json Json::parse(const std::string& text) {
  TreeBuilder builder;
  if (!nlohmann::json::sax_parse(text, &builder)) throw JsonError(builder.error());
  return builder.take();
}

}  // namespace tofgate
