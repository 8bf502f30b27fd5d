// Markers CSV "id,x,y,z" (metres, camera frame; DESIGN.md "Markers"): the one reader and
// writer, declared in registration/nicp.h. Numbers never through the locale (numbers.h).
#include <locale>
#include <sstream>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/text_lines.h"

namespace tofgate {

std::vector<Marker> readMarkersCsv(const std::string& path) {
  std::string text;
  if (!readWholeFile(path, text, nullptr)) throw RegistrationError(path + ": cannot open");
  std::vector<Marker> out;
  TextLines lines(text);
  TextLine tl;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    const size_t lineno = tl.number;
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string_view> f = splitCells(line, ',');  // (cells after the 4th ignored)
    Marker m;
    // Never the locale (the workstation runs under the user's LC_NUMERIC).
    const bool ok = f.size() >= 4 && parseNumber(f[0], &m.id) && parseNumber(f[1], &m.p.x()) &&
                    parseNumber(f[2], &m.p.y()) && parseNumber(f[3], &m.p.z()) && m.p.allFinite();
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
  o.imbue(std::locale::classic());  // (every number below is formatted without the locale anyway)
  o << "id,x,y,z\n";
  for (auto& m : ms)  // a '.' decimal point and no digit grouping whatever the locale
    o << std::to_string(m.id) << ',' << formatFixed(m.p.x(), 6) << ',' << formatFixed(m.p.y(), 6) << ','
      << formatFixed(m.p.z(), 6) << '\n';
  return o.str();
}

}  // namespace tofgate
