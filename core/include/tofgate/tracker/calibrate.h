#pragma once
// ToF-tracker calibration (issue 14 §6).
//
// Spatial: the ToF amplitude image shows each marker's printed sheet (a white disc around the
// facet's base XPoint, several times brighter than skin). detectMarkerSheets() finds the
// sheets (amplitude > 2.5 x the median of its 15 x 15 neighbourhood, 4-connected blobs of 6-300
// pixels), takes the centroid of its coverage (each pixel, the core's and the ring around it,
// weighted by the fraction of it on the sheet, (A / background - 1) / (contrast - 1): shading
// does not pull it), and its 3-D point where that sub-pixel ray meets the
// plane fitted to the blob's points (the sheet is flat; the fit averages the depth noise).
// The sheets carry no identity in the ToF image: the first pairing is geometric (the triangle
// of three tracker markers whose side lengths match three sheets within 8 mm, then every
// marker within 8 mm under that transform); later frames pair by nearest neighbour under the
// current estimate. Horn's closed form on every pair of every frame gives camera_from_tracker;
// FRE is the RMS residual, TRE the RMS error of each marker predicted by the transform fitted
// without it (leave-one-marker-out).
//
// Temporal: the lag (camera time = tracker time + lag) maximises the correlation between a
// marker's trajectory along its main motion direction (its first principal axis: breathing is
// nearly one-dimensional) and the ROI signal it follows best (the one beneath it) - first on a
// 10 ms grid within +-2 s of the streams' start-time difference, then refined to 0.1 ms by
// golden-section search, the ROI signal interpolated linearly at each tracker sample's camera
// time (sub-frame; each tracker sample counts once). Then jointly over the markers (without the
// ROIs beneath them: those within 0.02 of the best |r|; with them: every marker well inside an
// ROI with |r| >= 0.5) by least squares, x_m = a_m + b_m s(t + lag): the lag maximising
// sum_m var(x_m) r_m^2, with its precision sigma_s from the fit's Fisher information. r >= 0.9
// required of the best marker. calibrate runs it twice: first each marker against the signal
// it follows best (coarse), then - with the spatial calibration - against the ROI beneath it,
// away from the ROI's borders. PLUS's temporal calibration refuses motion below 8 mm; this needs
// none of its filtering and works on 2 mm peak-to-peak breathing, where the tracker's noise
// limits it: sigma about 4 ms for 60 s with six markers (docs/tracker.md, per seed).
#include <string>
#include <vector>

#include <Eigen/Geometry>

#include "tofgate/frame.h"
#include "tofgate/signal/roi.h"
#include "tofgate/tracker/tracker_calibration.h"
#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

struct SheetDetection {
  Eigen::Vector3d p_m;  ///< camera frame
  double u = 0, v = 0;  ///< sub-pixel centroid
  int pixels = 0;
};
std::vector<SheetDetection> detectMarkerSheets(const Frame& f);

struct ToolTrace {
  std::string tool;
  std::vector<double> t_s;  ///< tracker clock
  std::vector<Eigen::Vector3d> p_mm;
};
/// OK samples per tool (the reference and tools seen in fewer than 10 samples are left out).
std::vector<ToolTrace> toolTraces(const TrackerRecording& rec);

struct LagEstimate {
  double lag_s = 0;
  /// Its precision, 1 sigma (s): the Fisher information of the markers' least-squares fit
  /// (tracker noise; the ROI signal taken as exact). Shallow breathing needs a longer capture.
  double sigma_s = NAN;
  double r = 0;  ///< correlation at the lag (|r|)
  int markers = 0;
  bool ok = false;
  std::string why;
};
/// signals: ROI signals (camera times t, mm; NaN = no value). roi_of_trace (per trace: the
/// index of the signal of the ROI beneath the marker, -1 = beneath none or near a border):
/// each marker is timed against its ROI; without it, against the signal it follows best (a
/// first estimate: a marker may follow the other region's signal, shifted by the phase
/// difference between thorax and abdomen, nearly as well).
LagEstimate estimateLag(const std::vector<ToolTrace>& traces, const std::vector<double>& t_camera_s,
                        const std::vector<std::vector<double>>& signals_mm,
                        const std::vector<int>* roi_of_trace = nullptr);
/// The ROI beneath each trace's mean position (camera_from_tracker, the image's intrinsics):
/// the index into rois, or -1 when the marker is within margin_px of an ROI's border or outside.
std::vector<int> roisBeneath(const std::vector<ToolTrace>& traces, const Eigen::Isometry3d& camera_from_tracker,
                             const CameraIntrinsics& K, const std::vector<Roi>& rois, double margin_px = 6.0);

struct SpatialEstimate {
  Eigen::Isometry3d camera_from_tracker = Eigen::Isometry3d::Identity();
  double fre_mm = 0, tre_mm = 0;
  int markers_used = 0;
  size_t pairs = 0;
  bool ok = false;
  std::string why;
};
/// frames: ToF frames with their camera times; the tracker is synchronised with lag_s.
SpatialEstimate estimateCameraFromTracker(const std::vector<const Frame*>& frames,
                                          const std::vector<double>& t_camera_s, const TrackerRecording& rec,
                                          double lag_s);

}  // namespace tofgate
