#include "tofgate/ui/wheel_guard.h"

#include <QAbstractScrollArea>
#include <QAbstractSlider>
#include <QAbstractSpinBox>
#include <QApplication>
#include <QComboBox>
#include <QScrollBar>
#include <QWheelEvent>

namespace tofgate::ui {

namespace {
bool isControl(const QWidget* w) {
  if (qobject_cast<const QScrollBar*>(w)) return false;
  return qobject_cast<const QAbstractSpinBox*>(w) || qobject_cast<const QComboBox*>(w) ||
         qobject_cast<const QAbstractSlider*>(w);
}
}  // namespace

bool WheelGuard::guarded(const QWidget* w) { return w && isControl(w) && !w->hasFocus(); }

void WheelGuard::install(QWidget* root) {
  for (QWidget* w : root->findChildren<QWidget*>())
    if (isControl(w) && w->focusPolicy() == Qt::WheelFocus) w->setFocusPolicy(Qt::StrongFocus);
  qApp->installEventFilter(this);
}

bool WheelGuard::eventFilter(QObject* o, QEvent* e) {
  if (e->type() != QEvent::Wheel || !o->isWidgetType()) return QObject::eventFilter(o, e);
  // The event reaches the control itself or a child of it (a spin box's line edit).
  QWidget* w = static_cast<QWidget*>(o);
  QWidget* control = w;
  while (control && !isControl(control)) control = control->parentWidget();
  if (!control) return false;
  if (!guarded(control)) return false;
  if (control->focusPolicy() == Qt::WheelFocus) control->setFocusPolicy(Qt::StrongFocus);  // created later
  // Hand the wheel to the scroll area around the control (the side panel), else drop it.
  for (QWidget* p = control->parentWidget(); p; p = p->parentWidget())
    if (auto* area = qobject_cast<QAbstractScrollArea*>(p)) {
      QCoreApplication::sendEvent(area->verticalScrollBar(), e);
      break;
    }
  return true;
}

}  // namespace tofgate::ui
