#pragma once
// Plots to PNG, SVG or PDF by the file's suffix (one implementation for every plot panel), and
// images to PNG; every export is written 0600 and atomically by core's writer (fs_util): they
// carry patient data, as recordings do (issue 30 §7).
#include <QRect>
#include <QSize>
#include <QString>
#include <functional>

class QImage;
class QPainter;

namespace tofgate::ui {

/// render paints the plot into the given rectangle; false with *error when the file cannot be
/// written.
bool exportPainted(const QString& path, QSize size, const QString& title,
                   const std::function<void(QPainter&, const QRect&)>& render, QString* error);
/// img as PNG (JPEG for .jpg/.jpeg); false with *error.
bool saveImagePrivate(const QImage& img, const QString& path, QString* error);

}  // namespace tofgate::ui
