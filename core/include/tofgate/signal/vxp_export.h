#pragma once
// A breathing signal as a Varian RPM .vxp 1.6 file (DESIGN.md "Varian RPM .vxp"), the one
// assembly behind `tofgate-cli export-vxp` (issue 13 §3: it lived in the CLI).
#include <string>
#include <vector>

#include "tofgate/vxp.h"

namespace tofgate {

struct VxpExport {
  VxpFile file;
  unsigned long end_exhale_marks = 0, end_inhale_marks = 0;
};

/// t_s: seconds, increasing; mm: the signal in millimetres (NaN = missing); gate: 1 where the
/// beam was on (empty: no gate column). Rows: amplitude in cm at 0.1 um, the phase of the
/// breathing analysis (BreathingAnalyzer, rad, 1e-4), timestamps in ms from the first sample,
/// validflag -1 where the signal is missing, ttlout = the gate; "Z" / "P" on the row nearest each
/// detected end-exhale / end-inhale. Header: Version 1.6, the data layout, Patient_ID, Date
/// (MM-DD-YYYY, as given), Total_study_time (s, 3 decimals), Samples_per_second (the median
/// rate), Scale_factor 10.0, and the data's CRC. CR LF line ends, as RPM writes them.
VxpExport vxpFromSignal(const std::vector<double>& t_s, const std::vector<double>& mm, const std::vector<double>& gate,
                        const std::string& patient_id, const std::string& date);

}  // namespace tofgate
