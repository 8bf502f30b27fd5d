// Depth image -> organized frame (devices/depth_image.h): the back-projection every depth-image
// camera backend (OpenNI2) uses, checked against the pinhole model by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tofgate/devices/depth_image.h"

using namespace tofgate;

namespace {
CameraIntrinsics qvga() { return CameraIntrinsics{285.0, 287.0, 159.5, 119.5}; }
}  // namespace

TEST(DepthImage, BackProjectsWithThePinholeModel) {
  const int W = 320, H = 240;
  std::vector<std::uint16_t> depth(W * H), ir(W * H);
  for (int v = 0; v < H; ++v)
    for (int u = 0; u < W; ++u) {
      depth[v * W + u] = static_cast<std::uint16_t>(900 + u + 2 * v);  // mm
      ir[v * W + u] = static_cast<std::uint16_t>(u * 3 + v);
    }
  depth[5] = 0;               // no measurement
  depth[W * 10 + 7] = 60000;  // beyond the range (60 m)
  depth[W * 20 + 9] = 100;    // nearer than 0.2 m
  DepthImageView img{depth.data(), ir.data(), W, H};
  Frame f;
  std::string err;
  ASSERT_TRUE(depthImageToFrame(img, qvga(), 17, 0.5, &f, &err)) << err;
  ASSERT_EQ(f.width, W);
  ASSERT_EQ(f.height, H);
  EXPECT_EQ(f.index, 17);
  EXPECT_DOUBLE_EQ(f.timestamp_s, 0.5);
  EXPECT_DOUBLE_EQ(f.intrinsics.fx, 285.0);
  EXPECT_EQ(f.amplitude_kind, AmplitudeKind::Luminance);  // IR of structured light: display only
  for (int v = 0; v < H; v += 7)
    for (int u = 0; u < W; u += 5) {
      const size_t i = static_cast<size_t>(v) * W + u;
      if (i == 5) continue;
      const double z = depth[i] * 1e-3;
      const Point3f& p = f.points[i];
      ASSERT_TRUE(p.valid()) << u << "," << v;
      EXPECT_NEAR(p.z, z, 1e-6);
      EXPECT_NEAR(p.x, (u - 159.5) * z / 285.0, 1e-6);
      EXPECT_NEAR(p.y, (v - 119.5) * z / 287.0, 1e-6);
      EXPECT_EQ(f.amplitude[i], static_cast<float>(ir[i]));
    }
  EXPECT_FALSE(f.points[5].valid());
  EXPECT_FALSE(f.points[W * 10 + 7].valid());
  EXPECT_FALSE(f.points[W * 20 + 9].valid());
  EXPECT_TRUE(std::isnan(f.points[5].x) && std::isnan(f.points[5].y) && std::isnan(f.points[5].z));
  // The centre pixel of a flat wall at 1 m sits on the optical axis.
  std::vector<std::uint16_t> wall(W * H, 1000);
  Frame g;
  ASSERT_TRUE(depthImageToFrame(DepthImageView{wall.data(), nullptr, W, H}, CameraIntrinsics{285, 285, 160, 120}, 0, 0,
                                &g, &err));
  EXPECT_NEAR(g.at(160, 120).x, 0.0f, 1e-7);
  EXPECT_NEAR(g.at(160, 120).y, 0.0f, 1e-7);
  EXPECT_EQ(g.amplitude_kind, AmplitudeKind::None);
  EXPECT_EQ(g.amplitude[0], 1.0f);
}

TEST(DepthImage, ToFAmplitudeAndUnitsAreAsDeclared) {
  const int W = 4, H = 3;
  std::vector<std::uint16_t> depth(W * H, 4000), amp(W * H, 250);
  DepthImageView img{depth.data(), amp.data(), W, H};
  img.depth_unit_m = 0.25e-3;  // a camera counting quarter millimetres
  img.intensity_kind = AmplitudeKind::Tof;
  Frame f;
  std::string err;
  ASSERT_TRUE(depthImageToFrame(img, CameraIntrinsics{3, 3, 1.5, 1}, 0, 0, &f, &err)) << err;
  EXPECT_NEAR(f.at(1, 1).z, 1.0f, 1e-7);
  EXPECT_EQ(f.amplitude_kind, AmplitudeKind::Tof);
}

TEST(DepthImage, InconsistentInputIsAnErrorAndLeavesTheFrame) {
  std::vector<std::uint16_t> depth(12, 1000);
  Frame f(2, 2);
  f.index = 99;
  std::string err;
  EXPECT_FALSE(depthImageToFrame(DepthImageView{depth.data(), nullptr, 4, 3}, CameraIntrinsics{}, 0, 0, &f, &err));
  EXPECT_NE(err.find("intrinsics"), std::string::npos);
  EXPECT_FALSE(depthImageToFrame(DepthImageView{nullptr, nullptr, 4, 3}, CameraIntrinsics{3, 3, 1, 1}, 0, 0, &f, &err));
  EXPECT_NE(err.find("empty"), std::string::npos);
  DepthImageView bad{depth.data(), nullptr, 4, 3};
  bad.depth_unit_m = NAN;
  EXPECT_FALSE(depthImageToFrame(bad, CameraIntrinsics{3, 3, 1, 1}, 0, 0, &f, &err));
  EXPECT_NE(err.find("unit"), std::string::npos);
  EXPECT_EQ(f.width, 2);  // untouched
  EXPECT_EQ(f.index, 99);
}
