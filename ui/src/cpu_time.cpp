#include "tofgate/ui/cpu_time.h"

#include <QDir>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/resource.h>  // getrusage
#include <unistd.h>        // sysconf

namespace tofgate::ui {

double threadCpuS() {
  rusage u{};
  getrusage(RUSAGE_THREAD, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double rasteriserCpuS() {
  double total = 0;
  QDir tasks("/proc/self/task");
  const long hz = sysconf(_SC_CLK_TCK);
  for (const QString& tid : tasks.entryList(QDir::Dirs | QDir::NoDotAndDotDot)) {
    std::ifstream comm(("/proc/self/task/" + tid + "/comm").toStdString());
    std::string name;
    std::getline(comm, name);
    if (name.rfind("llvmpipe", 0) != 0 && name.rfind("softpipe", 0) != 0) continue;
    std::ifstream st(("/proc/self/task/" + tid + "/stat").toStdString());
    std::string line;
    std::getline(st, line);
    const size_t close = line.rfind(')');  // the name may hold spaces; fields follow it
    if (close == std::string::npos) continue;
    std::istringstream in(line.substr(close + 2));
    std::string field;
    unsigned long long utime = 0, stime = 0;
    for (int k = 3; k <= 15 && in >> field; ++k) {
      if (k == 14) utime = std::stoull(field);
      if (k == 15) stime = std::stoull(field);
    }
    total += static_cast<double>(utime + stime) / (hz > 0 ? hz : 100);
  }
  return total;
}

}  // namespace tofgate::ui
