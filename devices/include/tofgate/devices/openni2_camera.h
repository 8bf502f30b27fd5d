#pragma once
// OpenNI2Camera: depth cameras driven by OpenNI 2 - PrimeSense Carmine / ASUS Xtion, Orbbec
// Astra - through PCL's grabber (pcl::io::OpenNI2Grabber). Built into the separate target
// tofgate_openni2 when TOFGATE_WITH_OPENNI2 is on (the default where PCL's io module was built
// with OpenNI 2, as on Debian 12); this header carries no SDK types.
//
// Frames: the depth image with the IR image as the amplitude channel, at the chosen mode
// (QVGA at 30 fps by default: 320x240, the signal path's 176x144 class of cost), back-projected
// with the device's depth intrinsics (depthImageToFrame: metres, camera frame of DESIGN.md).
// The IR image is display-only (AmplitudeKind::Luminance): a structured-light camera's
// brightness is not a depth-noise weight. Pixels without a measurement (0) are NaN.
// Unplugged mid-stream: no frame for 1 s -> Lost (the engine holds the beam), then the device
// is reopened every 200 ms until it is back (status reconnects counts it).
#include <cstdint>
#include <memory>
#include <string>

#include "tofgate/depth_source.h"

namespace tofgate {

struct OpenNI2Options {
  /// "" = the first device; "#N" = the N-th (1-based, PCL's convention); else an OpenNI URI
  /// such as "1d27/0601@1/4" (openni2Uri()).
  std::string device;
  enum class Mode { QVGA_30Hz, VGA_30Hz, QVGA_60Hz } mode = Mode::QVGA_30Hz;
  bool infrared = true;       ///< stream IR with depth (amplitude channel); false: depth only
  double lost_after_s = 1.0;  ///< no frame for this long = Lost
};

class OpenNI2Camera : public DepthSource {
 public:
  explicit OpenNI2Camera(OpenNI2Options options = {});
  ~OpenNI2Camera() override;
  std::string name() const override;
  int width() const override;
  int height() const override;
  double nominalFps() const override;

 protected:
  bool doOpen(std::string* error) override;
  GrabResult doGrab(Frame& out, std::string* error) override;
  void doClose() override;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The OpenNI 2 URI of the USB camera at bus/address, as its Linux PS1080 driver names it:
/// "vid/pid@bus/address" in lower-case hex / decimal.
std::string openni2Uri(std::uint16_t vid, std::uint16_t pid, int bus, int address);

}  // namespace tofgate
