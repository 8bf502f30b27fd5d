#include "tofgate/signal/roi.h"
#include "tofgate/enum_names.h"

#include <cstdio>

#include "tofgate/fs_util.h"

namespace tofgate {

namespace {
constexpr EnumName<HeadDirection> kHeadDirections[] = {{HeadDirection::Up, "up"},
                                                       {HeadDirection::Down, "down"},
                                                       {HeadDirection::Left, "left"},
                                                       {HeadDirection::Right, "right"}};
static_assert(std::size(kHeadDirections) == static_cast<size_t>(HeadDirection::Right) + 1);
}  // namespace

bool parseHeadDirection(const std::string& s, HeadDirection* out) { return parseEnumName(kHeadDirections, s, out); }
const char* toString(HeadDirection h) { return enumName(kHeadDirections, h, "right"); }

Roi Roi::rect(const std::string& name, double x, double y, double w, double h) {
  Roi r;
  r.name = name;
  r.is_rect = true;
  r.polygon = {{x, y}, {x + w, y}, {x + w, y + h}, {x, y + h}};
  return r;
}

bool Roi::contains(double x, double y) const {
  bool in = false;
  const size_t n = polygon.size();
  for (size_t i = 0, j = n - 1; i < n; j = i++) {
    const auto &a = polygon[i], &b = polygon[j];
    if ((a.y() > y) != (b.y() > y) && x < (b.x() - a.x()) * (y - a.y()) / (b.y() - a.y()) + a.x()) in = !in;
  }
  return in;
}

std::vector<std::uint8_t> Roi::rasterize(int width, int height) const {
  std::vector<std::uint8_t> m(static_cast<size_t>(width) * height, 0);
  if (polygon.size() < 3) return m;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (auto& p : polygon) {
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y());
    y1 = std::max(y1, p.y());
  }
  const int v0 = std::max(0, static_cast<int>(std::floor(y0))),
            v1 = std::min(height - 1, static_cast<int>(std::ceil(y1)));
  const int u0 = std::max(0, static_cast<int>(std::floor(x0))),
            u1 = std::min(width - 1, static_cast<int>(std::ceil(x1)));
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u)
      if (contains(u + 0.5, v + 0.5)) m[static_cast<size_t>(v) * width + u] = 1;
  return m;
}

std::uint32_t defaultRoiColor(const std::string& name, size_t index) {
  if (name == "thorax") return 0xff7f0e;
  if (name == "abdomen") return 0x1f77b4;
  static const std::uint32_t tab10[] = {0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f, 0xbcbd22, 0x17becf};
  return tab10[index % 8];
}

Json roisToJson(const std::vector<Roi>& rois) {
  Json arr = Json::array();
  for (auto& r : rois) {
    Json o = Json::object();
    o.set("name", r.name);
    char col[16];
    std::snprintf(col, sizeof col, "#%06x", r.color_rgb & 0xffffff);
    if (r.is_rect && r.polygon.size() == 4) {
      o.set("type", "rect");
      o.set("x", r.polygon[0].x());
      o.set("y", r.polygon[0].y());
      o.set("w", r.polygon[2].x() - r.polygon[0].x());
      o.set("h", r.polygon[2].y() - r.polygon[0].y());
    } else {
      o.set("type", "polygon");
      Json pts = Json::array();
      for (auto& p : r.polygon) {
        Json xy = Json::array();
        xy.push(p.x());
        xy.push(p.y());
        pts.push(xy);
      }
      o.set("points", pts);
    }
    o.set("color", col);
    arr.push(o);
  }
  Json j = Json::object();
  j.set("rois", arr);
  return j;
}

std::vector<Roi> roisFromJson(const Json& j) {
  const Json* arr = j.isArray() ? &j : j.find("rois");
  if (!arr || !arr->isArray()) throw JsonError("ROI file needs an array 'rois'");
  std::vector<Roi> out;
  for (auto& o : arr->items()) {
    if (!o.isObject()) throw JsonError("each ROI must be an object");
    Roi r;
    r.name = o.stringOr("name", "");
    if (r.name.empty()) throw JsonError("ROI without a name");
    for (auto& prev : out)
      if (prev.name == r.name) throw JsonError("duplicate ROI name '" + r.name + "'");
    for (char c : r.name)
      if (c == ',' || c == '"' || c == '\n')
        throw JsonError("ROI name '" + r.name + "' has a character not allowed in a CSV header");
    std::string type = o.stringOr("type", "rect");
    if (type == "rect") {
      double w = o.numberOr("w", -1), h = o.numberOr("h", -1);
      if (!(w > 0 && h > 0)) throw JsonError("ROI '" + r.name + "': rect needs positive w and h");
      r = Roi::rect(r.name, o.numberOr("x", 0), o.numberOr("y", 0), w, h);
      r.name = o.stringOr("name", "");
    } else if (type == "polygon") {
      const Json* pts = o.find("points");
      if (!pts || !pts->isArray() || pts->items().size() < 3)
        throw JsonError("ROI '" + r.name + "': polygon needs at least 3 points");
      for (auto& p : pts->items()) {
        if (!p.isArray() || p.items().size() != 2) throw JsonError("ROI '" + r.name + "': point must be [x, y]");
        r.polygon.emplace_back(p.items()[0].number(), p.items()[1].number());
      }
    } else {
      throw JsonError("ROI '" + r.name + "': unknown type '" + type + "'");
    }
    std::string col = o.stringOr("color", "");
    r.color_rgb =
        col.size() == 7 && col[0] == '#' ? std::stoul(col.substr(1), nullptr, 16) : defaultRoiColor(r.name, out.size());
    out.push_back(r);
  }
  return out;
}

std::vector<Roi> loadRoisFile(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw JsonError(path + ": " + err);
  try {
    return roisFromJson(Json::parse(text));
  } catch (const JsonError& e) {
    throw JsonError(path + ": " + e.what());
  }
}

std::vector<Roi> initialRois(const PatientMask& pm, HeadDirection head, double guard_fraction) {
  std::vector<Roi> out;
  if (pm.empty()) return out;
  const double x0 = pm.col_min, x1 = pm.col_max + 1.0, y0 = pm.row_min, y1 = pm.row_max + 1.0;
  Roi a, b;  // a: head side half
  if (head == HeadDirection::Up || head == HeadDirection::Down) {
    const double ym = 0.5 * (y0 + y1), g = guard_fraction * (y1 - y0);
    Roi top = Roi::rect("", x0, y0, x1 - x0, ym - g - y0), bottom = Roi::rect("", x0, ym + g, x1 - x0, y1 - ym - g);
    a = head == HeadDirection::Up ? top : bottom;
    b = head == HeadDirection::Up ? bottom : top;
  } else {
    const double xm = 0.5 * (x0 + x1), g = guard_fraction * (x1 - x0);
    Roi left = Roi::rect("", x0, y0, xm - g - x0, y1 - y0), right = Roi::rect("", xm + g, y0, x1 - xm - g, y1 - y0);
    a = head == HeadDirection::Left ? left : right;
    b = head == HeadDirection::Left ? right : left;
  }
  a.name = "thorax";
  b.name = "abdomen";
  a.color_rgb = defaultRoiColor(a.name, 0);
  b.color_rgb = defaultRoiColor(b.name, 1);
  out.push_back(a);
  out.push_back(b);
  return out;
}

}  // namespace tofgate
