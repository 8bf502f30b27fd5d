#pragma once
// An exhale/inhale surface pair with a known deformation (ground truth) for the registration
// (issue 5; harder and drawn per seed since issue 12). One implementation: `tofgate-cli
// simulate-pair`, the tests and the registration bench call it.
//
// The exhale surface is a frame of the simulated patient camera (camera frame, metres; patient
// points only). The inhale deformation, in the body frame (lateral xb from the body axis, yb
// along it towards the head, Z anterior), drawn per seed and multiplied by `scale`:
//  - an anterior abdominal bulge of bulge_mm (Gaussian: 0.11 m laterally, 0.13 m along the
//    body around the abdomen's centre, 0.17 m caudal of the boundary);
//  - superior-inferior sliding of the skin towards the head, si_mm over the abdomen, falling
//    smoothly to zero across the thorax/abdomen boundary (tanh, 50 mm) and varying by +-25 %
//    along the abdomen - where the torso runs past both image ends only markers show it;
//  - lateral expansion by lateral_percent of the distance from the midline, with the bulge's
//    profile along the body.
// The target is the deformed surface seen by the same camera (nearest point per pixel), with
// fresh noise along the ray (sigma = noise_mm at 1 m, growing as r^2), the scene's range error
// and dropouts, and its flanks cut back: target points further out than flank_keep (85-95 %,
// per side and seed) of the half-width are gone. Nine markers (3 x 3 over the abdomen, 80 mm
// apart, 0.3 mm tracking noise) on the exhale skin and where the truth carries them.
// plain = true: the plain scene and the fixed deformation of issue 5 (15 mm bulge, 4 mm SI,
// 2.5 mm lateral; no flank loss), scale 2 being its "far" pair.
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/registration/nicp.h"

namespace tofgate {

struct PairConfig {
  std::uint64_t seed = 1;
  double noise_mm = 3.0;
  double scale = 1.0;  ///< multiplies the deformation
  bool plain = false;  ///< issue 5's scene and deformation
};

struct PairDeformation {
  double bulge_mm = 0, si_mm = 0, lateral_percent = 0;  ///< at scale 1 x scale
  double flank_keep_left = 1, flank_keep_right = 1;     ///< fraction of the half-width kept
};

struct SimulatedPair {
  Frame source, target, source_truth;  ///< source_truth: each source point where it moves
  std::vector<Marker> markers_source, markers_target;
  PairDeformation deformation;
  double max_displacement_mm = 0;
  size_t source_points = 0;
};

SimulatedPair simulatePair(const PairConfig& cfg);

}  // namespace tofgate
