#pragma once
// USB discovery and hot-plug of the depth cameras tofgate knows (libusb 1.0). Discovery only
// identifies a camera and the backend that would drive it; opening it is the backend's job
// (OpenNI2 through PCL's grabber, behind TOFGATE_WITH_OPENNI2). No USB access (a container
// without /dev/bus/usb, no permission - see packaging/ for the udev rule) is reported as an
// error string, never a crash.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace tofgate {

struct KnownCamera {
  std::uint16_t vid, pid;
  const char* name;
  const char* backend;  ///< "openni2", "realsense", "freenect2", ...
};

/// The table of cameras tofgate recognises (by USB vendor / product id).
const std::vector<KnownCamera>& knownCameras();
const KnownCamera* matchCamera(std::uint16_t vid, std::uint16_t pid);

struct UsbCameraInfo {
  std::uint16_t vid = 0, pid = 0;
  int bus = 0, address = 0;
  std::string name, backend;
};

/// Lists the connected known cameras. Returns false with *error when USB cannot be accessed.
bool listUsbCameras(std::vector<UsbCameraInfo>* out, std::string* error);

/// Calls fn(info, arrived) on a thread of its own when a known camera is plugged in or
/// removed, while the watcher lives. start() returns false with *error when libusb has no
/// hot-plug support here or cannot be initialised.
class UsbHotplugWatcher {
 public:
  UsbHotplugWatcher();
  ~UsbHotplugWatcher();
  UsbHotplugWatcher(const UsbHotplugWatcher&) = delete;
  UsbHotplugWatcher& operator=(const UsbHotplugWatcher&) = delete;
  bool start(std::function<void(const UsbCameraInfo&, bool arrived)> fn, std::string* error);
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tofgate
