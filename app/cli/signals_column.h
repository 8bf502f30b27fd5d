#pragma once
// The --column C option of the commands on a signals CSV (gate, bin, export-vxp, compare).
#include <string>

#include "tofgate/signals_csv.h"

namespace tofgate::cli {

/// "abdomen" or "abdomen_mm" -> the column's index; UsageError naming the file's columns otherwise.
int signalsColumn(const SignalsTable& tab, const std::string& name);

}  // namespace tofgate::cli
