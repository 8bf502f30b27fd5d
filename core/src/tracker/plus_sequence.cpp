#include "tofgate/tracker/plus_sequence.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <string_view>

#include "tofgate/fs_util.h"
#include "tofgate/numbers.h"

namespace tofgate {

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

bool endsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() && s.substr(s.size() - suffix.size()) == suffix;
}

struct FrameFields {
  bool have_t = false;
  double t = 0;
  std::map<std::string, std::string> transform, status;  // by tool
};

/// The metafile's header lines (Key = Value) and its frames' fields up to ElementDataFile;
/// false when that line never comes (a truncated file).
bool readFields(const std::string& text, const std::string& name, std::map<std::string, std::string>& header,
                std::map<long, FrameFields>& frames, std::vector<std::string>& tool_order) {
  size_t pos = 0, line_no = 0;
  bool done = false;
  while (pos < text.size() && !done) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    ++line_no;
    if (trim(line).empty()) continue;
    const size_t eq = line.find(" = ");
    if (eq == std::string_view::npos)
      throw TrackerFormatError(name + ": line " + std::to_string(line_no) +
                               ": not 'Key = Value' (not a metafile header)");
    const std::string_view key = trim(line.substr(0, eq)), value = trim(line.substr(eq + 3));
    if (key == "ElementDataFile") {
      done = true;  // the (absent) image data follows
      break;
    }
    if (key.substr(0, 9) != "Seq_Frame") {
      header[std::string(key)] = std::string(value);
      continue;
    }
    // Seq_FrameNNNN_Field
    const size_t us = key.find('_', 9);
    long idx = -1;
    {
      double d;
      // (A frame number beyond 10^9 is refused: found by fuzz_plus_sequence, "Seq_Frame1e97_..."
      // overflowed the conversion to long.)
      if (us == std::string_view::npos || !parseNumber(key.substr(9, us - 9), &d) || d < 0 || d > 1e9 ||
          d != std::floor(d))
        throw TrackerFormatError(name + ": line " + std::to_string(line_no) + ": bad frame key '" + std::string(key) +
                                 "'");
      idx = static_cast<long>(d);
    }
    const std::string_view field = key.substr(us + 1);
    FrameFields& fr = frames[idx];
    if (field == "Timestamp") {
      if (!parseNumber(value, &fr.t) || !std::isfinite(fr.t))
        throw TrackerFormatError(name + ": line " + std::to_string(line_no) + ": Timestamp is not a number");
      fr.have_t = true;
    } else if (endsWith(field, "ToTrackerTransformStatus")) {
      fr.status[std::string(field.substr(0, field.size() - 24))] = std::string(value);
    } else if (endsWith(field, "ToTrackerTransform")) {
      const std::string tool(field.substr(0, field.size() - 18));
      if (tool.empty()) throw TrackerFormatError(name + ": line " + std::to_string(line_no) + ": empty tool name");
      fr.transform[tool] = std::string(value);
      appendIfNew(tool_order, tool);
    }
  }
  return done;
}

/// One tool's pose in one frame: its transform (16 numbers, row-major, mm) and status; a
/// tool absent from the frame is MISSING, an OK matrix that is not rigid is read as MISSING
/// (and reported).
ToolPose toolPose(const FrameFields& fr, const std::string& tool, long idx, const std::string& name,
                  TrackerReadReport& report) {
  ToolPose p;
  p.tool = tool;
  auto tr = fr.transform.find(tool);
  if (tr == fr.transform.end()) return p;  // not in this frame: MISSING
  Eigen::Matrix4d m;
  std::string_view v = tr->second;
  int k = 0;
  while (!v.empty() && k <= 16) {
    v = trim(v);
    if (v.empty()) break;
    const size_t sp = v.find(' ');
    double d;
    if (!parseNumber(v.substr(0, sp), &d))
      throw TrackerFormatError(name + ": frame " + std::to_string(idx) + " " + tool +
                               ": not a number in the transform");
    if (k < 16) m(k / 4, k % 4) = d;
    ++k;
    v = sp == std::string_view::npos ? std::string_view() : v.substr(sp + 1);
  }
  if (k != 16)
    throw TrackerFormatError(name + ": frame " + std::to_string(idx) + " " + tool + ": the transform has " +
                             std::to_string(k) + " numbers, not 16");
  ToolStatus st = ToolStatus::Ok;
  if (auto it = fr.status.find(tool); it != fr.status.end() && !parseToolStatus(it->second, &st))
    throw TrackerFormatError(name + ": frame " + std::to_string(idx) + " " + tool + ": unknown status '" + it->second +
                             "'");
  p.status = st;
  if (st == ToolStatus::Ok && !poseFromMatrix(m, &p.p_mm, &p.q)) {
    ++report.invalid_poses;
    if (report.invalid_poses <= 5)
      report.warnings.push_back("frame " + std::to_string(idx) + " " + tool +
                                ": OK with a matrix that is not a rigid transform: read as MISSING");
    p.status = ToolStatus::Missing;
  }
  if (p.status != ToolStatus::Ok) {
    p.p_mm.setConstant(NAN);
    p.q = Eigen::Quaterniond::Identity();
  }
  return p;
}

}  // namespace

