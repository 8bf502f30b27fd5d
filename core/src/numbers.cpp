#include "tofgate/numbers.h"

#include <charconv>
#include <cmath>
#include <cstdio>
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

namespace {
// Days since 1970-01-01 of a proleptic Gregorian date and back (H. Hinnant's civil calendar
// algorithms, public domain); no time zone, no locale.
std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const unsigned yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}
void civilFromDays(std::int64_t z, std::int64_t* y, unsigned* m, unsigned* d) {
  z += 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const unsigned doe = static_cast<unsigned>(z - era * 146097);
  const unsigned yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const unsigned doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const unsigned mp = (5 * doy + 2) / 153;
  *d = doy - (153 * mp + 2) / 5 + 1;
  *m = mp < 10 ? mp + 3 : mp - 9;
  *y = static_cast<std::int64_t>(yoe) + era * 400 + (*m <= 2);
}
}  // namespace

std::string formatUtcIso(std::int64_t t) {
  const std::int64_t days = (t >= 0 ? t : t - 86399) / 86400, sec = t - days * 86400;
  std::int64_t y;
  unsigned m, d;
  civilFromDays(days, &y, &m, &d);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%04lld-%02u-%02uT%02lld:%02lld:%02lldZ", static_cast<long long>(y), m, d,
                static_cast<long long>(sec / 3600), static_cast<long long>(sec / 60 % 60),
                static_cast<long long>(sec % 60));
  return buf;
}

bool parseUtcIso(std::string_view s, std::int64_t* out) {
  if (s.size() != 20 || s[4] != '-' || s[7] != '-' || s[10] != 'T' || s[13] != ':' || s[16] != ':' || s[19] != 'Z')
    return false;
  auto field = [&](size_t at, size_t n, int* v) {
    for (size_t i = at; i < at + n; ++i)
      if (s[i] < '0' || s[i] > '9') return false;
    return std::from_chars(s.data() + at, s.data() + at + n, *v).ec == std::errc();
  };
  int y, mo, d, h, mi, se;
  if (!field(0, 4, &y) || !field(5, 2, &mo) || !field(8, 2, &d) || !field(11, 2, &h) || !field(14, 2, &mi) ||
      !field(17, 2, &se))
    return false;
  if (mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 || se > 60) return false;
  const std::int64_t days = daysFromCivil(y, static_cast<unsigned>(mo), static_cast<unsigned>(d));
  std::int64_t yy;
  unsigned mm, dd;
  civilFromDays(days, &yy, &mm, &dd);
  if (static_cast<int>(mm) != mo || static_cast<int>(dd) != d) return false;  // 2026-02-30
  *out = days * 86400 + h * 3600 + mi * 60 + se;
  return true;
}

}  // namespace tofgate
