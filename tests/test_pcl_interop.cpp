// Interoperability with PCL (issue 2 §2, issue 3 §5): PCL's reader opens every PCD encoding we
// write (so recordings open in pcl_viewer / CloudCompare); our reader agrees with PCL's on the
// real clouds (size and NaN count); our table agrees within 1 degree with a RANSAC plane
// (pcl::SACSegmentation) of the same real cloud.
#include <pcl/ModelCoefficients.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>
#include <pcl/sample_consensus/method_types.h>
#include <pcl/sample_consensus/model_types.h>
#include <pcl/segmentation/sac_segmentation.h>

#include "test_util.h"
#include "tofgate/devices/simulated_patient_camera.h"
#ifdef TOFGATE_HAVE_OPENNI2
#include "tofgate/devices/openni2_camera.h"
#endif
#include "tofgate/pcd_io.h"
#include "tofgate/surface/plane_detection.h"
#include "tofgate/surface/table.h"

namespace tofgate {
namespace {

TEST(PclInterop, PclReadsWhatWeWrite) {
  SimulatedPatientCamera cam;
  Frame f = cam.render(3);
  const std::string dir = test::freshDir("pcl");
  for (auto enc : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    const std::string path = dir + "/f_" + toString(enc) + ".pcd";
    writePcd(path, f, enc);
    pcl::PointCloud<pcl::PointXYZI> cloud;
    ASSERT_EQ(pcl::io::loadPCDFile(path, cloud), 0) << toString(enc);
    ASSERT_EQ(cloud.width, 176u);
    ASSERT_EQ(cloud.height, 144u);
    EXPECT_FALSE(cloud.is_dense);
    size_t mismatches = 0;
    for (size_t i = 0; i < f.size(); ++i) {
      const auto& q = cloud.points[i];
      const Point3f& p = f.points[i];
      if (p.valid() != std::isfinite(q.z)) {
        ++mismatches;
        continue;
      }
      if (!p.valid()) continue;
      const float tol = enc == PcdEncoding::Ascii ? 1e-6f : 0.f;
      if (std::fabs(q.x - p.x) > tol || std::fabs(q.z - p.z) > tol ||
          std::fabs(q.intensity - f.amplitude[i]) > tol * 1e4f)
        ++mismatches;
    }
    EXPECT_EQ(mismatches, 0u) << toString(enc);
  }
}

TEST(PclInterop, RealCloudsMatchPclsReader) {
  for (const char* name :
       {"table_scene_mug_stereo_textured.pcd", "milk_cartoon_all_small_clorox.pcd", "frame_20121214T142255.814212.pcd",
        "frame_20121214T142256.068683.pcd", "frame_20121214T142256.332395.pcd"}) {
    const std::string path = test::dataDir() + "/pcl/" + name;
    pcl::PointCloud<pcl::PointXYZRGBA> cloud;
    ASSERT_EQ(pcl::io::loadPCDFile(path, cloud), 0);
    Frame f = readPcd(path);
    ASSERT_EQ(f.width, static_cast<int>(cloud.width));
    ASSERT_EQ(f.height, static_cast<int>(cloud.height));
    size_t pcl_nan = 0;
    for (auto& q : cloud.points) pcl_nan += !(std::isfinite(q.x) && std::isfinite(q.y) && std::isfinite(q.z));
    EXPECT_EQ(f.size() - f.validCount(), pcl_nan) << name;
    for (size_t i = 0; i < f.size(); i += 997) {
      if (!f.points[i].valid()) continue;
      EXPECT_EQ(f.points[i].z, cloud.points[i].z);
      const auto& q = cloud.points[i];
      EXPECT_NEAR(f.amplitude[i], 0.299f * q.r + 0.587f * q.g + 0.114f * q.b, 1e-3);
    }
  }
}

TEST(PclInterop, TableAgreesWithRansacOnRealClouds) {
  for (const char* name :
       {"table_scene_mug_stereo_textured.pcd", "milk_cartoon_all_small_clorox.pcd", "frame_20121214T142255.814212.pcd",
        "frame_20121214T142256.068683.pcd", "frame_20121214T142256.332395.pcd"}) {
    const std::string path = test::dataDir() + "/pcl/" + name;
    pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
    ASSERT_EQ(pcl::io::loadPCDFile(path, *cloud), 0);
    pcl::PointCloud<pcl::PointXYZ>::Ptr dense(new pcl::PointCloud<pcl::PointXYZ>);
    for (auto& p : cloud->points)
      if (std::isfinite(p.z)) dense->push_back(p);
    pcl::SACSegmentation<pcl::PointXYZ> seg;
    seg.setOptimizeCoefficients(true);
    seg.setModelType(pcl::SACMODEL_PLANE);
    seg.setMethodType(pcl::SAC_RANSAC);
    seg.setDistanceThreshold(0.01);
    seg.setMaxIterations(2000);
    seg.setInputCloud(dense);
    pcl::ModelCoefficients coeff;
    pcl::PointIndices inliers;
    seg.segment(inliers, coeff);
    ASSERT_EQ(coeff.values.size(), 4u);
    Eigen::Vector3d rn(coeff.values[0], coeff.values[1], coeff.values[2]);
    rn.normalize();

    Frame f = readPcd(path);
    PlaneDetector det;
    auto planes = det.detect(f);
    const int ti = chooseTable(planes, f.validCount());
    ASSERT_GE(ti, 0) << name;
    const double deg = std::acos(std::min(1.0, std::fabs(rn.dot(planes[ti].plane.normal)))) * 180 / M_PI;
    std::printf("[ ransac ] %s: tofgate table vs RANSAC normal %.3f deg, %zu vs %zu inliers\n", name, deg,
                planes[ti].inliers, inliers.indices.size());
    EXPECT_LT(deg, 1.0) << name;
  }
}

#ifdef TOFGATE_HAVE_OPENNI2
// The OpenNI2 backend (PCL's OpenNI2Grabber) without a camera: opening a device that is not
// there is a clear error and a state, never a crash or a hang. (With a camera attached, "#99"
// and bus 250 still name none.)
TEST(OpenNI2Camera, AMissingDeviceIsAClearErrorNotACrash) {
  EXPECT_EQ(openni2Uri(0x1d27, 0x0601, 1, 4), "1d27/0601@1/4");
  for (const std::string dev : {std::string("#99"), openni2Uri(0x1d27, 0x0601, 250, 127)}) {
    OpenNI2Options o;
    o.device = dev;
    OpenNI2Camera cam(o);
    EXPECT_EQ(cam.width(), 320);
    EXPECT_EQ(cam.height(), 240);
    EXPECT_EQ(cam.nominalFps(), 30.0);
    EXPECT_FALSE(cam.open()) << dev;
    const SourceStatus st = cam.status();
    EXPECT_NE(st.state, SourceState::Streaming);
    EXPECT_NE(st.message.find("OpenNI2"), std::string::npos) << st.message;
    std::printf("[ openni2 ] %s: %s\n", dev.c_str(), st.message.c_str());
    EXPECT_EQ(cam.grabNow(), nullptr);
  }
}
#endif

}  // namespace
}  // namespace tofgate
