#pragma once
// Result output interface: every engine result (each frame, and the frameless ones while frames
// are missing) goes to each attached ResultOutput on the engine thread, after the gate outputs
// - for consumers of more than the gate decision (the OpenIGTLink stream of the monitored
// patient: devices/igtl_monitor_stream.h). publish() must be short and never wait on a peer.
#include <string>

#include "tofgate/engine/pipeline.h"

namespace tofgate {

class ResultOutput {
 public:
  virtual ~ResultOutput() = default;
  virtual std::string name() const = 0;
  virtual void publish(const ResultPtr& r) = 0;
};

}  // namespace tofgate
