#include "tofgate/devices/usb_discovery.h"

#include <libusb.h>

#include <atomic>
#include <thread>

namespace tofgate {

const std::vector<KnownCamera>& knownCameras() {
  static const std::vector<KnownCamera> k = {
      {0x1d27, 0x0600, "PrimeSense Carmine / ASUS Xtion", "openni2"},
      {0x1d27, 0x0601, "PrimeSense Carmine 1.09 / ASUS Xtion PRO LIVE", "openni2"},
      {0x045e, 0x02ae, "Microsoft Kinect (v1) camera", "freenect"},
      {0x045e, 0x02c4, "Microsoft Kinect v2", "freenect2"},
      {0x045e, 0x02d8, "Microsoft Kinect v2 (Windows)", "freenect2"},
      {0x2bc5, 0x0401, "Orbbec Astra", "openni2"},
      {0x2bc5, 0x0402, "Orbbec Astra S", "openni2"},
      {0x8086, 0x0ad3, "Intel RealSense D415", "realsense"},
      {0x8086, 0x0b07, "Intel RealSense D435", "realsense"},
  };
  return k;
}

const KnownCamera* matchCamera(std::uint16_t vid, std::uint16_t pid) {
  for (auto& c : knownCameras())
    if (c.vid == vid && c.pid == pid) return &c;
  return nullptr;
}

namespace {
UsbCameraInfo infoOf(libusb_device* d, const libusb_device_descriptor& desc, const KnownCamera& k) {
  UsbCameraInfo i;
  i.vid = desc.idVendor;
  i.pid = desc.idProduct;
  i.bus = libusb_get_bus_number(d);
  i.address = libusb_get_device_address(d);
  i.name = k.name;
  i.backend = k.backend;
  return i;
}
}  // namespace

bool listUsbCameras(std::vector<UsbCameraInfo>* out, std::string* error) {
  out->clear();
  libusb_context* ctx = nullptr;
  int rc = libusb_init(&ctx);
  if (rc != 0) {
    if (error) *error = std::string("USB not accessible: ") + libusb_strerror(static_cast<libusb_error>(rc));
    return false;
  }
  libusb_device** list = nullptr;
  const ssize_t n = libusb_get_device_list(ctx, &list);
  if (n < 0) {
    if (error) *error = std::string("USB device list: ") + libusb_strerror(static_cast<libusb_error>(n));
    libusb_exit(ctx);
    return false;
  }
  for (ssize_t k = 0; k < n; ++k) {
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(list[k], &desc) != 0) continue;
    if (const KnownCamera* c = matchCamera(desc.idVendor, desc.idProduct)) out->push_back(infoOf(list[k], desc, *c));
  }
  libusb_free_device_list(list, 1);
  libusb_exit(ctx);
  return true;
}

struct UsbHotplugWatcher::Impl {
  libusb_context* ctx = nullptr;
  libusb_hotplug_callback_handle handle{};
  std::function<void(const UsbCameraInfo&, bool)> fn;
  std::atomic<bool> stop{false};
  std::thread thread;
  static int LIBUSB_CALL callback(libusb_context*, libusb_device* d, libusb_hotplug_event ev, void* user) {
    auto* self = static_cast<Impl*>(user);
    libusb_device_descriptor desc{};
    if (libusb_get_device_descriptor(d, &desc) == 0)
      if (const KnownCamera* c = matchCamera(desc.idVendor, desc.idProduct))
        self->fn(infoOf(d, desc, *c), ev == LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED);
    return 0;  // stay registered
  }
};

UsbHotplugWatcher::UsbHotplugWatcher() : impl_(std::make_unique<Impl>()) {}
UsbHotplugWatcher::~UsbHotplugWatcher() { stop(); }

bool UsbHotplugWatcher::start(std::function<void(const UsbCameraInfo&, bool)> fn, std::string* error) {
  stop();
  impl_->fn = std::move(fn);
  int rc = libusb_init(&impl_->ctx);
  if (rc != 0) {
    if (error) *error = std::string("USB not accessible: ") + libusb_strerror(static_cast<libusb_error>(rc));
    impl_->ctx = nullptr;
    return false;
  }
  if (!libusb_has_capability(LIBUSB_CAP_HAS_HOTPLUG)) {
    if (error) *error = "this libusb has no hot-plug support";
    libusb_exit(impl_->ctx);
    impl_->ctx = nullptr;
    return false;
  }
  rc = libusb_hotplug_register_callback(
      impl_->ctx,
      static_cast<libusb_hotplug_event>(LIBUSB_HOTPLUG_EVENT_DEVICE_ARRIVED | LIBUSB_HOTPLUG_EVENT_DEVICE_LEFT),
      LIBUSB_HOTPLUG_NO_FLAGS, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY, LIBUSB_HOTPLUG_MATCH_ANY,
      &Impl::callback, impl_.get(), &impl_->handle);
  if (rc != LIBUSB_SUCCESS) {
    if (error) *error = std::string("USB hot-plug: ") + libusb_strerror(static_cast<libusb_error>(rc));
    libusb_exit(impl_->ctx);
    impl_->ctx = nullptr;
    return false;
  }
  impl_->stop = false;
  impl_->thread = std::thread([this] {
    while (!impl_->stop) {
      timeval tv{0, 100000};  // wake every 100 ms to notice stop()
      libusb_handle_events_timeout_completed(impl_->ctx, &tv, nullptr);
    }
  });
  return true;
}

void UsbHotplugWatcher::stop() {
  if (!impl_ || !impl_->ctx) return;
  impl_->stop = true;
  if (impl_->thread.joinable()) impl_->thread.join();
  libusb_hotplug_deregister_callback(impl_->ctx, impl_->handle);
  libusb_exit(impl_->ctx);
  impl_->ctx = nullptr;
}

}  // namespace tofgate
