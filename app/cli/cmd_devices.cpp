// devices: the known depth cameras on USB (devices/usb_discovery.h). No USB access is a state
// reported in the JSON (usb_error), not a failure: exit 0.
#include <cstdio>

#include "command.h"
#include "commands.h"
#include "tofgate/devices/usb_discovery.h"
#ifdef TOFGATE_HAVE_OPENNI2
#include "tofgate/devices/openni2_camera.h"
#endif
#include "tofgate/json.h"

namespace tofgate::cli {

namespace {
/// The camera backends built into this binary.
bool backendBuilt(const std::string& backend) {
#ifdef TOFGATE_HAVE_OPENNI2
  return backend == "openni2";
#else
  (void)backend;
  return false;
#endif
}

Json cameraJson(std::uint16_t vid, std::uint16_t pid, const std::string& name, const std::string& backend) {
  char id[16];
  std::snprintf(id, sizeof id, "%04x:%04x", vid, pid);
  Json o = Json::object();
  o.set("usb_id", id);
  o.set("name", name);
  o.set("backend", backend);
  o.set("backend_built", backendBuilt(backend));
  return o;
}

int runDevices(const Command& a) {
  Json j = Json::object();
  j.set("command", "devices");
  std::vector<UsbCameraInfo> cams;
  std::string err;
  const bool ok = listUsbCameras(&cams, &err);
  j.set("usb_accessible", ok);
  j.set("usb_error", ok ? Json() : Json(err));
  Json list = Json::array();
  for (auto& c : cams) {
    Json o = cameraJson(c.vid, c.pid, c.name, c.backend);
    o.set("bus", c.bus);
    o.set("address", c.address);
#ifdef TOFGATE_HAVE_OPENNI2
    if (c.backend == "openni2") o.set("open_as", openni2Uri(c.vid, c.pid, c.bus, c.address));
#endif
    std::fprintf(stderr, "devices: %s %s (bus %d, address %d) - backend %s\n", o.at("usb_id").string().c_str(),
                 c.name.c_str(), c.bus, c.address, c.backend.c_str());
    list.push(o);
  }
  j.set("cameras", list);
  Json built = Json::array();
  if (backendBuilt("openni2")) built.push(Json("openni2"));
  j.set("backends_built", built);
  if (a.has("known")) {
    Json k = Json::array();
    for (auto& c : knownCameras()) k.push(cameraJson(c.vid, c.pid, c.name, c.backend));
    j.set("known", k);
  }
  if (!ok) std::fprintf(stderr, "devices: %s\n", err.c_str());
  std::printf("%s\n", j.dump().c_str());
  return 0;
}

}  // namespace

void addDevices(Commands& cli) {
  cli.add("devices", "The known depth cameras on USB (libusb); no USB access is reported, not a failure", runDevices)
      .flag("--known", "also list every camera tofgate knows");
}

}  // namespace tofgate::cli
