#include "tofgate/ui/workstation_settings.h"

#include <QDir>
#include <QFileInfo>
#include <QStringList>

#include "tofgate/gating/gate_json.h"
#include "tofgate/json.h"

namespace tofgate::ui {

void WorkstationSettings::setWindow(const QByteArray& geometry, const QByteArray& state) {
  s_.setValue("window/geometry", geometry);
  s_.setValue("window/state", state);
}

void WorkstationSettings::setRecordingSource(const QString& dir) {
  s_.setValue("source/kind", "recording");
  s_.setValue("source/dir", dir);
}

void WorkstationSettings::setCamera(const std::string& id) {
  s_.setValue("source/kind", "camera");
  s_.setValue("source/camera", QString::fromStdString(id));
}

SimSettings WorkstationSettings::simulator() const {
  SimSettings s;
  s.pattern = s_.value("sim/pattern", QString::fromStdString(s.pattern)).toString().toStdString();
  s.noise_mm = s_.value("sim/noise_mm", s.noise_mm).toDouble();
  s.fps = s_.value("sim/fps", s.fps).toDouble();
  return s;
}

void WorkstationSettings::setSimulator(const SimSettings& s) {
  s_.setValue("source/kind", "sim");
  s_.setValue("sim/pattern", QString::fromStdString(s.pattern));
  s_.setValue("sim/noise_mm", s.noise_mm);
  s_.setValue("sim/fps", s.fps);
}

QString WorkstationSettings::recordingsDir() const {
  return s_.value("recording/dir", QDir::homePath() + "/tofgate-recordings").toString();
}

QString WorkstationSettings::exportDir() const { return s_.value("export/dir", QDir::homePath()).toString(); }

std::vector<Roi> WorkstationSettings::rois() const {
  const QString json = s_.value("rois/json").toString();
  if (json.isEmpty()) return {};
  try {
    return roisFromJson(Json::parse(json.toStdString()));
  } catch (const std::exception&) {
    return {};  // unreadable (edited by hand): the automatic ROIs
  }
}

void WorkstationSettings::setRois(const std::vector<Roi>& rois) {
  s_.setValue("rois/json", rois.empty() ? QString() : QString::fromStdString(roisToJson(rois).dump()));
}

std::map<std::string, GateConfig> WorkstationSettings::gating(QString* note) const {
  std::map<std::string, GateConfig> g;
  if (s_.contains("gating/json")) {
    try {
      g = gateSettingsFromJson(Json::parse(s_.value("gating/json").toString().toStdString()));
    } catch (const JsonError& e) {
      g.clear();
      if (note) *note = QString("Saved gating settings unreadable (%1): the default is used").arg(e.what());
    }
    if (!g.empty()) return g;
  }
  // An older version's list: mode, window and breath-hold limit per ROI (QString::toDouble is
  // the C locale's, whatever the user's).
  for (const QString& item : s_.value("gating/rois").toString().split(';', Qt::SkipEmptyParts)) {
    const QStringList f = item.split('|');
    GateConfig c;
    if (f.size() != 5 || !parseGateMode(f[1].toStdString(), &c.mode)) continue;
    c.low = f[2].toDouble();
    c.high = f[3].toDouble();
    c.max_hold_s = f[4].toDouble() > 0 ? f[4].toDouble() : c.max_hold_s;
    g[f[0].toStdString()] = c;
  }
  return g;
}

void WorkstationSettings::setGating(const std::map<std::string, GateConfig>& g) {
  // Every member of every channel's settings (hysteresis, dwell, jump limits too).
  s_.setValue("gating/json", QString::fromStdString(gateSettingsToJson(g).dump()));
  s_.remove("gating/rois");
}

Correspondence WorkstationSettings::registrationStrategy() const {
  Correspondence c = Correspondence::DynamicMarkers;
  parseCorrespondence(s_.value("registration/strategy", "dynamic-markers").toString().toStdString(), &c);
  return c;
}

QString WorkstationSettings::trackerCalibrationFile() const {
  return QFileInfo(s_.fileName()).absolutePath() + "/tracker_calibration.json";
}

void WorkstationSettings::setTrackerCalibrationKept(std::int64_t utc, const QString& for_tracker) {
  s_.setValue("tracker/calibration_utc", static_cast<qlonglong>(utc));
  s_.setValue("tracker/calibration_for", for_tracker);
}

QString WorkstationSettings::trackerKey(const TrackerChoice& c) {
  const QString kind = QString::fromStdString(c.kind);
  if (c.kind == "file") return kind + "|" + QString::fromStdString(c.path);
  if (c.kind == "igtl") return kind + "|" + QString::fromStdString(c.host) + ":" + QString::number(c.port);
  return kind;
}

TrackerChoice WorkstationSettings::tracker() const {
  TrackerChoice c;
  c.kind = s_.value("tracker/kind", "sim").toString().toStdString();
  c.path = s_.value("tracker/path").toString().toStdString();
  c.host = s_.value("tracker/host", QString::fromStdString(c.host)).toString().toStdString();
  c.port = s_.value("tracker/port", c.port).toInt();
  return c;
}

void WorkstationSettings::setTracker(const TrackerChoice& c) {
  s_.setValue("tracker/kind", QString::fromStdString(c.kind));
  s_.setValue("tracker/path", QString::fromStdString(c.path));
  s_.setValue("tracker/host", QString::fromStdString(c.host));
  s_.setValue("tracker/port", c.port);
}

}  // namespace tofgate::ui
