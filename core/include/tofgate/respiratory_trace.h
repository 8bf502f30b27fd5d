#pragma once
// A 1-D respiratory trace (time in s, displacement in mm, anterior positive) loaded from the
// real recordings in ../shared/data/real: the extmarker CSVs ("Frame";"Timestamp";"x";"y";"z",
// ms and mm with decimal commas, ~10 Hz) or a Varian RPM .vxp (amplitude in cm).
#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace tofgate {

class TraceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RespiratoryTrace {
  std::vector<double> t_s;
  std::vector<double> value_mm;
  std::string source;
  size_t rejected_rows = 0;  ///< unparsable or glitch rows that were dropped
  double durationS() const { return t_s.empty() ? 0 : t_s.back() - t_s.front(); }
  /// Linear interpolation; t outside the trace wraps around (periodic replay).
  double valueAt(double t) const;
};

/// Extmarker CSV: takes the axis with the largest variance, oriented so inhale is positive
/// (exhale dwells longer, so the median sits nearer the exhale end), relative to its 5th
/// percentile. Glitch rows (jumps > 30 mm from the running median) are dropped and counted.
RespiratoryTrace loadExtmarkerTrace(const std::string& path);

/// Extmarker CSV as recorded: x, y, z (mm) of every row, in file order, the closing all-zero
/// row dropped (it is not a sample). TraceError for a row that does not parse.
std::vector<std::array<double, 3>> readExtmarkerXyz(const std::string& path);

/// The prediction protocol of Pohl et al. 2022 on the ExtMarker set in dir: the 27 files sorted
/// by name make 9 sequences of three markers; each sequence is rows (10 Hz by index) of 9
/// columns, marker-major x y z (mm), cut to its shortest marker. TraceError unless dir holds
/// exactly 27 CSV files.
std::vector<std::vector<std::vector<double>>> extmarkerProtocolSequences(const std::string& dir);

/// The protocol's time base: row i at 0.1 i s (10 Hz by index; the files' timestamps jump).
std::vector<double> extmarkerProtocolTimes(size_t rows);

/// The protocol's error of predictions for one sequence x: pred has x's shape, pred[o] is the
/// prediction made at row o for row o + h_steps. Over the test part (targets from row
/// first_target: 60 s): per marker the RMS of the 3-D error, averaged over the three markers
/// (mm); the largest 3-D error (mm); and the targets with no prediction (NaN), left out.
struct ExtmarkerProtocolError {
  double rms_mm = 0, max_mm = 0;
  size_t missing = 0;
};
ExtmarkerProtocolError extmarkerProtocolError(const std::vector<std::vector<double>>& x,
                                              const std::vector<std::vector<double>>& pred, int h_steps,
                                              size_t first_target = 600);

/// RPM .vxp: vxpSeries (amplitude cm -> mm, s from the file's first row, validflag -1 rows
/// dropped), then oriented and shifted like an extmarker trace.
RespiratoryTrace loadVxpTrace(const std::string& path);

/// By extension: .vxp -> RPM, otherwise extmarker CSV.
RespiratoryTrace loadTrace(const std::string& path);

}  // namespace tofgate
