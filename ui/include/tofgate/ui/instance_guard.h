#pragma once
// One workstation per login (issue 30 §3): a second `tofgate` on the same machine and user would
// open the same camera or simulated patient and gate on its own - an operator saw "BEAM ON" in
// one window while the other said "BEAM HOLD". The first start holds a lock file in the user's
// runtime directory (XDG_RUNTIME_DIR: per user, gone at logout; a crashed holder's lock is taken
// over, its pid being dead) and listens on a local socket beside it. A second start asks the
// first to raise its window and exits; when the first does not answer within 8 s (hung), the
// second refuses with the holder's pid.
#include <QLockFile>
#include <QObject>
#include <QString>
#include <memory>

class QLocalServer;

namespace tofgate::ui {

class InstanceGuard : public QObject {
  Q_OBJECT
 public:
  enum class Outcome {
    First,        ///< this is the workstation: the lock is held while the guard lives
    RaisedOther,  ///< another workstation runs and raised its window
    Refused,      ///< another workstation holds the lock and did not answer
  };
  /// dir: where the lock and the socket live (empty: the user's runtime directory).
  explicit InstanceGuard(QString dir = QString(), QObject* parent = nullptr);
  ~InstanceGuard() override;
  /// Takes the lock or asks the holder to raise its window. *message: for the operator, one line
  /// (empty for First).
  Outcome acquire(QString* message);
  QString lockPath() const { return dir_ + "/tofgate-workstation.lock"; }
  QString socketPath() const { return dir_ + "/tofgate-workstation.socket"; }

 signals:
  /// A second start asked this (the first) workstation to show itself.
  void raiseRequested();

 private:
  QString dir_;
  std::unique_ptr<QLockFile> lock_;
  QLocalServer* server_ = nullptr;
};

}  // namespace tofgate::ui
