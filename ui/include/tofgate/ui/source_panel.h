#pragma once
// SourcePanel: the Source group of the workstation - the simulated patient's settings (pending
// until applied: Apply restarts it, Revert takes the running ones back, and the group says so
// while they differ), the source buttons, playback of a recording (position, pause, speed) and
// the depth cameras on USB. It shows what the SourceSession (core) runs and asks the window
// for changes through its signals; it does not talk to the engine or the other panels.
#include <QGroupBox>
#include <optional>
#include <vector>

#include "tofgate/session/source_session.h"

class QComboBox;
class QDoubleSpinBox;
class QFormLayout;
class QLabel;
class QListWidget;
class QPushButton;
class QSlider;

namespace tofgate::ui {

/// "m:ss.s" (or "h:mm:ss" from an hour) for a recording time in seconds; "--:--" if unknown.
QString clockText(double seconds);

class SourcePanel : public QGroupBox {
  Q_OBJECT
 public:
  /// saved: the simulator settings the boxes start with.
  explicit SourcePanel(const SimSettings& saved, QWidget* parent = nullptr);

  /// The simulator settings in the boxes.
  SimSettings simSettings() const;
  /// The simulated patient that runs now (none: no simulator): the boxes show it, and the
  /// group says "Edited - not applied" while they differ from it.
  void setSimulatorRunning(const std::optional<SimSettings>& s);

  /// A new source: the playback controls it offers (a recording's length; 0 without one).
  void setPlayback(bool seekable, bool pausable, bool has_position, double duration_s);
  /// The player's position (each display pass); the slider stays where a drag holds it.
  void setPosition(double fraction, double position_s);
  /// "position / length" of the recording.
  void showTime(double position_s);
  bool playbackPaused() const;

  /// The cameras found on USB, row by row (activating a row asks to connect it).
  void setCameras(const std::vector<CameraEntry>& cameras);
  void setCameraStatus(const QString& text);
  QString cameraStatus() const;

  /// The group's form (the tracker's row joins it).
  QFormLayout* form() const { return form_; }

 signals:
  void simulatedRequested(const tofgate::SimSettings& s);  ///< "Simulated patient" or Apply
  void recordingRequested();                               ///< "Open recording..."
  void disconnectRequested();
  void cameraRequested(int row);
  void rescanRequested();
  void pauseToggled(bool paused);
  void seekRequested(double fraction);  ///< 0..1 of the recording
  void speedChanged(double factor);

 private:
  void buildSimulatorRows();
  void updateEdited();

  QFormLayout* form_ = nullptr;
  QComboBox* pattern_box_ = nullptr;
  QDoubleSpinBox* noise_box_ = nullptr;
  QDoubleSpinBox* fps_box_ = nullptr;
  QPushButton* sim_apply_ = nullptr;
  QPushButton* sim_revert_ = nullptr;
  QLabel* sim_edited_ = nullptr;
  QSlider* seek_slider_ = nullptr;
  QLabel* seek_time_ = nullptr;  ///< "position / length" of the recording
  QPushButton* play_button_ = nullptr;
  QListWidget* camera_list_ = nullptr;
  QLabel* camera_status_ = nullptr;
  std::optional<SimSettings> running_;
  bool has_position_ = false;
  double duration_s_ = 0;
};

}  // namespace tofgate::ui
