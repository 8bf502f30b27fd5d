#pragma once
// The options of intrafraction motion monitoring (issue 34), shared by `monitor` and `signals`:
// the planning reference, the room, the start pose and the position tolerances.
#include <memory>
#include <optional>
#include <string>

#include "command.h"
#include "tofgate/gating/tolerance_gate.h"
#include "tofgate/json.h"
#include "tofgate/setup/motion_monitor.h"

namespace tofgate::cli {

/// Declares --reference, --plan, --region, --room, --setup, --site, --tolerance-mm,
/// --tolerance-deg, --dwell-s, --dibh and --no-tolerances on the command.
void addMonitorOptions(Command& c);

struct MonitorOptions {
  std::shared_ptr<const setup::MonitorSetup> setup;
  ToleranceConfig tolerances;  ///< enabled unless --no-tolerances
};

/// Without --reference: nothing. Loads the reference (an RT Structure Set's ROI through the plan,
/// or a mesh in room coordinates) and the room; UsageError for inconsistent options,
/// std::runtime_error / PlanningError / SetupError for unreadable files.
std::optional<MonitorOptions> monitorOptions(const Command& a);

/// The summary's "monitor" members of the tolerance gate: site, gating, dibh, duty_cycle and, for
/// DIBH, breath_holds {count, total_s, longest_s, shortest_s, mean_s, in_progress_s} - one
/// writer for `monitor` and `signals`.
void summariseTolerances(const MonitorOptions& mon, double duty_cycle, const BreathHoldStats& holds, Json& m);

}  // namespace tofgate::cli
