// align-points: the rigid transform between two point sets paired by id (Horn's method,
// core/registration/horn.h), e.g. the stereo rig into the ToF camera frame.
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/json.h"
#include "tofgate/registration/horn.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/stereo/rigid_json.h"

namespace tofgate::cli {

namespace {

int runAlignPoints(const Command& a) {
  const auto from = readMarkersCsv(a.positional()[0]), to = readMarkersCsv(a.positional()[1]);
  const MarkerPairs pairs = pairMarkersById(from, to);
  std::vector<Eigen::Vector3d> src, dst;
  for (size_t i = 0; i < pairs.size(); ++i) {
    src.push_back(pairs.source[i].p);
    dst.push_back(pairs.target[i].p);
  }
  if (src.size() < 3)
    throw std::runtime_error("only " + std::to_string(src.size()) + " ids are in both " + a.positional()[0] + " and " +
                             a.positional()[1] + " (need >= 3)");
  double fre = NAN;
  const RigidTransform T = hornRigid(src, dst, &fre);
  Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
  iso.linear() = T.R;
  iso.translation() = T.t;
  const std::string key = a.get("name");
  stereo::writeRigidJson(a.get("out"), key, iso,
                         "align-points: Horn from " + std::to_string(src.size()) + " shared ids");
  Json j = Json::object();
  j.set("command", "align-points");
  j.set("out", a.get("out"));
  j.set("pairs", static_cast<long long>(src.size()));
  j.set("fre_mm", fre * 1e3);
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addAlignPoints(Commands& cli) {
  cli.add("align-points", "The rigid transform taking FROM onto TO, points paired by id (Horn); FRE in the summary",
          runAlignPoints)
      .positional("FROM.csv", "markers CSV (id,x,y,z), metres")
      .positional("TO.csv", "markers CSV (id,x,y,z), metres")
      .required("--out", "TRANSFORM.json", "the transform (4x4, metres)")
      .option("--name", "KEY", "the transform's name in the file", "camera_from_stereo");
}

}  // namespace tofgate::cli
