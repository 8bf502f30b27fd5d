#include "signals_column.h"

#include "command.h"

namespace tofgate::cli {

int signalsColumn(const SignalsTable& tab, const std::string& name) {
  int c = tab.column(name);
  if (c < 0) c = tab.column(name + "_mm");
  if (c <= 0) {
    std::string have;
    for (size_t i = 1; i < tab.columns.size(); ++i) have += (i > 1 ? ", " : "") + tab.columns[i];
    throw UsageError("no column '" + name + "' (the file has: " + have + ")");
  }
  return c;
}

}  // namespace tofgate::cli
