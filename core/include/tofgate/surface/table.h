#pragma once
// Table plane and patient segmentation (seed paper 000: "it is possible to identify the patient
// table with the absence of a patient. Once the best fitting plane corresponding to the patient
// table is known, a patient lying on the table can be segmented").
//
// Table choice among detected planes: planes that lie more than behind_m beyond a parallel
// plane with at least a tenth of their support are dropped (the floor seen past the table
// edge, 0.7-0.9 m below a patient table); the largest remaining plane sets the orientation,
// and the table is the farthest remaining plane parallel to it: anything lying on the table
// (a patient's flat chest, a box) is nearer the camera. With a patient on the table the table
// is the strips left and right of the patient, merged into one plane by the detector.
#include <cstdint>
#include <optional>
#include <vector>

#include "tofgate/frame.h"
#include "tofgate/surface/plane_detection.h"

namespace tofgate {

struct TableDetectionParams {
  double parallel_deg = 10.0;
  double behind_m = 0.45;
  double min_fraction = 0.02;  ///< of the frame's valid pixels
};

/// Index of the table among planes (and sets its is_table), or -1.
int chooseTable(std::vector<DetectedPlane>& planes, size_t valid_pixels, const TableDetectionParams& p = {});

/// Averages per-frame table estimates into one locked plane (calibration from an empty-table
/// recording, or the first frames of a session). Robust to frames where something else won
/// (a flat chest patch when the table strips were missed): the result is the mean of the
/// largest set of estimates that agree with each other (normals within 3 degrees, offsets within
/// 3 cm), and count() is the size of that set.
class TableEstimator {
 public:
  void add(const Plane& p);
  size_t count() const;
  size_t total() const { return est_.size(); }
  std::optional<Plane> mean() const;
  void reset() { est_.clear(); }

 private:
  size_t bestCluster(std::vector<size_t>* members) const;
  std::vector<Plane> est_;  ///< at most 200 kept
};

struct PatientSegmentationParams {
  double min_height_mm = 30.0;   ///< above the table
  double max_height_mm = 600.0;  ///< anything higher is not the patient (a gantry, a hand)
  double max_depth_jump_mm = 40.0;
  int min_points = 200;
};

struct PatientMask {
  std::vector<std::uint8_t> mask;  ///< 1 = patient
  size_t count = 0;
  int row_min = 0, row_max = -1, col_min = 0, col_max = -1;
  bool empty() const { return count == 0; }
};

/// The connected set of valid points above the table by more than min_height_mm (largest
/// 4-connected component, depth-continuous).
PatientMask segmentPatient(const Frame& f, const Plane& table, const PatientSegmentationParams& p = {});

}  // namespace tofgate
