#include "tofgate/ui/export_image.h"

#include <QBuffer>
#include <QImage>
#include <QPageSize>
#include <QPainter>
#include <QPdfWriter>
#include <QSvgGenerator>

#include "tofgate/fs_util.h"

namespace tofgate::ui {

namespace {
/// The encoded file through core's writer: 0600 whatever the umask (exports carry patient data,
/// as recordings do) and atomic (a full disk leaves no half-written file).
bool writePrivate(const QString& path, const QByteArray& bytes, QString* error) {
  std::string err;
  if (writeFileAtomic(path.toStdString(), bytes.toStdString(), &err)) return true;
  if (error) *error = "cannot write " + path + ": " + QString::fromStdString(err);
  return false;
}
}  // namespace

bool saveImagePrivate(const QImage& img, const QString& path, QString* error) {
  QByteArray bytes;
  QBuffer buf(&bytes);
  buf.open(QIODevice::WriteOnly);
  const QString lower = path.toLower();
  const char* fmt = lower.endsWith(".jpg") || lower.endsWith(".jpeg") ? "JPG" : "PNG";
  if (img.isNull() || !img.save(&buf, fmt)) {
    if (error) *error = "cannot encode the image for " + path;
    return false;
  }
  return writePrivate(path, bytes, error);
}

bool exportPainted(const QString& path, QSize size, const QString& title,
                   const std::function<void(QPainter&, const QRect&)>& render, QString* error) {
  const QString lower = path.toLower();
  QPainter p;
  auto fail = [&] {
    if (error) *error = "cannot write " + path;
    return false;
  };
  QByteArray bytes;
  QBuffer buf(&bytes);
  buf.open(QIODevice::WriteOnly);
  if (lower.endsWith(".svg")) {
    QSvgGenerator gen;
    gen.setOutputDevice(&buf);
    gen.setSize(size);
    gen.setViewBox(QRect(QPoint(0, 0), size));
    gen.setTitle(title);
    if (!p.begin(&gen)) return fail();
    render(p, QRect(QPoint(0, 0), size));
    p.end();
  } else if (lower.endsWith(".pdf")) {
    {
      QPdfWriter pdf(&buf);
      pdf.setPageSize(QPageSize(QSizeF(size.width() * 0.75, size.height() * 0.75), QPageSize::Point));
      pdf.setResolution(96);
      pdf.setTitle(title);
      if (!p.begin(&pdf)) return fail();
      render(p, QRect(QPoint(0, 0), size));
      p.end();
    }  // the writer finishes the document when it goes
  } else {
    QImage img(size, QImage::Format_ARGB32);
    img.fill(Qt::white);
    p.begin(&img);
    render(p, img.rect());
    p.end();
    return saveImagePrivate(img, path, error);
  }
  return writePrivate(path, bytes, error);
}

}  // namespace tofgate::ui
