#pragma once
// tracker.csv (DESIGN.md "Tracker recording"): header t,tool,status,x_mm,y_mm,z_mm,qw,qx,qy,qz;
// one line per tool per sample, the lines of one sample consecutive with the same t (seconds,
// tracker clock); position and quaternion empty unless the status is OK. Numbers with a '.'
// whatever the locale.
#include <string>

#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

extern const char* const kTrackerCsvHeader;

/// Parses the text of a tracker.csv. Throws TrackerFormatError (with the line number) for a
/// wrong header or a malformed line; an incomplete last line (no newline: the writer was killed)
/// is dropped and counted; samples going back in time are dropped and counted; an OK line with
/// a NaN or non-unit quaternion is read as MISSING and counted.
TrackerRecording parseTrackerCsv(const std::string& text, const std::string& name);
TrackerRecording readTrackerCsv(const std::string& path);
/// The lines of one sample (no header).
std::string serializeTrackerSample(const TrackerSample& s);
/// The whole file, atomically (path.part, fsync, rename).
void writeTrackerCsv(const std::string& path, const TrackerRecording& rec);

/// Appends samples as they arrive, each one with a single write() and fsync: after a SIGKILL
/// every completed sample is in the file, at most the last line is incomplete (and the reader
/// drops it).
class TrackerCsvWriter {
 public:
  explicit TrackerCsvWriter(const std::string& path);  ///< truncates; throws TrackerFormatError
  ~TrackerCsvWriter();
  TrackerCsvWriter(const TrackerCsvWriter&) = delete;
  TrackerCsvWriter& operator=(const TrackerCsvWriter&) = delete;
  void append(const TrackerSample& s);  ///< throws TrackerFormatError on a write error
  size_t samples() const { return samples_; }

 private:
  int fd_ = -1;
  std::string path_;
  size_t samples_ = 0;
};

}  // namespace tofgate
