#include "tofgate/respiratory_trace.h"

#include "tofgate/numbers.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include "tofgate/fs_util.h"
#include "tofgate/stats.h"  // percentileOf: the one percentile
#include "tofgate/text_lines.h"
#include "tofgate/vxp.h"

namespace tofgate {

double RespiratoryTrace::valueAt(double t) const {
  if (t_s.empty()) return 0.0;
  if (t_s.size() == 1) return value_mm[0];
  double t0 = t_s.front(), d = t_s.back() - t0;
  double tt = std::fmod(t - t0, d);
  if (tt < 0) tt += d;
  tt += t0;
  auto it = std::upper_bound(t_s.begin(), t_s.end(), tt);
  size_t i = static_cast<size_t>(std::max<std::ptrdiff_t>(1, it - t_s.begin()));
  if (i >= t_s.size()) i = t_s.size() - 1;
  double a = (tt - t_s[i - 1]) / (t_s[i] - t_s[i - 1]);
  return value_mm[i - 1] + a * (value_mm[i] - value_mm[i - 1]);
}

namespace {
double parseDecimalComma(std::string_view cell, bool* ok) {
  std::string s(cell);
  s.erase(std::remove(s.begin(), s.end(), '"'), s.end());
  std::replace(s.begin(), s.end(), ',', '.');
  double v = NAN;
  *ok = parseNumber(s, &v) && std::isfinite(v);
  return v;
}

void orientAndShift(RespiratoryTrace& tr) {
  double p5 = percentileOf(tr.value_mm, 0.05), p50 = percentileOf(tr.value_mm, 0.5),
         p95 = percentileOf(tr.value_mm, 0.95);
  double sign = (p50 - p5) <= (p95 - p50) ? 1.0 : -1.0;
  double base = sign > 0 ? p5 : -p95;
  for (auto& v : tr.value_mm) v = sign * v - base;
}
}  // namespace

namespace {
/// Each data row of an extmarker CSV: f(ok, timestamp ms, x, y, z) - ok false for a row that
/// does not parse. The header row ("Frame";...) is skipped.
template <class F>
void forEachExtmarkerRow(const std::string& path, F&& f) {
  std::string text;
  if (!readWholeFile(path, text, nullptr)) throw TraceError(path + ": cannot open");
  bool first = true;
  TextLines lines(text);
  TextLine tl;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    if (line.empty()) continue;
    if (first) {
      first = false;
      if (line.find("Frame") != std::string::npos) continue;
    }
    const std::vector<std::string_view> c = splitCells(line, ';');
    bool ok = c.size() >= 5;
    double v[4] = {0, 0, 0, 0};
    for (int k = 0; ok && k < 4; ++k) v[k] = parseDecimalComma(c[k + 1], &ok);
    f(ok, v);
  }
}
}  // namespace

std::vector<std::array<double, 3>> readExtmarkerXyz(const std::string& path) {
  std::vector<std::array<double, 3>> rows;
  size_t bad = 0;
  bool last_zero = false;
  forEachExtmarkerRow(path, [&](bool ok, const double* v) {
    if (!ok) {
      ++bad;
      return;
    }
    rows.push_back({v[1], v[2], v[3]});
    last_zero = v[0] == 0 && v[1] == 0 && v[2] == 0 && v[3] == 0;
  });
  if (bad > 0)
    throw TraceError(path + ": " + std::to_string(bad) + " rows are not 'frame;ms;x;y;z' (not an extmarker CSV?)");
  if (last_zero) rows.pop_back();  // the closing all-zero row is not a sample
  if (rows.size() < 20) throw TraceError(path + ": fewer than 20 rows (not an extmarker CSV?)");
  return rows;
}

std::vector<std::vector<std::vector<double>>> extmarkerProtocolSequences(const std::string& dir) {
  std::vector<std::string> names;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.path().extension() == ".csv") names.push_back(e.path().string());
  if (ec) throw TraceError(dir + ": " + ec.message());
  std::sort(names.begin(), names.end());
  if (names.size() != 27)
    throw TraceError(dir + ": " + std::to_string(names.size()) + " CSV files, the ExtMarker set has 27");
  std::vector<std::vector<std::vector<double>>> seqs;
  for (size_t s = 0; s < 9; ++s) {
    std::vector<std::array<double, 3>> m[3];
    size_t n = SIZE_MAX;
    for (size_t i = 0; i < 3; ++i) {
      m[i] = readExtmarkerXyz(names[3 * s + i]);
      n = std::min(n, m[i].size());
    }
    std::vector<std::vector<double>> rows(n, std::vector<double>(9));
    for (size_t t = 0; t < n; ++t)
      for (size_t i = 0; i < 3; ++i)
        for (size_t c = 0; c < 3; ++c) rows[t][3 * i + c] = m[i][t][c];
    seqs.push_back(std::move(rows));
  }
  return seqs;
}

