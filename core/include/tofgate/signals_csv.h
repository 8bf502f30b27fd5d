#pragma once
// Reader of the signals CSV contract (DESIGN.md): header "t,thorax_mm,abdomen_mm[,...][,gate]",
// one row per frame, empty field = no valid value (read as NaN). Every row keeps its text so
// tools can append columns without re-formatting the input.
#include <stdexcept>
#include <string>
#include <vector>

namespace tofgate {

class SignalsCsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct SignalsTable {
  std::string header_line;
  std::vector<std::string> columns;         ///< including "t"
  std::vector<std::string> raw_rows;        ///< row text without the line ending
  std::vector<std::vector<double>> values;  ///< values[column][row]; NaN for an empty field
  size_t rows() const { return raw_rows.size(); }
  /// Index of a column or -1.
  int column(const std::string& name) const;
  const std::vector<double>& t() const { return values.at(0); }
};

/// A "reason" column (text, written by `tofgate-cli gate`) reads as NaN; every other column
/// must be numeric. Errors name the file and line: missing "t" first column, a row with the wrong number of
/// fields, a non-numeric field, time not strictly increasing, no rows.
SignalsTable readSignalsCsv(const std::string& path);

/// One cell of the contract: `decimals` places, an empty field for a NaN or an infinity, never
/// the locale (the writer below, and the columns the CLI's gate and bin append).
std::string signalsCell(double v, int decimals);

/// Writer of the same contract, the one every tool uses (CLI `signals`, the workstation's
/// analysis and its plots' CSV export): t in s with 6 decimals, the other columns with their own
/// decimals (signals 4, a 0/1 "gate" 0), an empty field for a NaN; never the locale.
class SignalsCsvWriter {
 public:
  struct Column {
    std::string name;
    int decimals = 4;
  };
  explicit SignalsCsvWriter(const std::vector<Column>& columns);
  /// values[k] for columns[k] (missing ones empty).
  void row(double t_s, const std::vector<double>& values);
  const std::string& text() const { return text_; }
  size_t rows() const { return rows_; }

 private:
  std::vector<Column> columns_;
  std::string text_;
  size_t rows_ = 0;
};

/// A two-column reference CSV "t,value" (header optional; ',' or ';' separated).
void readTwoColumnCsv(const std::string& path, std::vector<double>* t, std::vector<double>* v);

}  // namespace tofgate
