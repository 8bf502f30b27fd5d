#include <cctype>
#include <filesystem>

#include "tofgate/planning/dicom_rt.h"
#include "tofgate/setup/reference_surface.h"

namespace tofgate::planning {

namespace {

bool isDicomName(const std::string& p) {
  std::string e = std::filesystem::path(p).extension().string();
  for (auto& c : e) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return e == ".dcm" || e == ".dicom";
}

}  // namespace

Reference loadReference(const std::string& spec, const Plan* plan, const ContourMeshOptions& opt) {
  std::string file = spec, roi;
  // FILE:ROI when FILE names a DICOM file (a path may itself contain ':').
  const auto colon = spec.rfind(':');
  if (colon != std::string::npos && colon > 0 && isDicomName(spec.substr(0, colon))) {
    file = spec.substr(0, colon);
    roi = spec.substr(colon + 1);
  }
  Reference r;
  std::error_code ec;
  const bool dicom = isDicomName(file) ||
                     (std::filesystem::path(file).extension().empty() && std::filesystem::is_regular_file(file, ec));
  if (!dicom) {
    r.mesh = readMeshFile(file, &r.captured);
    r.description = file + (r.captured ? ": captured surface, " : ": mesh, ") + std::to_string(r.mesh.vertices.size()) +
                    " vertices (room, mm)";
    return r;
  }
  if (!plan)
    throw PlanningError(file +
                        ": a structure set needs the plan (--plan rtplan.dcm) for the isocentre and the "
                        "patient position");
  r.structures = readStructureSet(file);
  const Structure& s = chooseStructure(r.structures, roi);
  r.mesh = meshFromContours(s, opt);
  r.mesh.transform(setup::roomFromPatient(plan->position, plan->isocentre_lps_mm));
  r.from_ct = true;
  r.position = plan->position;
  r.isocentre_lps_mm = plan->isocentre_lps_mm;
  r.description = file + ": " + s.name + (s.interpreted_type.empty() ? "" : " (" + s.interpreted_type + ")") + ", " +
                  std::to_string(s.contours.size()) + " contours -> " + std::to_string(r.mesh.vertices.size()) +
                  " vertices, " + setup::toString(plan->position) + " at the plan's isocentre";
  return r;
}

std::vector<Eigen::Vector3d> regionPoints(const Reference& ref, const std::string& region) {
  if (ref.structures.structures.empty())
    throw PlanningError("a region needs a structure set as the reference ('" + region + "' cannot be found in a mesh)");
  const Structure& s = chooseStructure(ref.structures, region);
  const Eigen::Isometry3d T = setup::roomFromPatient(ref.position, ref.isocentre_lps_mm);
  std::vector<Eigen::Vector3d> p = s.points();
  for (auto& q : p) q = T * q;
  return p;
}

setup::SetupReference setupReference(const Reference& ref, const std::string& region, double region_radius_mm) {
  setup::SetupReference r =
      ref.captured ? setup::capturedReference(ref.mesh) : setup::makeReference(ref.mesh, ref.from_ct);
  r.description = ref.description;
  if (!region.empty()) {
    setup::restrictReference(r, regionPoints(ref, region), region_radius_mm, region);
    r.description += ", region " + region;
  }
  return r;
}

}  // namespace tofgate::planning
