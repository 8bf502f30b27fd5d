#pragma once
// A stereo rig of the size of the real chessboard pairs (1024x768, 340 mm baseline, 16 deg
// convergence, distortion of a real lens): the stereo geometry and the locale tests.
#include <Eigen/Geometry>

#include "tofgate/stereo/camera_model.h"

namespace tofgate::test {

inline stereo::StereoRig stereoRig() {
  stereo::StereoRig rig;
  for (auto* c : {&rig.left, &rig.right}) {
    c->width = 1024;
    c->height = 768;
    c->fx = 2200;
    c->fy = 2201;
    c->cx = 515;
    c->cy = 380;
    c->dist = {-0.09, 0.03, 0.0005, -0.0003, 0.001, 0, 0, 0};
  }
  rig.right.fx = 2190;
  rig.R = Eigen::AngleAxisd(-0.28, Eigen::Vector3d::UnitY()).toRotationMatrix() *
          Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitX()).toRotationMatrix();
  rig.T = Eigen::Vector3d(-340, 4, 48);  // mm
  return rig;
}

}  // namespace tofgate::test
