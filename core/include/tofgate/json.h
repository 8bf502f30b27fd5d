#pragma once
// The JSON value of ROI files, gate configurations, recording metadata, reports and the CLI's
// one-line summaries. Parsing and serialisation are nlohmann/json's (core/src/json.cpp; RFC 8259,
// locale-independent); this type keeps what tofgate's files need on top: numbers are doubles,
// object members keep their insertion order, and output writes whole numbers below 1e15 as
// integers and every other number with 10 significant digits.
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tofgate {

class JsonError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Json {
 public:
  enum class Type { Null, Bool, Number, String, Array, Object };
  Json() = default;
  Json(std::nullptr_t) {}
  Json(bool b) : type_(Type::Bool), b_(b) {}
  Json(double d) : type_(Type::Number), d_(d) {}
  Json(int i) : type_(Type::Number), d_(i) {}
  Json(long i) : type_(Type::Number), d_(static_cast<double>(i)) {}
  Json(long long i) : type_(Type::Number), d_(static_cast<double>(i)) {}
  Json(unsigned long i) : type_(Type::Number), d_(static_cast<double>(i)) {}
  Json(unsigned long long i) : type_(Type::Number), d_(static_cast<double>(i)) {}
  Json(const char* s) : type_(Type::String), s_(s) {}
  Json(std::string s) : type_(Type::String), s_(std::move(s)) {}
  static Json array() {
    Json j;
    j.type_ = Type::Array;
    return j;
  }
  static Json object() {
    Json j;
    j.type_ = Type::Object;
    return j;
  }

  Type type() const { return type_; }
  bool isNull() const { return type_ == Type::Null; }
  bool isBool() const { return type_ == Type::Bool; }
  bool isNumber() const { return type_ == Type::Number; }
  bool isString() const { return type_ == Type::String; }
  bool isArray() const { return type_ == Type::Array; }
  bool isObject() const { return type_ == Type::Object; }
  double number() const;
  bool boolean() const;
  const std::string& string() const;
  const std::vector<Json>& items() const;
  const std::vector<std::pair<std::string, Json>>& members() const;
  /// Object member or nullptr.
  const Json* find(const std::string& key) const;
  const Json& at(const std::string& key) const;  ///< throws JsonError when missing
  double numberOr(const std::string& key, double fallback) const;
  std::string stringOr(const std::string& key, const std::string& fallback) const;

  Json& push(Json v);                         ///< array append
  Json& set(const std::string& key, Json v);  ///< object insert/replace

  std::string dump(int indent = -1) const;     ///< -1: one line
  static Json parse(const std::string& text);  ///< throws JsonError with position
  /// Reads and parses a file; JsonError's message starts with the path.
  static Json parseFile(const std::string& path);

 private:
  Type type_ = Type::Null;
  bool b_ = false;
  double d_ = 0;
  std::string s_;
  std::vector<Json> a_;
  std::vector<std::pair<std::string, Json>> o_;
};

}  // namespace tofgate
