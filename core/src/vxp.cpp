#include "tofgate/vxp.h"
#include "tofgate/numbers.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "tofgate/fs_util.h"
#include "tofgate/text_lines.h"

namespace tofgate {

std::string VxpFile::headerValue(const std::string& key) const {
  for (auto& kv : header)
    if (kv.first == key) return kv.second;
  return {};
}

void VxpFile::setHeader(const std::string& key, const std::string& value) {
  for (auto& kv : header)
    if (kv.first == key) {
      kv.second = value;
      return;
    }
  header.emplace_back(key, value);
}

std::string shortestDecimal(double v) {
  std::string s;
  for (int prec = 1; prec <= 17; ++prec) {
    s = formatGeneral(v, prec);
    double back = NAN;
    if (parseNumber(s, &back) && back == v) break;
  }
  // Keep RPM's plain decimal style (no exponent) where %g chose one for small values.
  if (s.find('e') != std::string::npos) {
    s = formatFixed(v, 10);
    while (!s.empty() && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
  }
  return s;
}

VxpFile parseVxp(const std::string& text, const std::string& name) {
  VxpFile f;
  f.crlf = text.find("\r\n") != std::string::npos;
  enum { None, Header, Data } section = None;
  TextLines lines(text);
  TextLine tl;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    const size_t lineno = tl.number;
    if (line.empty()) continue;
    if (line == "[Header]") {
      section = Header;
      continue;
    }
    if (line == "[Data]") {
      section = Data;
      continue;
    }
    auto where = [&] { return name + ": line " + std::to_string(lineno) + ": "; };
    if (section == Header) {
      auto eq = line.find('=');
      if (eq == std::string::npos) throw VxpError(where() + "header line without '='");
      f.header.emplace_back(std::string(line.substr(0, eq)), std::string(line.substr(eq + 1)));
    } else if (section == Data) {
      const std::vector<std::string_view> c = splitCells(line, ',');
      if (c.size() != 7) throw VxpError(where() + "expected 7 columns, got " + std::to_string(c.size()));
      auto num = [&](std::string_view s, const char* col) {
        double v = NAN;
        if (!parseNumber(s, &v)) throw VxpError(where() + "bad " + col + " '" + std::string(s) + "'");
        return v;
      };
      VxpSample smp;
      smp.amplitude_cm = num(c[0], "amplitude");
      smp.phase_rad = num(c[1], "phase");
      smp.timestamp_ms = num(c[2], "timestamp");
      // Flags are small integers (found by fuzz_vxp: 1e27 overflowed the conversion to int).
      auto flag = [&](std::string_view s, const char* col) {
        const double v = num(s, col);
        if (!(std::fabs(v) <= 1e6)) throw VxpError(where() + "bad " + col + " '" + std::string(s) + "'");
        return static_cast<int>(v);
      };
      smp.validflag = flag(c[3], "validflag");
      smp.ttlin = flag(c[4], "ttlin");
      smp.mark = std::string(c[5]);
      smp.ttlout = flag(c[6], "ttlout");
      f.samples.push_back(smp);
    } else {
      throw VxpError(name + ": line " + std::to_string(lineno) + ": data before [Header] (not a .vxp file?)");
    }
  }
  if (section != Data) throw VxpError(name + ": no [Data] section (not a .vxp file, or truncated)");
  return f;
}

VxpFile readVxp(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw VxpError(path + ": " + err);
  return parseVxp(text, path);
}

namespace {
std::string serializeRows(const VxpFile& f) {
  const char* eol = f.crlf ? "\r\n" : "\n";
  std::string out;
  for (auto& s : f.samples) {
    out += shortestDecimal(s.amplitude_cm) + "," + shortestDecimal(s.phase_rad) + "," +
           shortestDecimal(s.timestamp_ms) + "," + std::to_string(s.validflag) + "," + std::to_string(s.ttlin) + "," +
           s.mark + "," + std::to_string(s.ttlout) + eol;
  }
  return out;
}
}  // namespace

std::string serializeVxp(const VxpFile& f) {
  const char* eol = f.crlf ? "\r\n" : "\n";
  std::string out = std::string("[Header]") + eol;
  for (auto& kv : f.header) out += kv.first + "=" + kv.second + eol;
  out += std::string("[Data]") + eol;
  return out + serializeRows(f);
}

void vxpSeries(const VxpFile& f, std::vector<double>* t_s, std::vector<double>* mm, size_t* skipped) {
  t_s->clear();
  mm->clear();
  size_t n_skip = 0;
  const double t0 = f.samples.empty() ? 0 : f.samples.front().timestamp_ms;
  for (auto& s : f.samples) {
    const double t = (s.timestamp_ms - t0) / 1000.0;
    if (s.validflag == -1 || !std::isfinite(s.amplitude_cm) || (!t_s->empty() && !(t > t_s->back()))) {
      ++n_skip;
      continue;
    }
    t_s->push_back(t);
    mm->push_back(s.amplitude_cm * 10.0);
  }
  if (skipped) *skipped = n_skip;
}

unsigned vxpDataCrc(const VxpFile& f) {
  unsigned crc = 0xFFFF;
  for (unsigned char c : serializeRows(f)) {
    crc ^= static_cast<unsigned>(c) << 8;
    for (int k = 0; k < 8; ++k) crc = (crc & 0x8000) ? ((crc << 1) ^ 0x1021) & 0xFFFF : (crc << 1) & 0xFFFF;
  }
  return crc;
}

void writeVxp(const std::string& path, const VxpFile& f) {
  std::string err;
  if (!writeFileAtomic(path, serializeVxp(f), &err)) throw VxpError(path + ": " + err);
}

}  // namespace tofgate
