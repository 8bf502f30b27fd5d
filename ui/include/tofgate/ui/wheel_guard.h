#pragma once
// WheelGuard: the mouse wheel never changes a setting by accident (issue 17 §1). A wheel turned
// over a spin box, combo box or slider that does not have the keyboard focus scrolls the panel
// around it instead; a control changes by wheel only after the operator clicked or tabbed into
// it. install() also gives those controls StrongFocus (Qt's default WheelFocus hands them the
// focus on the first wheel turn, which would defeat the guard). Scroll bars are not guarded.
#include <QObject>

class QWidget;

namespace tofgate::ui {

class WheelGuard : public QObject {
  Q_OBJECT
 public:
  explicit WheelGuard(QObject* parent = nullptr) : QObject(parent) {}
  /// Guards every existing control below root and filters wheel events application-wide.
  void install(QWidget* root);
  /// True when a wheel over w must not reach it (a guarded control without the focus).
  static bool guarded(const QWidget* w);

 protected:
  bool eventFilter(QObject* o, QEvent* e) override;
};

}  // namespace tofgate::ui