TrackerRecording parsePlusSequence(const std::string& text, const std::string& name) {
  TrackerRecording rec;
  std::map<std::string, std::string> header;
  std::map<long, FrameFields> frames;
  std::vector<std::string> tool_order;
  const bool done = readFields(text, name, header, frames, tool_order);
  if (header.find("ObjectType") == header.end())
    throw TrackerFormatError(name + ": no ObjectType: not a PLUS sequence metafile");
  if (!done) throw TrackerFormatError(name + ": no ElementDataFile line: the file is truncated");
  long declared = -1;
  if (auto it = header.find("DimSize"); it != header.end()) {
    // "0 0 N" (tracker-only) or "W H N": the last number is the frame count.
    std::string_view v = trim(it->second);
    const size_t sp = v.find_last_of(' ');
    double d;
    if (parseNumber(trim(sp == std::string_view::npos ? v : v.substr(sp + 1)), &d)) declared = static_cast<long>(d);
  }
  if (declared >= 0 && static_cast<long>(frames.size()) != declared)
    throw TrackerFormatError(name + ": DimSize declares " + std::to_string(declared) + " frames, the file has " +
                             std::to_string(frames.size()) + " (truncated or edited)");
  rec.tools = tool_order;
  long expect = frames.empty() ? 0 : frames.begin()->first;
  double last_t = -INFINITY;
  for (auto& [idx, fr] : frames) {
    if (idx != expect) throw TrackerFormatError(name + ": frame " + std::to_string(expect) + " is missing");
    ++expect;
    if (!fr.have_t) throw TrackerFormatError(name + ": frame " + std::to_string(idx) + " has no Timestamp");
    if (fr.t < last_t) {
      ++rec.report.time_reversals;
      if (rec.report.time_reversals <= 5)
        rec.report.warnings.push_back("frame " + std::to_string(idx) + ": time goes back: dropped");
      continue;
    }
    last_t = fr.t;
    TrackerSample s;
    s.t_s = fr.t;
    for (const std::string& tool : tool_order) {
      s.tools.push_back(toolPose(fr, tool, idx, name, rec.report));
    }
    rec.samples.push_back(std::move(s));
  }
  return rec;
}

TrackerRecording readPlusSequence(const std::string& path) {
  std::string text, err;
  if (!readWholeFile(path, text, &err)) throw TrackerFormatError(path + ": " + err);
  return parsePlusSequence(text, path);
}

std::string serializePlusSequence(const TrackerRecording& rec) {
  std::string out =
      "ObjectType = Image\nNDims = 3\nAnatomicalOrientation = RAI\nBinaryData = True\n"
      "BinaryDataByteOrderMSB = False\nCenterOfRotation = 0 0 0\nCompressedData = False\n"
      "DimSize = 0 0 " +
      std::to_string(rec.samples.size()) +
      "\nKinds = domain domain list\nElementSpacing = 1 1 1\nElementType = MET_OTHER\nOffset = 0 0 0\n"
      "TransformMatrix = 1 0 0 0 1 0 0 0 1\nUltrasoundImageOrientation = XX\nUltrasoundImageType = XX\n";
  char idx[24];
  for (size_t f = 0; f < rec.samples.size(); ++f) {
    std::snprintf(idx, sizeof idx, "%04zu", f);
    const std::string pre = std::string("Seq_Frame") + idx + "_";
    const TrackerSample& s = rec.samples[f];
    out += pre + "FrameNumber = " + std::to_string(f) + "\n";
    for (const std::string& tool : rec.tools) {
      const ToolPose* p = s.find(tool);
      const bool ok = p && p->ok();
      const Eigen::Matrix4d m = ok ? p->matrix() : Eigen::Matrix4d::Identity();
      out += pre + tool + "ToTrackerTransform =";
      for (int k = 0; k < 16; ++k) out += " " + formatGeneral(m(k / 4, k % 4), 10);
      out += "\n" + pre + tool + "ToTrackerTransformStatus = " + (p ? toString(p->status) : "MISSING") + "\n";
    }
    out += pre + "Timestamp = " + formatFixed(s.t_s, 6) + "\n";
    out += pre + "ImageStatus = INVALID\n";
  }
  out += "ElementDataFile = LOCAL\n";
  return out;
}

void writePlusSequence(const std::string& path, const TrackerRecording& rec) {
  std::string err;
  if (!writeFileAtomic(path, serializePlusSequence(rec), &err)) throw TrackerFormatError(err);
}

}  // namespace tofgate
