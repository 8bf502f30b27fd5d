#include "tofgate/ui/export_image.h"

#include <QImage>
#include <QPageSize>
#include <QPainter>
#include <QPdfWriter>
#include <QSvgGenerator>

namespace tofgate::ui {

bool exportPainted(const QString& path, QSize size, const QString& title,
                   const std::function<void(QPainter&, const QRect&)>& render, QString* error) {
  const QString lower = path.toLower();
  QPainter p;
  auto fail = [&] {
    if (error) *error = "cannot write " + path;
    return false;
  };
  if (lower.endsWith(".svg")) {
    QSvgGenerator gen;
    gen.setFileName(path);
    gen.setSize(size);
    gen.setViewBox(QRect(QPoint(0, 0), size));
    gen.setTitle(title);
    if (!p.begin(&gen)) return fail();
    render(p, QRect(QPoint(0, 0), size));
    p.end();
  } else if (lower.endsWith(".pdf")) {
    QPdfWriter pdf(path);
    pdf.setPageSize(QPageSize(QSizeF(size.width() * 0.75, size.height() * 0.75), QPageSize::Point));
    pdf.setResolution(96);
    pdf.setTitle(title);
    if (!p.begin(&pdf)) return fail();
    render(p, QRect(QPoint(0, 0), size));
    p.end();
  } else {
    QImage img(size, QImage::Format_ARGB32);
    img.fill(Qt::white);
    p.begin(&img);
    render(p, img.rect());
    p.end();
    if (!img.save(path)) return fail();
  }
  return true;
}

}  // namespace tofgate::ui
