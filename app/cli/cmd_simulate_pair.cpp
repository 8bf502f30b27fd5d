// simulate-pair: an exhale/inhale surface pair with known deformation (ground truth), drawn
// per seed (devices/simulated_pair.h).
#include <cmath>
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/simulated_pair.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/pcd_io.h"
#include "tofgate/registration/nicp.h"

namespace tofgate::cli {

namespace {

int runSimulatePair(const Command& a) {
  const std::string out = a.positional()[0];
  PairConfig pc;
  pc.seed = static_cast<std::uint64_t>(a.getInt("seed"));
  pc.noise_mm = a.getDouble("noise-mm");
  if (pc.noise_mm < 0 || pc.noise_mm > 50) throw UsageError("--noise-mm must be 0..50");
  pc.plain = a.has("plain");
  pc.scale = a.has("far") ? (pc.plain ? 2.0 : 1.6) : a.getDouble("scale");
  if (!(pc.scale > 0) || pc.scale > 3) throw UsageError("--scale must be within 0..3");
  const SimulatedPair sp = simulatePair(pc);
  std::string err;
  if (!makeDirectories(out, &err)) throw std::runtime_error(out + ": " + err);
  writePcd(out + "/source.pcd", sp.source, PcdEncoding::Binary);
  writePcd(out + "/target.pcd", sp.target, PcdEncoding::Binary);
  writePcd(out + "/source_truth.pcd", sp.source_truth, PcdEncoding::Binary);
  writeTextOrThrow(out + "/markers_source.csv", markersCsv(sp.markers_source));
  writeTextOrThrow(out + "/markers_target.csv", markersCsv(sp.markers_target));
  Json j = Json::object();
  j.set("command", "simulate-pair");
  j.set("out", out);
  j.set("width", sp.source.width);
  j.set("height", sp.source.height);
  j.set("source_points", static_cast<unsigned long>(sp.source_points));
  j.set("target_points", static_cast<unsigned long>(sp.target.validCount()));
  j.set("max_displacement_mm", sp.max_displacement_mm);
  j.set("bulge_mm", sp.deformation.bulge_mm);
  j.set("si_sliding_mm", sp.deformation.si_mm);
  j.set("lateral_expansion_percent", sp.deformation.lateral_percent);
  j.set("noise_mm", pc.noise_mm);
  j.set("scale", pc.scale);
  j.set("scene", pc.plain ? "plain" : "varied");
  j.set("far", a.has("far"));
  j.set("markers", static_cast<unsigned long>(sp.markers_source.size()));
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addSimulatePair(Commands& cli) {
  cli.add("simulate-pair",
          "An exhale/inhale surface pair with ground truth: source.pcd, target.pcd, source_truth.pcd, "
          "markers_source.csv, markers_target.csv; scene and deformation drawn per seed",
          runSimulatePair)
      .positional("OUT", "the directory to write")
      .option("--seed", "N", "random seed of the scene and the deformation", "1")
      .option("--noise-mm", "SIGMA", "depth noise, mm (0..50)", "3")
      .option("--scale", "S", "deformation factor (0..3]", "1")
      .flag("--far", "the harder pair: deformation x1.6 (x2 with --plain)")
      .flag("--plain", "issue 5's fixed scene instead of one drawn per seed")
      .exclusive({"--far", "--scale"});
}

}  // namespace tofgate::cli
