#include "tofgate/tracker/tracker_csv.h"

#include <fcntl.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <string_view>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"
#include "tofgate/text_lines.h"

namespace tofgate {

const char* const kTrackerCsvHeader = "t,tool,status,x_mm,y_mm,z_mm,qw,qx,qy,qz";

namespace {

bool validToolName(std::string_view s) {
  if (s.empty()) return false;
  for (char c : s)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  return true;
}

}  // namespace

TrackerRecording parseTrackerCsv(const std::string& text, const std::string& name) {
  TrackerRecording rec;
  bool header = false;
  double last_t = -INFINITY;
  TextLines lines(text);
  TextLine tl;
  while (lines.next(&tl)) {
    const std::string_view line = tl.text;
    const size_t line_no = tl.number;
    const bool complete = tl.complete;
    if (!header) {
      if (line != kTrackerCsvHeader)
        throw TrackerFormatError(name + ": line 1: expected the header '" + std::string(kTrackerCsvHeader) + "'");
      header = true;
      continue;
    }
    if (line.empty()) continue;
    auto bad = [&](const std::string& why) -> TrackerRecording {
      if (!complete) {  // the writer was killed mid-line: every completed line is kept
        ++rec.report.truncated_lines;
        rec.report.warnings.push_back("line " + std::to_string(line_no) +
                                      " is incomplete (recording interrupted): dropped");
        return rec;
      }
      throw TrackerFormatError(name + ": line " + std::to_string(line_no) + ": " + why);
    };
    const auto f = splitCells(line, ',');
    if (f.size() != 10) return bad("expected 10 fields, got " + std::to_string(f.size()));
    double t;
    if (!parseNumber(f[0], &t) || !std::isfinite(t)) return bad("t is not a finite number");
    if (!validToolName(f[1])) return bad("tool name '" + std::string(f[1]) + "' (letters, digits, _ and - only)");
    ToolPose p;
    p.tool = std::string(f[1]);
    if (!parseToolStatus(std::string(f[2]), &p.status)) return bad("unknown status '" + std::string(f[2]) + "'");
    if (p.status == ToolStatus::Ok) {
      double v[7];
      for (int k = 0; k < 7; ++k)
        if (!parseNumber(f[3 + k], &v[k])) return bad("field " + std::to_string(4 + k) + " is not a number");
      p.p_mm = Eigen::Vector3d(v[0], v[1], v[2]);
      p.q = Eigen::Quaterniond(v[3], v[4], v[5], v[6]);
      const double qn = p.q.norm();
      if (!p.p_mm.allFinite() || !std::isfinite(qn) || std::fabs(qn - 1.0) > 1e-3) {
        ++rec.report.invalid_poses;
        if (rec.report.invalid_poses <= 5)
          rec.report.warnings.push_back("line " + std::to_string(line_no) +
                                        ": OK with an invalid pose (NaN or a non-unit quaternion): read as MISSING");
        p.status = ToolStatus::Missing;
        p.p_mm.setConstant(NAN);
        p.q = Eigen::Quaterniond::Identity();
      } else {
        p.q.normalize();
      }
    } else {
      for (int k = 3; k < 10; ++k)
        if (!f[k].empty()) {
          double v;
          if (!parseNumber(f[k], &v)) return bad("field " + std::to_string(k + 1) + " is not a number");
        }
    }
    if (!rec.samples.empty() && t == rec.samples.back().t_s) {
      if (rec.samples.back().find(p.tool)) return bad("tool '" + p.tool + "' twice in one sample");
      appendIfNew(rec.tools, p.tool);
      rec.samples.back().tools.push_back(std::move(p));
      continue;
    }
    if (t < last_t) {
      ++rec.report.time_reversals;
      if (rec.report.time_reversals <= 5)
        rec.report.warnings.push_back("line " + std::to_string(line_no) + ": time goes back from " +
                                      formatFixed(last_t, 6) + " to " + formatFixed(t, 6) + " s: dropped");
      continue;
    }
    last_t = t;
    appendIfNew(rec.tools, p.tool);
    TrackerSample s;
    s.t_s = t;
    s.tools.push_back(std::move(p));
    rec.samples.push_back(std::move(s));
  }
  if (!header) throw TrackerFormatError(name + ": empty file (no header)");
  return rec;
}

TrackerRecording readTrackerCsv(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw TrackerFormatError(path + ": " + err);
  return parseTrackerCsv(text, path);
}

std::string serializeTrackerSample(const TrackerSample& s) {
  std::string out;
  const std::string t = formatFixed(s.t_s, 6);
  for (const ToolPose& p : s.tools) {
    out += t;
    out += ',';
    out += p.tool;
    out += ',';
    out += toString(p.status);
    if (p.ok()) {
      for (int k = 0; k < 3; ++k) out += "," + formatFixed(p.p_mm[k], 4);
      Eigen::Quaterniond q = p.q.normalized();
      if (q.w() < 0) q.coeffs() = -q.coeffs();  // the same rotation, one sign
      for (double c : {q.w(), q.x(), q.y(), q.z()}) out += "," + formatFixed(c, 8);
    } else {
      out += ",,,,,,,";
    }
    out += '\n';
  }
  return out;
}

void writeTrackerCsv(const std::string& path, const TrackerRecording& rec) {
  std::string out = std::string(kTrackerCsvHeader) + "\n";
  for (const TrackerSample& s : rec.samples) out += serializeTrackerSample(s);
  std::string err;
  if (!writeFileAtomic(path, out, &err)) throw TrackerFormatError(err);
}

TrackerCsvWriter::TrackerCsvWriter(const std::string& path) : path_(path) {
  fd_ = createPrivateFile(path, 0);
  if (fd_ < 0) throw TrackerFormatError(path + ": " + std::strerror(errno));
  std::string err;
  if (!appendAndSync(fd_, std::string(kTrackerCsvHeader) + "\n", &err)) throw TrackerFormatError(path + ": " + err);
}

TrackerCsvWriter::~TrackerCsvWriter() {
  if (fd_ >= 0) ::close(fd_);
}

void TrackerCsvWriter::append(const TrackerSample& s) {
  std::string err;
  if (!appendAndSync(fd_, serializeTrackerSample(s), &err)) throw TrackerFormatError(path_ + ": " + err);
  ++samples_;
}

}  // namespace tofgate
