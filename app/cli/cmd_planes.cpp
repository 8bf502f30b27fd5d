// planes: the planes of one cloud, the table marked (core/surface/plane_detection.h).
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/numbers.h"
#include "tofgate/pcd_io.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/surface/table.h"

namespace tofgate::cli {

namespace {
Json vec3(const Eigen::Vector3d& v) {
  Json a = Json::array();
  a.push(v.x());
  a.push(v.y());
  a.push(v.z());
  return a;
}

int runPlanes(const Command& a) {
  Frame f = readPcd(a.positional()[0]);
  PlaneDetectionParams p;
  p.bin_deg = a.getDouble("bin-deg");
  p.min_points = static_cast<int>(a.getInt("min-points"));
  PlaneDetector det(p);
  auto planes = det.detect(f);
  const int ti = chooseTable(planes, f.validCount());
  Json arr = Json::array();
  for (size_t i = 0; i < planes.size(); ++i) {
    const auto& dp = planes[i];
    std::fprintf(stderr, "plane %zu%s: n=(%.4f %.4f %.4f) distance=%.4f m inliers=%zu rms=%.2f mm\n", i,
                 dp.is_table ? " [table]" : "", dp.plane.normal.x(), dp.plane.normal.y(), dp.plane.normal.z(),
                 dp.plane.distance_m, dp.inliers, dp.rms_mm);
    Json o = Json::object();
    o.set("normal", vec3(dp.plane.normal));
    o.set("offset_m", dp.plane.distance_m);
    o.set("inliers", static_cast<unsigned long>(dp.inliers));
    o.set("rms_mm", dp.rms_mm);
    o.set("centroid_m", vec3(dp.centroid));
    Json bb = Json::array();
    for (auto& c : dp.bbox_corners) bb.push(vec3(c));
    o.set("bbox_corners_m", bb);
    Json sz = Json::array();
    sz.push(dp.bbox_size_m[0]);
    sz.push(dp.bbox_size_m[1]);
    o.set("bbox_size_m", sz);
    o.set("table", dp.is_table);
    arr.push(o);
  }
  Json j = Json::object();
  j.set("command", "planes");
  j.set("cloud", a.positional()[0]);
  j.set("width", f.width);
  j.set("height", f.height);
  j.set("valid_points", static_cast<unsigned long>(f.validCount()));
  j.set("table_index", ti);
  j.set("frame", "camera (x right, y down, z forward), metres; normal . p + offset_m = 0, normal towards the camera");
  j.set("planes", arr);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addPlanes(Commands& cli) {
  const PlaneDetectionParams d;
  cli.add("planes", "The planes of one cloud (normal histogram, plane fits), the table marked", runPlanes)
      .positional("CLOUD.pcd", "an organized cloud")
      .option("--bin-deg", "DEG", "normal histogram bin, degrees", formatGeneral(d.bin_deg, 6))
      .option("--min-points", "N", "the smallest plane, points", std::to_string(d.min_points));
}

}  // namespace tofgate::cli
