// The only translation unit that includes OpenNI 2 / PCL io headers (compiled once, into
// tofgate_openni2).
#include "tofgate/devices/openni2_camera.h"

#include <pcl/io/openni2_grabber.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <vector>

#include "tofgate/devices/depth_image.h"

namespace tofgate {

namespace {
using Grabber = pcl::io::OpenNI2Grabber;

Grabber::Mode pclMode(OpenNI2Options::Mode m) {
  switch (m) {
    case OpenNI2Options::Mode::VGA_30Hz: return Grabber::OpenNI_VGA_30Hz;
    case OpenNI2Options::Mode::QVGA_60Hz: return Grabber::OpenNI_QVGA_60Hz;
    case OpenNI2Options::Mode::QVGA_30Hz: break;
  }
  return Grabber::OpenNI_QVGA_30Hz;
}
}  // namespace

std::string openni2Uri(std::uint16_t vid, std::uint16_t pid, int bus, int address) {
  char b[64];
  std::snprintf(b, sizeof b, "%04x/%04x@%d/%d", vid, pid, bus, address);
  return b;
}

struct OpenNI2Camera::Impl {
  OpenNI2Options opt;
  int w = 320, h = 240;
  double fps = 30;
  std::string device_name = "OpenNI2 camera";
  std::unique_ptr<Grabber> grabber;
  // The grabber's thread writes the newest pair here; doGrab takes it.
  std::mutex mu;
  std::condition_variable cv;
  std::vector<std::uint16_t> depth, ir;
  bool fresh = false;
  std::uint64_t device_us = 0, first_us = 0;
  bool have_first = false;
  double t_base = 0, last_t = -1;  ///< time stays monotonic across reconnects (device clocks restart)
  CameraIntrinsics k;
  std::int64_t index = 0;

  void onFrame(const pcl::io::DepthImage::Ptr& d, const pcl::io::IRImage::Ptr& irimg) {
    std::lock_guard<std::mutex> lk(mu);
    depth.resize(static_cast<size_t>(w) * h);
    d->fillDepthImageRaw(static_cast<unsigned>(w), static_cast<unsigned>(h), depth.data());
    if (irimg) {
      ir.resize(depth.size());
      irimg->fillRaw(static_cast<unsigned>(w), static_cast<unsigned>(h), ir.data());
    }
    device_us = d->getTimestamp();
    fresh = true;
    cv.notify_one();
  }

  bool open(std::string* error) {
    close();
    {
      std::lock_guard<std::mutex> lk(mu);
      fresh = false;
      have_first = false;
    }
    try {
      grabber = std::make_unique<Grabber>(opt.device, pclMode(opt.mode), pclMode(opt.mode));
      auto dev = grabber->getDevice();
      device_name = dev ? dev->getName() + " (" + dev->getUri() + ")" : "OpenNI2 camera";
      // Depth intrinsics at the streamed resolution: the device's focal length, centre of the
      // image (PCL's own back-projection uses the same defaults).
      double fx = NAN, fy = NAN, cx = NAN, cy = NAN;
      grabber->getDepthCameraIntrinsics(fx, fy, cx, cy);
      const double f_dev = dev ? dev->getDepthFocalLength() : NAN;
      k.fx = std::isfinite(fx) ? fx : f_dev;
      k.fy = std::isfinite(fy) ? fy : f_dev;
      k.cx = std::isfinite(cx) ? cx : (w - 1) / 2.0;
      k.cy = std::isfinite(cy) ? cy : (h - 1) / 2.0;
      if (opt.infrared) {
        std::function<Grabber::sig_cb_openni_ir_depth_image> cb =
            [this](const pcl::io::IRImage::Ptr& i, const pcl::io::DepthImage::Ptr& d, float) { onFrame(d, i); };
        grabber->registerCallback(cb);
      } else {
        std::function<Grabber::sig_cb_openni_depth_image> cb = [this](const pcl::io::DepthImage::Ptr& d) {
          onFrame(d, nullptr);
        };
        grabber->registerCallback(cb);
      }
      grabber->start();
    } catch (const std::exception& e) {
      grabber.reset();
      // pcl::io::IOException's text is "function in file @ line : message": the operator
      // needs the message.
      std::string msg = e.what();
      const size_t colon = msg.rfind(" : ");
      if (colon != std::string::npos) msg = msg.substr(colon + 3);
      if (error)
        *error =
            "OpenNI2: cannot open " + (opt.device.empty() ? std::string("the first device") : opt.device) + ": " + msg;
      return false;
    }
    return true;
  }

  void close() {
    if (!grabber) return;
    try {
      grabber->stop();
    } catch (const std::exception&) {
      // A camera pulled out mid-stream may fail to stop cleanly; it is gone either way.
    }
    grabber.reset();
  }
};

OpenNI2Camera::OpenNI2Camera(OpenNI2Options options) : impl_(std::make_unique<Impl>()) {
  impl_->opt = std::move(options);
  switch (impl_->opt.mode) {
    case OpenNI2Options::Mode::VGA_30Hz:
      impl_->w = 640;
      impl_->h = 480;
      impl_->fps = 30;
      break;
    case OpenNI2Options::Mode::QVGA_60Hz:
      impl_->w = 320;
      impl_->h = 240;
      impl_->fps = 60;
      break;
    case OpenNI2Options::Mode::QVGA_30Hz:
      impl_->w = 320;
      impl_->h = 240;
      impl_->fps = 30;
      break;
  }
}

OpenNI2Camera::~OpenNI2Camera() {
  stop();
  impl_->close();
}

std::string OpenNI2Camera::name() const { return impl_->device_name; }
int OpenNI2Camera::width() const { return impl_->w; }
int OpenNI2Camera::height() const { return impl_->h; }
double OpenNI2Camera::nominalFps() const { return impl_->fps; }

bool OpenNI2Camera::doOpen(std::string* error) { return impl_->open(error); }

void OpenNI2Camera::doClose() { impl_->close(); }

DepthSource::GrabResult OpenNI2Camera::doGrab(Frame& out, std::string* error) {
  Impl& m = *impl_;
  if (!m.grabber && !m.open(error)) return GrabResult::Lost;  // reconnecting: the base retries
  std::unique_lock<std::mutex> lk(m.mu);
  if (!m.cv.wait_for(lk, std::chrono::duration<double>(m.opt.lost_after_s), [&] { return m.fresh; })) {
    lk.unlock();
    m.close();  // reopened on the next call
    if (error)
      *error = m.device_name + ": no frame for " + std::to_string(m.opt.lost_after_s).substr(0, 3) + " s (unplugged?)";
    return GrabResult::Lost;
  }
  m.fresh = false;
  if (!m.have_first) {
    m.first_us = m.device_us;
    m.have_first = true;
    m.t_base = m.last_t >= 0 ? m.last_t + 1.0 / m.fps : 0.0;
  }
  DepthImageView v;
  v.depth = m.depth.data();
  v.intensity = m.ir.empty() ? nullptr : m.ir.data();
  v.width = m.w;
  v.height = m.h;
  v.intensity_kind = AmplitudeKind::Luminance;
  const double t_s =
      m.t_base + (m.device_us >= m.first_us ? 1e-6 * static_cast<double>(m.device_us - m.first_us) : 0.0);
  if (!depthImageToFrame(v, m.k, m.index, t_s, &out, error)) return GrabResult::Lost;
  m.last_t = t_s;
  ++m.index;
  return GrabResult::Frame;
}

}  // namespace tofgate
