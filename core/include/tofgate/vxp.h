#pragma once
// Varian RPM .vxp (version 1.6) reader and writer (DESIGN.md contract).
// [Header] key=value lines (CRC, Version, Data_layout, Patient_ID, Date, Total_study_time,
// Samples_per_second, Scale_factor), then [Data] rows
// amplitude(cm),phase(rad 0..2pi),timestamp(ms),validflag,ttlin,mark,ttlout.
// mark is "Z" at phase 0 (end-exhale), "P" at end-inhale, empty otherwise.
// Numbers are re-written in their shortest round-trip form, so read -> write reproduces
// every field of a file written that way (the real RPM export included).
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tofgate {

class VxpError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct VxpSample {
  double amplitude_cm = 0;
  double phase_rad = 0;
  double timestamp_ms = 0;
  int validflag = 0;
  int ttlin = 0;
  std::string mark;  ///< "", "Z" or "P"
  int ttlout = 0;
};

struct VxpFile {
  std::vector<std::pair<std::string, std::string>> header;  ///< in file order
  std::vector<VxpSample> samples;
  bool crlf = true;  ///< line endings (RPM writes CRLF); kept on a round trip
  std::string headerValue(const std::string& key) const;
  void setHeader(const std::string& key, const std::string& value);
};

VxpFile readVxp(const std::string& path);
VxpFile parseVxp(const std::string& text, const std::string& name);
std::string serializeVxp(const VxpFile& f);
void writeVxp(const std::string& path, const VxpFile& f);

/// The respiratory series of a file: time in s from the file's first row, amplitude in mm.
/// Rows with validflag -1 (no valid signal; what tofgate writes for an invalid sample) and
/// rows whose timestamp does not increase are skipped and counted in *skipped. RPM's other
/// flag values (0, -2) carry continuous amplitude in the real export and are kept.
void vxpSeries(const VxpFile& f, std::vector<double>* t_s, std::vector<double>* mm, size_t* skipped = nullptr);

/// The CRC tofgate writes in the header of the files it exports: CRC-16/CCITT-FALSE of the
/// serialized [Data] rows (each row plus its line ending). Varian's own CRC algorithm is not
/// public, so a file from RPM keeps its CRC value verbatim and is not checked against this.
unsigned vxpDataCrc(const VxpFile& f);

/// Shortest decimal text that parses back to exactly v.
std::string shortestDecimal(double v);

}  // namespace tofgate
