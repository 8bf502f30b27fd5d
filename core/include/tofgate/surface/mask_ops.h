#pragma once
// Binary masks over organized frames (width*height bytes: 1 = in, 0 = out, nothing else).
#include <cstdint>
#include <vector>

#include "tofgate/frame.h"

namespace tofgate {

/// Erosion by a (2r+1)^2 square; pixels outside the image count as 0. O(width*height).
void erodeMask(const std::vector<std::uint8_t>& in, int width, int height, int r, std::vector<std::uint8_t>& out,
               std::vector<std::uint8_t>& scratch);

/// 1 where the frame's point is valid.
std::vector<std::uint8_t> validMask(const Frame& f);

/// 1 for valid pixels within r pixels (square neighbourhood) of an invalid pixel or the image
/// edge: a cloud's border ring.
std::vector<std::uint8_t> borderMask(const Frame& f, int r);

}  // namespace tofgate
