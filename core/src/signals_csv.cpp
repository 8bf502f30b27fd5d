#include "tofgate/signals_csv.h"
#include "tofgate/numbers.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <sstream>

#include "tofgate/fs_util.h"
#include "tofgate/text_lines.h"

namespace tofgate {

namespace {
// A number cell: spaces around it ignored; empty or "nan" is a missing value (NaN).
bool parseCell(std::string_view f, double* v) {
  const size_t b = f.find_first_not_of(" \t"), e = f.find_last_not_of(" \t");
  if (b == std::string_view::npos) {
    *v = NAN;
    return true;
  }
  const std::string_view s = f.substr(b, e - b + 1);
  if (s == "nan" || s == "NaN" || s == "NAN") {
    *v = NAN;
    return true;
  }
  return tofgate::parseNumber(s, v);
}

std::string readOrThrow(const std::string& path) {
  std::string text;
  if (!readWholeFile(path, text, nullptr)) throw SignalsCsvError(path + ": cannot open");
  return text;
}
}  // namespace

int SignalsTable::column(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  return -1;
}

SignalsTable readSignalsCsv(const std::string& path) {
  const std::string text = readOrThrow(path);
  TextLines lines(text);
  TextLine tl;
  SignalsTable tab;
  if (!lines.next(&tl)) throw SignalsCsvError(path + ": empty file");
  tab.header_line = std::string(tl.text);
  for (std::string_view c : splitCells(tl.text, ',')) tab.columns.emplace_back(c);
  if (tab.columns.empty() || tab.columns[0] != "t")
    throw SignalsCsvError(path + ":1: not a signals CSV (the first column must be 't')");
  tab.values.assign(tab.columns.size(), {});
  double prev_t = -INFINITY;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    const size_t lineno = tl.number;
    if (line.empty()) continue;
    const std::vector<std::string_view> f = splitCells(line, ',');
    if (f.size() != tab.columns.size())
      throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": " + std::to_string(f.size()) +
                            " fields, the header has " + std::to_string(tab.columns.size()));
    for (size_t c = 0; c < f.size(); ++c) {
      double v;
      if (tab.columns[c] == "reason") {  // the text column tofgate's gate command adds
        tab.values[c].push_back(NAN);
        continue;
      }
      if (!parseCell(f[c], &v))
        throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": column '" + tab.columns[c] +
                              "' is not a number: '" + std::string(f[c]) + "'");
      if (c == 0) {
        if (!std::isfinite(v)) throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": missing time");
        if (v <= prev_t) throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": time is not increasing");
        prev_t = v;
      }
      tab.values[c].push_back(v);
    }
    tab.raw_rows.emplace_back(line);
  }
  if (tab.raw_rows.empty()) throw SignalsCsvError(path + ": no data rows");
  return tab;
}

void readTwoColumnCsv(const std::string& path, std::vector<double>* t, std::vector<double>* v) {
  const std::string text = readOrThrow(path);
  t->clear();
  v->clear();
  TextLines lines(text);
  TextLine tl;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    const size_t lineno = tl.number;
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string_view> f = splitCells(line, line.find(';') != std::string_view::npos ? ';' : ',');
    double a, b;
    if (f.size() < 2 || !parseCell(f[0], &a) || !parseCell(f[1], &b)) {
      if (lineno == 1) continue;  // header
      throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": expected 't,value'");
    }
    if (!std::isfinite(a)) throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": missing time");
    if (!t->empty() && a <= t->back())
      throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": time is not increasing");
    t->push_back(a);
    v->push_back(b);
  }
  if (t->size() < 2) throw SignalsCsvError(path + ": fewer than 2 rows");
}

}  // namespace tofgate

namespace tofgate {

SignalsCsvWriter::SignalsCsvWriter(const std::vector<Column>& columns) : columns_(columns) {
  text_ = "t";
  for (const Column& c : columns_) text_ += "," + c.name;
  text_ += '\n';
}

std::string signalsCell(double v, int decimals) { return std::isfinite(v) ? formatFixed(v, decimals) : ""; }

void SignalsCsvWriter::row(double t_s, const std::vector<double>& values) {
  text_ += formatFixed(t_s, 6);
  for (size_t k = 0; k < columns_.size(); ++k) {
    text_ += ',';
    if (k < values.size()) text_ += signalsCell(values[k], columns_[k].decimals);
  }
  text_ += '\n';
  ++rows_;
}

}  // namespace tofgate
