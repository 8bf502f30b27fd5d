// Markers CSV "id,x,y,z" (metres, camera frame; DESIGN.md "Markers"): the one reader and
// writer, declared in registration/nicp.h. Numbers never through the locale (numbers.h).
#include <fstream>
#include <sstream>

#include "tofgate/numbers.h"
#include "tofgate/registration/nicp.h"

namespace tofgate {

std::vector<Marker> readMarkersCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw RegistrationError(path + ": cannot open");
  std::vector<Marker> out;
  std::string line;
  size_t lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string f[4];
    int k = 0;
    while (k < 4 && std::getline(ls, f[k], ',')) ++k;
    Marker m;
    // Never the locale (the workstation runs under the user's LC_NUMERIC).
    const bool ok = k == 4 && parseNumber(f[0], &m.id) && parseNumber(f[1], &m.p.x()) && parseNumber(f[2], &m.p.y()) &&
                    parseNumber(f[3], &m.p.z()) && m.p.allFinite();
    if (!ok) {
      if (lineno == 1 && out.empty()) continue;  // header "id,x,y,z"
      throw RegistrationError(path + ":" + std::to_string(lineno) + ": expected 'id,x,y,z' (metres)");
    }
    if (m.p.norm() > 20.0)
      throw RegistrationError(path + ":" + std::to_string(lineno) + ": coordinates must be metres");
    out.push_back(m);
  }
  return out;
}

std::string markersCsv(const std::vector<Marker>& ms) {
  std::ostringstream o;
  o << "id,x,y,z\n";
  for (auto& m : ms)  // a '.' decimal point whatever the locale
    o << m.id << ',' << formatFixed(m.p.x(), 6) << ',' << formatFixed(m.p.y(), 6) << ',' << formatFixed(m.p.z(), 6)
      << '\n';
  return o.str();
}

}  // namespace tofgate
