#include "tofgate/ui/source_panel.h"

#include <QAbstractSlider>
#include <QComboBox>
#include <QDoubleSpinBox>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QListWidget>
#include <QProxyStyle>
#include <QPushButton>
#include <QSlider>
#include <QTimer>
#include <cmath>

namespace tofgate::ui {

namespace {
/// A click on the seek track jumps there (issue 30 §5: it paged by 5 %, 1.2 s of a 23 s
/// recording, where the operator clicked further on).
class ClickJumpsStyle : public QProxyStyle {
 public:
  int styleHint(StyleHint hint, const QStyleOption* option = nullptr, const QWidget* widget = nullptr,
                QStyleHintReturn* ret = nullptr) const override {
    if (hint == QStyle::SH_Slider_AbsoluteSetButtons) return Qt::LeftButton;
    return QProxyStyle::styleHint(hint, option, widget, ret);
  }
};
}  // namespace

QString clockText(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const int whole = static_cast<int>(seconds);
  if (whole >= 3600)
    return QString("%1:%2:%3")
        .arg(whole / 3600)
        .arg(whole / 60 % 60, 2, 10, QChar('0'))
        .arg(whole % 60, 2, 10, QChar('0'));
  return QString("%1:%2").arg(whole / 60).arg(seconds - 60 * (whole / 60), 4, 'f', 1, QChar('0'));
}

SourcePanel::SourcePanel(const SimSettings& saved, QWidget* parent) : QGroupBox("Source", parent) {
  setObjectName("sourcePanel");
  form_ = new QFormLayout(this);
  buildSimulatorRows();
  pattern_box_->setCurrentText(QString::fromStdString(saved.pattern));
  noise_box_->setValue(saved.noise_mm);
  fps_box_->setValue(saved.fps);
  auto* buttons = new QHBoxLayout;
  auto* sim_btn = new QPushButton("Simulated patient", this);
  sim_btn->setObjectName("connectSim");
  auto* rec_btn = new QPushButton("Open recording...", this);
  rec_btn->setObjectName("openRecording");
  auto* disc_btn = new QPushButton("Disconnect", this);
  disc_btn->setObjectName("disconnectSource");
  buttons->addWidget(sim_btn);
  buttons->addWidget(rec_btn);
  buttons->addWidget(disc_btn);
  form_->addRow(buttons);
  seek_slider_ = new QSlider(Qt::Horizontal, this);
  seek_slider_->setObjectName("seekSlider");
  seek_slider_->setRange(0, 1000);
  seek_slider_->setEnabled(false);
  auto* jump = new ClickJumpsStyle;  // the application's style, but a click jumps
  jump->setParent(seek_slider_);
  seek_slider_->setStyle(jump);
  seek_slider_->setToolTip(
      "Seek in the recording: drag, click the track (it jumps there), or with focus the arrow keys, "
      "Page Up/Down, Home and End - while playing or paused");
  seek_slider_->setPageStep(50);  // 5 % of the recording per Page key
  seek_time_ = new QLabel("--:-- / --:--", this);
  seek_time_->setObjectName("seekTime");
  seek_time_->setToolTip("Recording time of the frame being played / length of the recording");
  play_button_ = new QPushButton("Pause playback", this);
  play_button_->setObjectName("playPause");
  play_button_->setCheckable(true);
  play_button_->setEnabled(false);
  play_button_->setToolTip("Pause / resume the recording");
  auto* pos_row = new QHBoxLayout;
  pos_row->addWidget(seek_slider_, 1);
  pos_row->addWidget(seek_time_);
  form_->addRow("Position", pos_row);
  form_->addRow(play_button_);
  auto* speed = new QComboBox(this);
  speed->setObjectName("playSpeed");
  speed->addItems({"0.5x", "1x", "2x", "4x"});
  speed->setCurrentIndex(1);
  form_->addRow("Speed", speed);
  // Depth cameras on USB: listed at start and on every hot-plug event.
  camera_list_ = new QListWidget(this);
  camera_list_->setObjectName("cameraList");
  camera_list_->setMaximumHeight(64);
  camera_list_->setToolTip("Known depth cameras found on USB (vendor:product id) and the driver each needs");
  camera_status_ = new QLabel(this);
  camera_status_->setObjectName("cameraStatus");
  camera_status_->setWordWrap(true);
  auto* cam_refresh = new QPushButton("Rescan", this);
  cam_refresh->setObjectName("rescanCameras");
  auto* cam_row = new QHBoxLayout;
  cam_row->addWidget(camera_status_, 1);
  cam_row->addWidget(cam_refresh);
  form_->addRow("Cameras", camera_list_);
  form_->addRow(cam_row);

  connect(sim_btn, &QPushButton::clicked, this, [this] { emit simulatedRequested(simSettings()); });
  connect(rec_btn, &QPushButton::clicked, this, [this] { emit recordingRequested(); });
  connect(disc_btn, &QPushButton::clicked, this, [this] { emit disconnectRequested(); });
  connect(play_button_, &QPushButton::toggled, this, [this](bool paused) {
    play_button_->setText(paused ? "Resume playback" : "Pause playback");
    emit pauseToggled(paused);
  });
  // Seeking: at the release of a drag, and at once for a click on the track or a key (every
  // slider action but the drag itself). While dragging the readout previews the time.
  auto seek = [this] { emit seekRequested(seek_slider_->sliderPosition() / 1000.0); };
  connect(seek_slider_, &QSlider::sliderReleased, this, seek);
  connect(seek_slider_, &QAbstractSlider::actionTriggered, this, [this, seek](int action) {
    if (action != QAbstractSlider::SliderMove && action != QAbstractSlider::SliderNoAction)
      QTimer::singleShot(0, this, seek);  // after the slider applied it
  });
  connect(seek_slider_, &QSlider::sliderMoved, this, [this](int v) {
    if (duration_s_ > 0) showTime(v / 1000.0 * duration_s_);  // a preview while dragging
  });
  connect(speed, &QComboBox::currentTextChanged, this,
          [this](const QString& t) { emit speedChanged(t.left(t.size() - 1).toDouble()); });
  connect(cam_refresh, &QPushButton::clicked, this, [this] { emit rescanRequested(); });
  connect(camera_list_, &QListWidget::itemActivated, this,
          [this](QListWidgetItem* item) { emit cameraRequested(camera_list_->row(item)); });
}

/// The simulated patient's settings (pattern, noise, rate) with Apply / Revert: pending until
/// the simulator restarts, and the group says so while they differ from the running one's.
void SourcePanel::buildSimulatorRows() {
  pattern_box_ = new QComboBox(this);
  pattern_box_->setObjectName("simPattern");
  pattern_box_->addItems({"mixed", "abdominal", "thoracic", "switch"});
  // A simulator setting: range, step, unit.
  auto simBox = [&](const char* name, double lo, double hi, double step, const char* suffix, const char* tip) {
    auto* b = new QDoubleSpinBox(this);
    b->setObjectName(name);
    b->setRange(lo, hi);
    b->setSingleStep(step);
    b->setDecimals(step < 1 ? 1 : 0);
    b->setSuffix(suffix);
    b->setToolTip(tip);
    return b;
  };
  noise_box_ = simBox("simNoise", 0.0, 20.0, 0.5, " mm", "Depth noise sigma along the ray, skin at 1 m");
  fps_box_ = simBox("simFps", 5.0, 60.0, 1.0, " fps",
                    "Frame rate of the simulated camera (SR4000-like: 25 fps; Kinect-like: 30 fps)");
  form_->addRow("Simulated pattern", pattern_box_);
  form_->addRow("Simulated noise", noise_box_);
  form_->addRow("Simulated rate", fps_box_);
  // The simulator's settings take effect when it (re)starts: while they differ from the
  // running simulator's, the group says so (as the gating group does).
  sim_apply_ = new QPushButton("Apply (restart simulator)", this);
  sim_apply_->setObjectName("simApply");
  sim_revert_ = new QPushButton("Revert", this);
  sim_revert_->setObjectName("simRevert");
  sim_edited_ = new QLabel(this);
  sim_edited_->setObjectName("simEdited");
  sim_edited_->setWordWrap(true);
  sim_edited_->setStyleSheet("color: #e65100; font-weight: bold;");
  auto* row = new QHBoxLayout;
  row->addWidget(sim_apply_, 1);
  row->addWidget(sim_revert_);
  form_->addRow(row);
  form_->addRow(sim_edited_);
  connect(sim_apply_, &QPushButton::clicked, this, [this] { emit simulatedRequested(simSettings()); });
  connect(sim_revert_, &QPushButton::clicked, this, [this] {
    if (running_) setSimulatorRunning(running_);
  });
  connect(pattern_box_, &QComboBox::currentTextChanged, this, [this] { updateEdited(); });
  for (auto* b : {noise_box_, fps_box_})
    connect(b, QOverload<double>::of(&QDoubleSpinBox::valueChanged), this, [this] { updateEdited(); });
  updateEdited();
}

SimSettings SourcePanel::simSettings() const {
  SimSettings s;
  s.pattern = pattern_box_->currentText().toStdString();
  s.noise_mm = noise_box_->value();
  s.fps = fps_box_->value();
  return s;
}

void SourcePanel::setSimulatorRunning(const std::optional<SimSettings>& s) {
  running_ = s;
  if (s) {
    // The panel shows what runs (a caller may start it with other settings than the panel's).
    pattern_box_->setCurrentText(QString::fromStdString(s->pattern));
    noise_box_->setValue(s->noise_mm);
    fps_box_->setValue(s->fps);
  }
  updateEdited();
}

void SourcePanel::updateEdited() {
  if (!sim_edited_) return;
  const bool edited = running_ && simSettingsDiffer(simSettings(), *running_);
  if (edited)
    sim_edited_->setText(QString("Edited - not applied. The simulated patient runs with: %1, noise %2 mm, %3 fps")
                             .arg(QString::fromStdString(running_->pattern))
                             .arg(running_->noise_mm, 0, 'f', 1)
                             .arg(running_->fps, 0, 'f', 0));
  sim_edited_->setVisible(edited);
  sim_apply_->setEnabled(edited);
  sim_revert_->setEnabled(edited);
}

void SourcePanel::setPlayback(bool seekable, bool pausable, bool has_position, double duration_s) {
  has_position_ = has_position;
  duration_s_ = duration_s;
  seek_slider_->setEnabled(seekable);
  showTime(0.0);
  play_button_->setChecked(false);
  play_button_->setEnabled(pausable);
}

void SourcePanel::setPosition(double fraction, double position_s) {
  if (seek_slider_->isSliderDown()) return;
  seek_slider_->setValue(static_cast<int>(1000 * fraction));
  if (std::isfinite(position_s)) showTime(position_s);
}

void SourcePanel::showTime(double position_s) {
  // "position / length" of the recording; dashes for a source without a position.
  const QString t = has_position_ ? clockText(position_s) + " / " + clockText(duration_s_) : QString("--:-- / --:--");
  if (seek_time_->text() != t) seek_time_->setText(t);
}

bool SourcePanel::playbackPaused() const { return play_button_->isChecked(); }

void SourcePanel::setCameras(const std::vector<CameraEntry>& cams) {
  camera_list_->clear();
  for (const auto& c : cams) {
    auto* item = new QListWidgetItem(
        QString::fromStdString(c.label + (c.openable ? "" : "  [needs the " + c.backend + " backend, not built]")));
    if (!c.openable) item->setFlags(item->flags() & ~Qt::ItemIsEnabled);
    item->setToolTip(c.openable ? "Double-click to connect"
                                : QString::fromStdString("tofgate was built without the " + c.backend +
                                                         " backend (see the README: camera backends)"));
    camera_list_->addItem(item);
  }
}

void SourcePanel::setCameraStatus(const QString& text) { camera_status_->setText(text); }
QString SourcePanel::cameraStatus() const { return camera_status_->text(); }

}  // namespace tofgate::ui
