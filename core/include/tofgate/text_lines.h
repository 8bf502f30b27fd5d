#pragma once
// The one reader of delimited text lines (issue 13 §3) behind every text format tofgate reads:
// the signals CSV and two-column traces (signals_csv.h), the markers CSV, extmarker traces
// (respiratory_trace.h), the VXP export, a recording's timestamps.csv and tracker.csv. The
// formats differ in their headers, comments and checks - those stay with each reader; the line
// splitting, line numbers, CR LF and the partial last line of an interrupted writer are here.
// Cells are parsed with parseNumber (numbers.h: std::from_chars, never the locale).
#include <cstddef>
#include <string_view>
#include <vector>

namespace tofgate {

/// One line of a text, without its line end (LF or CR LF).
struct TextLine {
  std::string_view text;
  std::size_t number = 0;  ///< 1-based, counting every line (blank ones too)
  bool complete = true;    ///< false: the text ended without a line end (a writer interrupted mid-line)
};

/// The lines of a text in order, blank ones included (the formats differ on them). The text
/// must outlive the lines.
class TextLines {
 public:
  explicit TextLines(std::string_view text) : text_(text) {}
  /// The next line; false at the end of the text ("a\n" has one line, "a" one incomplete line).
  bool next(TextLine* line);

 private:
  std::string_view text_;
  std::size_t pos_ = 0, number_ = 0;
};

/// The cells of a line split at `sep`; no quoting (no tofgate format quotes). "a,,b" gives three
/// cells, "a," two (the last empty), "" one empty cell.
std::vector<std::string_view> splitCells(std::string_view line, char sep);

}  // namespace tofgate
