#pragma once
// SourceFactory for the workstation: the simulated patient camera (real-time, markers) and
// the recording player (looping, seekable).
#include "tofgate/ui/main_window.h"

namespace tofgate::app {
tofgate::ui::SourceFactory makeSourceFactory();
}  // namespace tofgate::app
