#pragma once
// The treatment room's frame (DESIGN.md "Room and plan"): IEC 61217 *fixed* system, origin at
// the plan's isocentre, millimetres. X: to the right of an observer at the foot of the couch
// facing the gantry; Y: horizontal, towards the gantry; Z: vertical, up. DICOM patient
// coordinates are LPS (x towards the patient's left, y posterior, z superior, mm); the patient
// position of the plan (HFS, HFP, FFS, FFP, HFDL, HFDR, FFDL, FFDR) says how the patient lies
// in the room. For head first supine: X = x - iso_x, Y = z - iso_z, Z = -(y - iso_y).
//
// A pose in the room is reported as six numbers (setup.json, the deviation channels):
// translation lat/long/vert = X/Y/Z (mm) and rotations pitch/roll/yaw about X/Y/Z (degrees,
// right-handed), composed R = Rz(yaw) * Ry(roll) * Rx(pitch) (pitch applied first). IEC 61217
// names the couch's own rotations the same way: pitch about the lateral axis, roll about the
// longitudinal axis, yaw (couch rotation) about the vertical axis.
#include <Eigen/Geometry>
#include <optional>
#include <string>

namespace tofgate::setup {

enum class PatientPosition { HFS, HFP, FFS, FFP, HFDL, HFDR, FFDL, FFDR };

/// "HFS" etc. (DICOM's Patient Position defined terms); nullopt for anything else.
std::optional<PatientPosition> parsePatientPosition(const std::string& s);
const char* toString(PatientPosition p);
/// "head first supine" etc.
const char* describe(PatientPosition p);

/// room_from_patient (mm): DICOM LPS patient coordinates into the IEC 61217 fixed frame with
/// the isocentre (LPS, mm) at the origin. A proper rotation for every position.
Eigen::Isometry3d roomFromPatient(PatientPosition p, const Eigen::Vector3d& isocentre_lps_mm);

/// Six numbers of a rigid pose in the room (see the header comment).
struct Pose6 {
  double lat_mm = 0, long_mm = 0, vert_mm = 0;
  double pitch_deg = 0, roll_deg = 0, yaw_deg = 0;
};
Pose6 toPose6(const Eigen::Isometry3d& T_mm);
Eigen::Isometry3d fromPose6(const Pose6& p);
/// The rotation angle of T's rotation part (degrees, 0..180).
double rotationAngleDeg(const Eigen::Isometry3d& T);

/// The therapist's reading of a couch correction, one line per axis with its direction in the
/// room ("lat  -4.2 mm: couch towards -X (observer's left facing the gantry)"). Rotations below
/// 0.05 degrees and translations below 0.05 mm read "0.0".
std::string couchCorrectionText(const Pose6& couch);

}  // namespace tofgate::setup
