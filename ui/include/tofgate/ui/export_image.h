#pragma once
// Plots to PNG, SVG or PDF by the file's suffix (one implementation for every plot panel).
#include <QRect>
#include <QSize>
#include <QString>
#include <functional>

class QPainter;

namespace tofgate::ui {

/// render paints the plot into the given rectangle; false with *error when the file cannot be
/// written.
bool exportPainted(const QString& path, QSize size, const QString& title,
                   const std::function<void(QPainter&, const QRect&)>& render, QString* error);

}  // namespace tofgate::ui
