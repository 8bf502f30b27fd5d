#include "tofgate/json.h"

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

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
void escapeTo(std::string& out, const std::string& s) {
  out += '"';
  for (unsigned char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      default:
        if (c < 0x20) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", c);
          out += buf;
        } else {
          out += static_cast<char>(c);
        }
    }
  }
  out += '"';
}

struct Parser {
  const std::string& t;
  size_t p = 0;
  [[noreturn]] void err(const std::string& what) {
    throw JsonError("JSON parse error at offset " + std::to_string(p) + ": " + what);
  }
  void ws() {
    while (p < t.size() && (t[p] == ' ' || t[p] == '\n' || t[p] == '\t' || t[p] == '\r')) ++p;
  }
  bool lit(const char* s) {
    size_t n = std::char_traits<char>::length(s);
    if (t.compare(p, n, s) == 0) {
      p += n;
      return true;
    }
    return false;
  }
  std::string str() {
    if (t[p] != '"') err("expected string");
    ++p;
    std::string out;
    while (p < t.size() && t[p] != '"') {
      char c = t[p++];
      if (c == '\\') {
        if (p >= t.size()) err("bad escape");
        char e = t[p++];
        switch (e) {
          case 'n': out += '\n'; break;
          case 't': out += '\t'; break;
          case 'r': out += '\r'; break;
          case 'b': out += '\b'; break;
          case 'f': out += '\f'; break;
          case 'u': {
            if (p + 4 > t.size()) err("bad \\u escape");
            unsigned v = std::strtoul(t.substr(p, 4).c_str(), nullptr, 16);
            p += 4;
            if (v < 0x80) out += static_cast<char>(v);
            else if (v < 0x800) {
              out += char(0xC0 | (v >> 6));
              out += char(0x80 | (v & 0x3f));
            } else {
              out += char(0xE0 | (v >> 12));
              out += char(0x80 | ((v >> 6) & 0x3f));
              out += char(0x80 | (v & 0x3f));
            }
            break;
          }
          default: out += e;
        }
      } else {
        out += c;
      }
    }
    if (p >= t.size()) err("unterminated string");
    ++p;
    return out;
  }
  Json value(int depth) {
    if (depth > 200) err("nesting too deep");
    ws();
    if (p >= t.size()) err("unexpected end");
    char c = t[p];
    if (c == '{') {
      ++p;
      Json o = Json::object();
      ws();
      if (p < t.size() && t[p] == '}') {
        ++p;
        return o;
      }
      while (true) {
        ws();
        if (p >= t.size()) err("unexpected end in object");
        std::string k = str();
        ws();
        if (p >= t.size() || t[p] != ':') err("expected ':'");
        ++p;
        o.set(k, value(depth + 1));
        ws();
        if (p < t.size() && t[p] == ',') {
          ++p;
          continue;
        }
        if (p < t.size() && t[p] == '}') {
          ++p;
          return o;
        }
        err("expected ',' or '}'");
      }
    }
    if (c == '[') {
      ++p;
      Json a = Json::array();
      ws();
      if (p < t.size() && t[p] == ']') {
        ++p;
        return a;
      }
      while (true) {
        a.push(value(depth + 1));
        ws();
        if (p < t.size() && t[p] == ',') {
          ++p;
          continue;
        }
        if (p < t.size() && t[p] == ']') {
          ++p;
          return a;
        }
        err("expected ',' or ']'");
      }
    }
    if (c == '"') return Json(str());
    if (lit("true")) return Json(true);
    if (lit("false")) return Json(false);
    if (lit("null")) return Json();
    // std::from_chars: JSON numbers never depend on the locale (strtod read "0.5" as 0 under
    // de_DE, whose LC_NUMERIC the workstation inherits through QApplication).
    const char* start = t.c_str() + p;
    double d = 0;
    const size_t used = parseNumberPrefix(std::string_view(start, t.size() - p), &d);
    if (used == 0 || start[0] == ' ' || start[0] == '+') err("unexpected character");
    p += used;
    return Json(d);
  }
};
}  // namespace

void Json::dumpTo(std::string& out, int indent, int level) const {
  auto nl = [&](int l) {
    if (indent < 0) return;
    out += '\n';
    out.append(static_cast<size_t>(indent * l), ' ');
  };
  switch (type_) {
    case Type::Null: out += "null"; break;
    case Type::Bool: out += b_ ? "true" : "false"; break;
    case Type::Number: {
      if (!std::isfinite(d_)) {
        out += "null";
        break;
      }
      // The C locale's %.0f / %.10g whatever the process locale.
      out += d_ == std::floor(d_) && std::fabs(d_) < 1e15 ? formatFixed(d_, 0) : formatGeneral(d_, 10);
      break;
    }
    case Type::String: escapeTo(out, s_); break;
    case Type::Array:
      out += '[';
      for (size_t i = 0; i < a_.size(); ++i) {
        if (i) out += indent < 0 ? "," : ",";
        nl(level + 1);
        a_[i].dumpTo(out, indent, level + 1);
      }
      if (!a_.empty()) nl(level);
      out += ']';
      break;
    case Type::Object:
      out += '{';
      for (size_t i = 0; i < o_.size(); ++i) {
        if (i) out += ",";
        nl(level + 1);
        escapeTo(out, o_[i].first);
        out += indent < 0 ? ":" : ": ";
        o_[i].second.dumpTo(out, indent, level + 1);
      }
      if (!o_.empty()) nl(level);
      out += '}';
      break;
  }
}

std::string Json::dump(int indent) const {
  std::string out;
  dumpTo(out, indent, 0);
  return out;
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
  Parser ps{text};
  Json v = ps.value(0);
  ps.ws();
  if (ps.p != text.size()) ps.err("trailing characters");
  return v;
}

}  // namespace tofgate
