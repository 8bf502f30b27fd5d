#pragma once
// DICOM RT import for patient setup (issue 33 §1): the RT Structure Set's contours and the RT
// Plan's isocentre and patient position, read with DCMTK's dcmdata (core/planning/src only;
// this header is DCMTK-free). Coordinates are DICOM patient coordinates (LPS, mm).
//
// Every failure is one PlanningError whose message starts with the file's path and names the
// problem (not DICOM, not the expected IOD, a ROI that is not there - with the ones that are -,
// a plan without an isocentre or with several, an unknown patient position).
#include <Eigen/Core>
#include <stdexcept>
#include <string>
#include <vector>

#include "tofgate/setup/mesh.h"
#include "tofgate/setup/room_frame.h"
#include "tofgate/setup/setup_registration.h"

namespace tofgate::planning {

class PlanningError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One CLOSED_PLANAR contour on an axial plane (LPS, mm).
struct Contour {
  double z_mm = 0;
  std::vector<Eigen::Vector2d> xy;
};

struct Structure {
  int number = 0;
  std::string name;
  std::string interpreted_type;  ///< RT ROI Interpreted Type (EXTERNAL, ORGAN, PTV, ...) or ""
  std::vector<Contour> contours;
  size_t pointCount() const;
  /// Every contour point (LPS, mm).
  std::vector<Eigen::Vector3d> points() const;
};

struct StructureSet {
  std::string path;
  std::string label;  ///< Structure Set Label
  std::vector<Structure> structures;
  /// "BODY (EXTERNAL), Breast, Heart, ..."
  std::string names() const;
};

/// Reads every ROI with its contours (POINT contours skipped; OPEN_PLANAR and non-axial
/// contours refused).
StructureSet readStructureSet(const std::string& path);

/// The named ROI (case-insensitive); with an empty name the one whose RT ROI Interpreted Type
/// is EXTERNAL, else the one named BODY or External. Throws PlanningError listing the ROIs
/// when it is not there or has no contours.
const Structure& chooseStructure(const StructureSet& ss, const std::string& name);

struct Beam {
  int number = 0;
  std::string name;
  Eigen::Vector3d isocentre_lps_mm = Eigen::Vector3d::Zero();
  bool setup_beam = false;  ///< Treatment Delivery Type SETUP
};

struct Plan {
  std::string path;
  std::string label;  ///< RT Plan Label
  setup::PatientPosition position = setup::PatientPosition::HFS;
  Eigen::Vector3d isocentre_lps_mm = Eigen::Vector3d::Zero();
  std::vector<Beam> beams;
};

/// Reads the beams' isocentres (the first control point's Isocenter Position) and the patient
/// position (Patient Setup Sequence). Throws PlanningError for no beam, a beam without an
/// isocentre, isocentres more than 0.01 mm apart (naming the beams), an unknown position.
Plan readPlan(const std::string& path);

struct ContourMeshOptions {
  double spacing_mm = 1.0;     ///< in-plane grid of the signed distance (<= 1 mm)
  double origin_shift_mm = 0;  ///< shifts the in-plane grid (the simulator's scene differs from the reference's)
};

/// The structure as a closed, outward-oriented triangle mesh in patient coordinates (LPS, mm):
/// the in-plane signed distance to the contours (several per plane, holes by the even-odd
/// rule) on the grid, linearly interpolated between planes (which need not be equidistant),
/// closed one plane beyond the first and the last contour, and its zero level set extracted
/// with VTK's flying edges. Not smoothed: contour points lie on the surface up to the
/// grid's interpolation (measured: docs/setup.md).
setup::TriangleMesh meshFromContours(const Structure& s, const ContourMeshOptions& opt = {});

/// RMS and maximum distance (mm) from the structure's contour points to the mesh.
struct SurfaceFit {
  double rms_mm = 0, max_mm = 0;
  size_t points = 0;
};
SurfaceFit contourFit(const setup::TriangleMesh& mesh, const Structure& s);

/// A reference mesh file in room coordinates (mm): STL (ASCII or binary), PLY, OBJ or legacy
/// VTK polydata, by extension. Throws PlanningError when it cannot be read, is empty, or is
/// not closed (open edges counted).
/// A binary STL written by writeStlFile(..., captured = true) is a captured live surface: open,
/// its triangles facing the camera, accepted without the closed-body check (*captured = true).
setup::TriangleMesh readMeshFile(const std::string& path, bool* captured = nullptr);
/// Binary STL (mm), atomically; captured: a live surface (its header says so). Throws PlanningError.
void writeStlFile(const std::string& path, const setup::TriangleMesh& mesh, bool captured = false);

}  // namespace tofgate::planning

namespace tofgate::planning {

/// A setup's reference surface in the room (IEC 61217 fixed, mm, origin at the isocentre).
struct Reference {
  setup::TriangleMesh mesh;  ///< room, mm
  bool from_ct = false;      ///< a CT contour: open where the scan ends (the room's Y ends)
  bool captured = false;     ///< a captured live surface (open; its border not used)
  std::string description;   ///< "rtss.dcm: BODY (EXTERNAL), 98 planes -> 301234 vertices"
  StructureSet structures;   ///< the structure set (from_ct), for regions
  setup::PatientPosition position = setup::PatientPosition::HFS;
  Eigen::Vector3d isocentre_lps_mm = Eigen::Vector3d::Zero();
};

/// "FILE.dcm[:ROI]": the structure set's ROI (default: the external contour) mapped to the room
/// by the plan's patient position and isocentre (plan required); any other file: a mesh file
/// already in room coordinates (mm; plan ignored). Throws PlanningError.
Reference loadReference(const std::string& spec, const Plan* plan, const ContourMeshOptions& opt = {});

/// The points (room, mm) of the structure named region of the reference's structure set.
std::vector<Eigen::Vector3d> regionPoints(const Reference& ref, const std::string& region);

/// The reference as the setup registration uses it (issue 33 §3), one rule for the CLI and the
/// workstation: a CT contour's ends (where the scan stops) are border; with a region, only the
/// vertices within region_radius_mm of that structure's contour points take part.
setup::SetupReference setupReference(const Reference& ref, const std::string& region = "",
                                     double region_radius_mm = 30.0);

}  // namespace tofgate::planning
