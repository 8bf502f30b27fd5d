#include "tofgate/numbers.h"

#include <charconv>
#include <cmath>
#include <system_error>

namespace tofgate {

namespace {
std::string chars(double v, std::chars_format fmt, int precision) {
  char buf[400];  // fixed format of 1e308 with decimals
  const auto r = std::to_chars(buf, buf + sizeof buf, v, fmt, precision);
  if (r.ec != std::errc()) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  return std::string(buf, r.ptr);
}

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  if (s.size() > 1 && s.front() == '+') s.remove_prefix(1);
  return s;
}

template <class T>
bool parseWhole(std::string_view s, T* out) {
  s = trimmed(s);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}
}  // namespace

std::string formatFixed(double v, int decimals) {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  return chars(v, std::chars_format::fixed, decimals);
}

std::string formatGeneral(double v, int precision) {
  if (!std::isfinite(v)) return std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf");
  return chars(v, std::chars_format::general, precision);
}

bool parseNumber(std::string_view s, double* out) { return parseWhole(s, out); }
bool parseNumber(std::string_view s, int* out) { return parseWhole(s, out); }

size_t parseNumberPrefix(std::string_view s, double* out) {
  size_t lead = 0;
  while (lead < s.size() && (s[lead] == ' ' || s[lead] == '\t')) ++lead;
  std::string_view t = s.substr(lead);
  if (!t.empty() && t.front() == '+') {
    t.remove_prefix(1);
    ++lead;
  }
  const auto r = std::from_chars(t.data(), t.data() + t.size(), *out);
  if (r.ec != std::errc() || r.ptr == t.data()) return 0;
  return lead + static_cast<size_t>(r.ptr - t.data());
}

}  // namespace tofgate
