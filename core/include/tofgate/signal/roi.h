#pragma once
// Regions of interest in image coordinates (pixels of the organized frame; x = column,
// y = row, pixel centres at integer + 0.5). A rectangle is a 4-vertex polygon flagged rect.
// JSON form (the --rois file and the GUI's settings):
//   {"rois": [{"name": "thorax", "type": "rect", "x": 10, "y": 0, "w": 80, "h": 72},
//             {"name": "liver", "type": "polygon", "points": [[x, y], ...], "color": "#ff8800"}]}
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "tofgate/json.h"
#include "tofgate/surface/table.h"

namespace tofgate {

enum class HeadDirection { Up, Down, Left, Right };  ///< where the head is in the image
bool parseHeadDirection(const std::string& s, HeadDirection* out);
const char* toString(HeadDirection h);

struct Roi {
  std::string name;
  std::vector<Eigen::Vector2d> polygon;  ///< image coordinates, pixels
  bool is_rect = false;
  std::uint32_t color_rgb = 0x1f77b4;
  static Roi rect(const std::string& name, double x, double y, double w, double h);
  /// Inside test for a pixel centre (even-odd rule).
  bool contains(double x, double y) const;
  /// Pixel mask for a width x height frame.
  std::vector<std::uint8_t> rasterize(int width, int height) const;
};

/// Default colours: thorax orange, abdomen blue, then the tab10 palette.
std::uint32_t defaultRoiColor(const std::string& name, size_t index);

Json roisToJson(const std::vector<Roi>& rois);
/// Throws JsonError with a clear message on malformed input.
std::vector<Roi> roisFromJson(const Json& j);
std::vector<Roi> loadRoisFile(const std::string& path);

/// The paper's initial segmentation: the visible patient divided into two equal halves along
/// the body axis; thorax on the head side. Each half stops guard_fraction of the patient's
/// length short of the split: the ribcage/abdomen transition, where both motions mix, belongs
/// to neither (crosstalk < 0.5 % instead of ~2 % with a bare split).
std::vector<Roi> initialRois(const PatientMask& patient, HeadDirection head, double guard_fraction = 0.04);

}  // namespace tofgate
