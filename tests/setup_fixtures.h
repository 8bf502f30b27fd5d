#pragma once
// The setup and monitoring tests' shared fixtures: the real structure set and plan, the BODY as
// the reference, and the simulator's own body surface (test_setup.cpp, test_monitor.cpp).
#include <string>

#include "tofgate/planning/dicom_rt.h"

namespace tofgate::test {

inline const std::string kDicom = std::string(TOFGATE_TEST_DATA) + "/dicom";
inline const std::string kRtss = kDicom + "/rtss.dcm";
inline const std::string kPlan = kDicom + "/rtplan.dcm";

inline const planning::Plan& realPlan() {
  static const planning::Plan p = planning::readPlan(kPlan);
  return p;
}

/// The real BODY in the room (built once per test binary: ~2 s).
inline const planning::Reference& realBody() {
  static const planning::Reference r = planning::loadReference(kRtss, &realPlan());
  return r;
}

/// The simulator's own body surface: the same contours on a finer, shifted grid (0.8 mm, +0.37
/// mm), so that the scene is not the reference's triangles.
inline const setup::TriangleMesh& sceneBody() {
  static const setup::TriangleMesh m = [] {
    planning::ContourMeshOptions o;
    o.spacing_mm = 0.8;
    o.origin_shift_mm = 0.37;
    return planning::loadReference(kRtss, &realPlan(), o).mesh;
  }();
  return m;
}

/// A coarser scene body (1.25 mm grid, +0.37 mm) for the monitoring tests, whose moving patient
/// is rasterised again at every frame: half the triangles of sceneBody(), still not the
/// reference's grid.
inline const setup::TriangleMesh& movingSceneBody() {
  static const setup::TriangleMesh m = [] {
    planning::ContourMeshOptions o;
    o.spacing_mm = 1.25;
    o.origin_shift_mm = 0.37;
    return planning::loadReference(kRtss, &realPlan(), o).mesh;
  }();
  return m;
}

}  // namespace tofgate::test
