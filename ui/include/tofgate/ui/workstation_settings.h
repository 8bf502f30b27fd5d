#pragma once
// Every setting the workstation keeps between sessions (issue 13 §1), in one class: the keys,
// their defaults and their formats are here and nowhere else. QSettings' store (on Linux
// ~/.config/tofgate/tofgate.conf); the numbers are QVariant doubles (QSettings writes them
// without the locale). Gating is the gating JSON of core (gate_json.h, the format `monitor
// --gate` reads); the old "gating/rois" list ("roi|mode|low|high|max_hold;...", which lost the
// hysteresis and dwell) is read when there is no JSON and removed at the next save.
#include <QByteArray>
#include <QSettings>
#include <QString>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "tofgate/gating/gate.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/session/source_session.h"
#include "tofgate/signal/roi.h"

namespace tofgate::ui {

// The simulated patient's and the tracker's settings are core types (session/source_session.h).
using ::tofgate::SimSettings;
using ::tofgate::TrackerChoice;

class WorkstationSettings {
 public:
  // The window.
  bool hasWindowGeometry() const { return s_.contains("window/geometry"); }
  QByteArray windowGeometry() const { return s_.value("window/geometry").toByteArray(); }
  QByteArray windowState() const { return s_.value("window/state").toByteArray(); }
  void setWindow(const QByteArray& geometry, const QByteArray& state);

  // Sources: the last kind ("sim", "recording", "camera"), its recording directory or camera id.
  QString sourceKind() const { return s_.value("source/kind", "sim").toString(); }
  void setSourceKind(const QString& kind) { s_.setValue("source/kind", kind); }
  QString recordingSource() const { return s_.value("source/dir").toString(); }
  void setRecordingSource(const QString& dir);
  std::string camera() const { return s_.value("source/camera").toString().toStdString(); }
  void setCamera(const std::string& id);
  SimSettings simulator() const;
  void setSimulator(const SimSettings& s);

  /// Where Record writes its session directories (default ~/tofgate-recordings).
  QString recordingsDir() const;
  /// The folder of the last export (plots, 3-D view, signals): the next export's dialog starts
  /// there (default: the home directory).
  QString exportDir() const;
  void setExportDir(const QString& dir) { s_.setValue("export/dir", dir); }

  /// The operator's ROI set; empty: the automatic thorax / abdomen halves (also when the saved
  /// set is unreadable).
  std::vector<Roi> rois() const;
  void setRois(const std::vector<Roi>& rois);

  /// Gating per channel; *note says why the saved settings were not used (unreadable JSON).
  /// Empty map: nothing saved (the caller uses the default).
  std::map<std::string, GateConfig> gating(QString* note = nullptr) const;
  void setGating(const std::map<std::string, GateConfig>& g);

  // Views.
  bool colourByHeight() const { return s_.value("view/coloring", 0).toInt() == 1; }
  void setColourByHeight(bool h) { s_.setValue("view/coloring", h ? 1 : 0); }
  double curveWindowS() const { return s_.value("plots/window_s", 30.0).toDouble(); }
  void setCurveWindowS(double s) { s_.setValue("plots/window_s", s); }

  Correspondence registrationStrategy() const;
  void setRegistrationStrategy(Correspondence c) { s_.setValue("registration/strategy", toString(c)); }

  /// The tracker of the last session (start_camera_s is not kept).
  TrackerChoice tracker() const;
  void setTracker(const TrackerChoice& c);
  /// The tracker calibration last put in use (captured and used, or loaded), kept for the next
  /// session (issue 30 §8): its file beside the settings (calibration.json format), when it was
  /// made (s since 1970 UTC; 0: none kept) and the tracker it is for (trackerKey).
  QString trackerCalibrationFile() const;
  std::int64_t trackerCalibrationUtc() const { return s_.value("tracker/calibration_utc", 0).toLongLong(); }
  QString trackerCalibrationFor() const { return s_.value("tracker/calibration_for").toString(); }
  void setTrackerCalibrationKept(std::int64_t utc, const QString& for_tracker);
  /// "sim", "file|<path>", "igtl|<host>:<port>": which tracker a calibration belongs to.
  static QString trackerKey(const TrackerChoice& c);

 private:
  mutable QSettings s_;
};

}  // namespace tofgate::ui
