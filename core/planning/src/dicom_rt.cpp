// DICOM RT Structure Set and RT Plan with DCMTK's dcmdata (issue 33 §1).
#include "tofgate/planning/dicom_rt.h"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/oflog/oflog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <mutex>

#include "tofgate/numbers.h"

namespace tofgate::planning {

namespace {

void quietDcmtk() {
  static std::once_flag once;
  std::call_once(once, [] { OFLog::configure(OFLogger::FATAL_LOG_LEVEL); });
}

std::string upper(std::string s) {
  for (auto& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r\n") - a + 1);
}

/// Loads a DICOM file (Part 10 or a bare dataset) and checks its SOP Class.
/// *lengths_ok (optional): set once no element claims more bytes than the file has - only then
/// may a caller read the (partial) dataset of a failed load.
DcmDataset* load(DcmFileFormat& ff, const std::string& path, const char* want_uid, const char* want_name,
                 bool* lengths_ok = nullptr) {
  if (lengths_ok) *lengths_ok = false;
  quietDcmtk();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw PlanningError(path + ": no such file");
  const OFCondition st = ff.loadFile(path.c_str());
  if (st.bad()) throw PlanningError(path + ": not a readable DICOM file (" + std::string(st.text()) + ")");
  DcmDataset* ds = ff.getDataset();
  // DCMTK loads long values when they are first read and allocates what the element declares:
  // a corrupt length (4 GB in a file of a few KB) would allocate it (found by fuzz_dicom_rt).
  // No element may claim more bytes than the file has - checked before any value is read
  // (getLengthField: getLength() itself loads a string's value).
  const auto file_bytes = static_cast<unsigned long long>(std::filesystem::file_size(path, ec));
  if (ds) {
    DcmStack stack;
    while (ds->nextObject(stack, OFTrue).good()) {
      DcmObject* o = stack.top();
      if (!o || !o->isLeaf()) continue;
      const unsigned long long len = o->getLengthField();
      if (len > file_bytes) {
        char tag[16];
        std::snprintf(tag, sizeof tag, "(%04x,%04x)", o->getGTag(), o->getETag());
        throw PlanningError(path + ": element " + tag + " claims " + std::to_string(len) + " bytes in a file of " +
                            std::to_string(file_bytes) + ": truncated or corrupt");
      }
    }
  }
  if (lengths_ok) *lengths_ok = true;
  OFString sop, modality;
  if (!ds || ds->findAndGetOFString(DCM_SOPClassUID, sop).bad() || sop.empty()) {
    if (ds) ds->findAndGetOFString(DCM_Modality, modality);
    throw PlanningError(path + ": not a DICOM " + want_name + " (no SOP Class UID" +
                        (modality.empty() ? std::string() : ", modality " + std::string(modality.c_str())) + ")");
  }
  if (sop != want_uid) {
    ds->findAndGetOFString(DCM_Modality, modality);
    const char* known = dcmFindNameOfUID(sop.c_str());
    throw PlanningError(path + ": not a DICOM " + want_name + " but " +
                        (known ? std::string(known) : "SOP Class " + std::string(sop.c_str())) +
                        (modality.empty() ? std::string() : " (modality " + std::string(modality.c_str()) + ")"));
  }
  return ds;
}

std::string str(DcmItem* it, const DcmTagKey& key) {
  OFString s;
  if (it->findAndGetOFStringArray(key, s).bad()) return "";
  return trim(s.c_str());
}

bool integer(DcmItem* it, const DcmTagKey& key, int* out) {
  const std::string s = str(it, key);
  return !s.empty() && parseNumber(s, out);
}

/// A decimal-string array (backslash-separated) without the locale.
bool decimals(const std::string& s, std::vector<double>* out) {
  out->clear();
  size_t a = 0;
  while (a <= s.size()) {
    size_t b = s.find('\\', a);
    if (b == std::string::npos) b = s.size();
    double v;
    if (!parseNumber(trim(s.substr(a, b - a)), &v) || !std::isfinite(v)) return false;
    out->push_back(v);
    a = b + 1;
  }
  return true;
}

std::string beamName(const Beam& b) { return std::to_string(b.number) + (b.name.empty() ? "" : " '" + b.name + "'"); }

}  // namespace

size_t Structure::pointCount() const {
  size_t n = 0;
  for (auto& c : contours) n += c.xy.size();
  return n;
}

std::vector<Eigen::Vector3d> Structure::points() const {
  std::vector<Eigen::Vector3d> p;
  p.reserve(pointCount());
  for (auto& c : contours)
    for (auto& q : c.xy) p.emplace_back(q.x(), q.y(), c.z_mm);
  return p;
}

std::string StructureSet::names() const {
  std::string s;
  for (auto& r : structures) {
    if (!s.empty()) s += ", ";
    s += r.name;
    if (!r.interpreted_type.empty() && upper(r.interpreted_type) == "EXTERNAL") s += " (EXTERNAL)";
    if (r.contours.empty()) s += " (no contours)";
  }
  return s.empty() ? "none" : s;
}

StructureSet readStructureSet(const std::string& path) {
  DcmFileFormat ff;
  DcmDataset* ds = load(ff, path, UID_RTStructureSetStorage, "RT Structure Set");
  StructureSet ss;
  ss.path = path;
  ss.label = str(ds, DCM_StructureSetLabel);
  DcmSequenceOfItems* rois = nullptr;
  if (ds->findAndGetSequence(DCM_StructureSetROISequence, rois).bad() || !rois || rois->card() == 0)
    throw PlanningError(path + ": the RT Structure Set has no Structure Set ROI Sequence (no ROI)");
  for (unsigned long i = 0; i < rois->card(); ++i) {
    DcmItem* it = rois->getItem(i);
    Structure s;
    if (!integer(it, DCM_ROINumber, &s.number))
      throw PlanningError(path + ": ROI item " + std::to_string(i + 1) + " has no ROI Number");
    s.name = str(it, DCM_ROIName);
    ss.structures.push_back(std::move(s));
  }
  auto byNumber = [&](int n) -> Structure* {
    for (auto& s : ss.structures)
      if (s.number == n) return &s;
    return nullptr;
  };
  DcmSequenceOfItems* obs = nullptr;
  if (ds->findAndGetSequence(DCM_RTROIObservationsSequence, obs).good() && obs)
    for (unsigned long i = 0; i < obs->card(); ++i) {
      DcmItem* it = obs->getItem(i);
      int n;
      if (integer(it, DCM_ReferencedROINumber, &n))
        if (Structure* s = byNumber(n)) s->interpreted_type = str(it, DCM_RTROIInterpretedType);
    }
  DcmSequenceOfItems* rc = nullptr;
  if (ds->findAndGetSequence(DCM_ROIContourSequence, rc).good() && rc) {
    std::vector<double> v;
    for (unsigned long i = 0; i < rc->card(); ++i) {
      DcmItem* it = rc->getItem(i);
      int n;
      if (!integer(it, DCM_ReferencedROINumber, &n)) continue;
      Structure* s = byNumber(n);
      if (!s) continue;
      DcmSequenceOfItems* cs = nullptr;
      if (it->findAndGetSequence(DCM_ContourSequence, cs).bad() || !cs) continue;
      for (unsigned long k = 0; k < cs->card(); ++k) {
        DcmItem* c = cs->getItem(k);
        const std::string where = "ROI '" + s->name + "' contour " + std::to_string(k + 1);
        const std::string type = upper(str(c, DCM_ContourGeometricType));
        if (type == "POINT") continue;
        if (type != "CLOSED_PLANAR")
          throw PlanningError(path + ": " + where + " is " + (type.empty() ? "of no type" : type) +
                              " (CLOSED_PLANAR contours are supported)");
        if (!decimals(str(c, DCM_ContourData), &v) || v.size() % 3 != 0 || v.size() < 9)
          throw PlanningError(path + ": " + where + " has no valid Contour Data (x\\y\\z triplets, mm)");
        int declared;
        if (integer(c, DCM_NumberOfContourPoints, &declared) && declared * 3 != static_cast<int>(v.size()))
          throw PlanningError(path + ": " + where + " declares " + std::to_string(declared) + " points but holds " +
                              std::to_string(v.size() / 3));
        Contour ct;
        ct.z_mm = v[2];
        for (size_t p = 0; p < v.size(); p += 3) {
          if (std::fabs(v[p + 2] - ct.z_mm) > 0.01)
            throw PlanningError(path + ": " + where + " is not on an axial plane (z " + std::to_string(ct.z_mm) +
                                " and " + std::to_string(v[p + 2]) + " mm): only axial contours are supported");
          ct.xy.emplace_back(v[p], v[p + 1]);
        }
        s->contours.push_back(std::move(ct));
      }
    }
  }
  return ss;
}

const Structure& chooseStructure(const StructureSet& ss, const std::string& name) {
  const Structure* pick = nullptr;
  if (name.empty()) {
    for (auto& s : ss.structures)
      if (upper(s.interpreted_type) == "EXTERNAL") {
        pick = &s;
        break;
      }
    if (!pick)
      for (auto& s : ss.structures)
        if (upper(s.name) == "BODY" || upper(s.name) == "EXTERNAL") {
          pick = &s;
          break;
        }
    if (!pick)
      throw PlanningError(ss.path + ": no ROI of type EXTERNAL and none named BODY or External; the ROIs: " +
                          ss.names() + " (choose one as FILE:ROI)");
  } else {
    for (auto& s : ss.structures)
      if (upper(s.name) == upper(name)) {
        pick = &s;
        break;
      }
    if (!pick) throw PlanningError(ss.path + ": no ROI named '" + name + "'; the ROIs: " + ss.names());
  }
  if (pick->contours.empty()) throw PlanningError(ss.path + ": ROI '" + pick->name + "' has no contours");
  return *pick;
}

Plan readPlan(const std::string& path) {
  DcmFileFormat ff;
  DcmDataset* ds;
  bool lengths_ok = false;
  try {
    ds = load(ff, path, UID_RTPlanStorage, "RT Plan", &lengths_ok);
  } catch (const PlanningError& e) {
    OFString sop;
    if (lengths_ok && ff.getDataset() && ff.getDataset()->findAndGetOFString(DCM_SOPClassUID, sop).good() &&
        sop == UID_RTIonPlanStorage)
      throw PlanningError(path + ": an RT Ion Plan: ion plans are not supported (an RT Plan is)");
    throw;
  }
  Plan plan;
  plan.path = path;
  plan.label = str(ds, DCM_RTPlanLabel);
  // Patient positions of the setups, by number.
  std::vector<std::pair<int, std::string>> setups;
  DcmSequenceOfItems* ps = nullptr;
  if (ds->findAndGetSequence(DCM_PatientSetupSequence, ps).good() && ps)
    for (unsigned long i = 0; i < ps->card(); ++i) {
      DcmItem* it = ps->getItem(i);
      int n = static_cast<int>(i + 1);
      integer(it, DCM_PatientSetupNumber, &n);
      setups.emplace_back(n, upper(str(it, DCM_PatientPosition)));
    }
  DcmSequenceOfItems* beams = nullptr;
  if (ds->findAndGetSequence(DCM_BeamSequence, beams).bad() || !beams || beams->card() == 0)
    throw PlanningError(path + ": the RT Plan has no beams (no Beam Sequence)");
  std::string position;
  std::vector<double> v;
  for (unsigned long i = 0; i < beams->card(); ++i) {
    DcmItem* it = beams->getItem(i);
    Beam b;
    b.number = static_cast<int>(i + 1);
    integer(it, DCM_BeamNumber, &b.number);
    b.name = str(it, DCM_BeamName);
    b.setup_beam = upper(str(it, DCM_TreatmentDeliveryType)) == "SETUP";
    DcmItem* cp0 = nullptr;
    if (it->findAndGetSequenceItem(DCM_ControlPointSequence, cp0, 0).bad() || !cp0 ||
        !decimals(str(cp0, DCM_IsocenterPosition), &v) || v.size() != 3)
      throw PlanningError(path + ": beam " + beamName(b) +
                          " has no isocentre (Isocenter Position of its first control point)");
    b.isocentre_lps_mm = Eigen::Vector3d(v[0], v[1], v[2]);
    int ref = -1;
    std::string pos;
    if (integer(it, DCM_ReferencedPatientSetupNumber, &ref))
      for (auto& [n, p] : setups)
        if (n == ref) pos = p;
    if (pos.empty() && !setups.empty()) pos = setups.front().second;
    if (!position.empty() && !pos.empty() && pos != position)
      throw PlanningError(path + ": beam " + beamName(b) + " has patient position " + pos + ", an earlier beam " +
                          position + ": one patient position per plan is supported");
    if (!pos.empty()) position = pos;
    plan.beams.push_back(b);
  }
  for (auto& b : plan.beams)
    if ((b.isocentre_lps_mm - plan.beams.front().isocentre_lps_mm).norm() > 0.01) {
      const auto fmt = [](const Eigen::Vector3d& p) {
        return "(" + formatFixed(p.x(), 2) + ", " + formatFixed(p.y(), 2) + ", " + formatFixed(p.z(), 2) + ") mm";
      };
      throw PlanningError(path + ": beams " + beamName(plan.beams.front()) + " and " + beamName(b) +
                          " have different isocentres, " + fmt(plan.beams.front().isocentre_lps_mm) + " and " +
                          fmt(b.isocentre_lps_mm) + ": a plan with several isocentres is not supported");
    }
  plan.isocentre_lps_mm = plan.beams.front().isocentre_lps_mm;
  if (position.empty()) throw PlanningError(path + ": the RT Plan gives no patient position (Patient Setup Sequence)");
  const auto p = setup::parsePatientPosition(position);
  if (!p)
    throw PlanningError(path + ": patient position '" + position +
                        "' is not supported (HFS, HFP, FFS, FFP, HFDL, HFDR, FFDL, FFDR are)");
  plan.position = *p;
  return plan;
}

}  // namespace tofgate::planning