std::vector<double> extmarkerProtocolTimes(size_t rows) {
  std::vector<double> t(rows);
  for (size_t i = 0; i < rows; ++i) t[i] = 0.1 * static_cast<double>(i);
  return t;
}

ExtmarkerProtocolError extmarkerProtocolError(const std::vector<std::vector<double>>& x,
                                              const std::vector<std::vector<double>>& pred, int h_steps,
                                              size_t first_target) {
  ExtmarkerProtocolError out;
  const size_t h = static_cast<size_t>(std::max(h_steps, 0));
  for (size_t mk = 0; mk < 3; ++mk) {
    double sse = 0;
    size_t n = 0;
    for (size_t tt = std::max(first_target, h); tt < x.size() && tt < pred.size() + h; ++tt) {
      double e2 = 0;
      for (size_t c = 3 * mk; c < 3 * mk + 3; ++c) {
        const double e = pred[tt - h][c] - x[tt][c];
        e2 += e * e;
      }
      if (!std::isfinite(e2)) {
        ++out.missing;
        continue;
      }
      sse += e2;
      ++n;
      out.max_mm = std::max(out.max_mm, std::sqrt(e2));
    }
    out.rms_mm += (n ? std::sqrt(sse / static_cast<double>(n)) : NAN) / 3;
  }
  return out;
}

RespiratoryTrace loadExtmarkerTrace(const std::string& path) {
  std::vector<double> t, x[3];
  RespiratoryTrace tr;
  tr.source = path;
  forEachExtmarkerRow(path, [&](bool ok, const double* v) {
    if (!ok || (!t.empty() && !(v[0] / 1000.0 > t.back()))) {
      ++tr.rejected_rows;
      return;
    }
    t.push_back(v[0] / 1000.0);
    for (int k = 0; k < 3; ++k) x[k].push_back(v[k + 1]);
  });
  if (t.size() < 20) throw TraceError(path + ": fewer than 20 valid rows (not an extmarker CSV?)");
  // Drop glitch rows: far from the median of their neighbourhood on any axis.
  std::vector<bool> keep(t.size(), true);
  const int half = 5;
  for (size_t i = 0; i < t.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      std::vector<double> w;
      for (long j = static_cast<long>(i) - half; j <= static_cast<long>(i) + half; ++j)
        if (j >= 0 && j < static_cast<long>(t.size())) w.push_back(x[k][j]);
      if (std::fabs(x[k][i] - percentileOf(w, 0.5)) > 30.0) keep[i] = false;
    }
  }
  std::vector<double> tt, xx[3];
  for (size_t i = 0; i < t.size(); ++i) {
    if (!keep[i]) {
      ++tr.rejected_rows;
      continue;
    }
    tt.push_back(t[i]);
    for (int k = 0; k < 3; ++k) xx[k].push_back(x[k][i]);
  }
  int best = 0;
  double best_var = -1;
  for (int k = 0; k < 3; ++k) {
    double m = 0, v = 0;
    for (double a : xx[k]) m += a;
    m /= xx[k].size();
    for (double a : xx[k]) v += (a - m) * (a - m);
    if (v > best_var) {
      best_var = v;
      best = k;
    }
  }
  double t0 = tt.front();
  for (auto& a : tt) a -= t0;
  tr.t_s = tt;
  tr.value_mm = xx[best];
  orientAndShift(tr);
  return tr;
}

RespiratoryTrace loadVxpTrace(const std::string& path) {
  VxpFile f;
  try {
    f = readVxp(path);
  } catch (const VxpError& e) {
    throw TraceError(e.what());
  }
  RespiratoryTrace tr;
  tr.source = path;
  vxpSeries(f, &tr.t_s, &tr.value_mm, &tr.rejected_rows);
  if (tr.t_s.size() < 20) throw TraceError(path + ": fewer than 20 valid samples");
  orientAndShift(tr);
  return tr;
}

RespiratoryTrace loadTrace(const std::string& path) {
  if (path.size() > 4 && path.substr(path.size() - 4) == ".vxp") return loadVxpTrace(path);
  return loadExtmarkerTrace(path);
}

}  // namespace tofgate
