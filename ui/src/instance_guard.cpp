#include "tofgate/ui/instance_guard.h"

#include <QCoreApplication>
#include <QDir>
#include <QElapsedTimer>
#include <QLocalServer>
#include <QLocalSocket>
#include <QStandardPaths>
#include <QThread>

namespace tofgate::ui {

namespace {
/// How long a second start waits for the first to answer: the first answers from its event loop,
/// which runs once its window is built and its source started (seconds on a loaded machine).
constexpr int kAnswerMs = 8000;
const char kRaise[] = "raise\n";
const char kRaised[] = "raised\n";
}  // namespace

InstanceGuard::InstanceGuard(QString dir, QObject* parent) : QObject(parent), dir_(std::move(dir)) {
  if (dir_.isEmpty()) dir_ = QStandardPaths::writableLocation(QStandardPaths::RuntimeLocation);
  if (dir_.isEmpty()) dir_ = QDir::tempPath();
  QDir().mkpath(dir_);
}

InstanceGuard::~InstanceGuard() {
  if (server_) server_->close();
}

InstanceGuard::Outcome InstanceGuard::acquire(QString* message) {
  lock_ = std::make_unique<QLockFile>(lockPath());
  lock_->setStaleLockTime(0);  // never stale by age; a dead holder's pid frees it
  if (lock_->tryLock(0)) {
    QLocalServer::removeServer(socketPath());  // a crashed holder's socket file
    server_ = new QLocalServer(this);
    server_->setSocketOptions(QLocalServer::UserAccessOption);
    connect(server_, &QLocalServer::newConnection, this, [this] {
      while (QLocalSocket* s = server_->nextPendingConnection()) {
        connect(s, &QLocalSocket::disconnected, s, &QObject::deleteLater);
        connect(s, &QLocalSocket::readyRead, this, [this, s] {
          if (!s->canReadLine()) return;
          if (s->readLine() == kRaise) {
            emit raiseRequested();
            s->write(kRaised);
            s->flush();
          }
          s->disconnectFromServer();
        });
      }
    });
    server_->listen(socketPath());  // without it a second start refuses instead of raising
    if (message) message->clear();
    return Outcome::First;
  }
  qint64 pid = 0;
  QString host, app;
  lock_->getLockInfo(&pid, &host, &app);
  lock_.reset();
  // The holder may have taken the lock a moment ago and not listen yet: retry until the deadline.
  QElapsedTimer t;
  t.start();
  while (t.elapsed() < kAnswerMs) {
    QLocalSocket s;
    s.connectToServer(socketPath());
    if (s.waitForConnected(kAnswerMs - static_cast<int>(t.elapsed()))) {
      s.write(kRaise);
      s.flush();
      while (!s.canReadLine() && t.elapsed() < kAnswerMs && s.waitForReadyRead(100)) {
      }
      if (s.canReadLine() && s.readLine() == kRaised) {
        if (message)
          *message = QString(
                         "tofgate is already running (pid %1): its window was raised - one workstation per login "
                         "gates one patient")
                         .arg(pid);
        return Outcome::RaisedOther;
      }
      break;
    }
    QThread::msleep(50);
  }
  if (message)
    *message = QString(
                   "tofgate is already running (pid %1) and does not answer; one workstation per login gates one "
                   "patient - close that one (or end pid %1) first")
                   .arg(pid);
  return Outcome::Refused;
}

}  // namespace tofgate::ui
