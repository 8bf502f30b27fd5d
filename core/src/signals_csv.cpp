#include "tofgate/signals_csv.h"
#include "tofgate/numbers.h"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

namespace tofgate {

namespace {
std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

bool parseCell(const std::string& f, double* v) {
  size_t b = f.find_first_not_of(" \t"), e = f.find_last_not_of(" \t");
  if (b == std::string::npos) {
    *v = NAN;
    return true;
  }
  std::string s = f.substr(b, e - b + 1);
  if (s == "nan" || s == "NaN" || s == "NAN") {
    *v = NAN;
    return true;
  }
  return tofgate::parseNumber(std::string_view(s), v);
}

std::ifstream openOrThrow(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw SignalsCsvError(path + ": cannot open");
  return in;
}
}  // namespace

int SignalsTable::column(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i)
    if (columns[i] == name) return static_cast<int>(i);
  return -1;
}

SignalsTable readSignalsCsv(const std::string& path) {
  auto in = openOrThrow(path);
  SignalsTable tab;
  std::string line;
  if (!std::getline(in, line)) throw SignalsCsvError(path + ": empty file");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  tab.header_line = line;
  tab.columns = split(line, ',');
  if (tab.columns.empty() || tab.columns[0] != "t")
    throw SignalsCsvError(path + ":1: not a signals CSV (the first column must be 't')");
  tab.values.assign(tab.columns.size(), {});
  size_t lineno = 1;
  double prev_t = -INFINITY;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    auto f = split(line, ',');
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
                              "' is not a number: '" + f[c] + "'");
      if (c == 0) {
        if (!std::isfinite(v)) throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": missing time");
        if (v <= prev_t) throw SignalsCsvError(path + ":" + std::to_string(lineno) + ": time is not increasing");
        prev_t = v;
      }
      tab.values[c].push_back(v);
    }
    tab.raw_rows.push_back(line);
  }
  if (tab.raw_rows.empty()) throw SignalsCsvError(path + ": no data rows");
  return tab;
}

void readTwoColumnCsv(const std::string& path, std::vector<double>* t, std::vector<double>* v) {
  auto in = openOrThrow(path);
  t->clear();
  v->clear();
  std::string line;
  size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    auto f = split(line, line.find(';') != std::string::npos ? ';' : ',');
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

void SignalsCsvWriter::row(double t_s, const std::vector<double>& values) {
  text_ += formatFixed(t_s, 6);
  for (size_t k = 0; k < columns_.size(); ++k) {
    text_ += ',';
    if (k < values.size() && std::isfinite(values[k])) text_ += formatFixed(values[k], columns_[k].decimals);
  }
  text_ += '\n';
  ++rows_;
}

}  // namespace tofgate
