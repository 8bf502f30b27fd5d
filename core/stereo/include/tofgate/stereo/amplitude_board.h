#pragma once
// The chessboard in a ToF frame's amplitude image (room calibration, issue 33 §2): the
// amplitude scaled to 8 bits between its 1st and 99th percentile over the valid pixels,
// upsampled (bilinear) so that the detector sees squares of at least ~20 px, then detectBoard.
// Corners come back in the frame's pixel coordinates (pixel centres at integers).
#include "tofgate/frame.h"
#include "tofgate/stereo/stereo_calibration.h"

namespace tofgate::stereo {

/// The amplitude as an 8-bit image, upsampled by `scale` (1..8).
GreyImage amplitudeImage(const Frame& f, int scale);
/// detectBoard on amplitudeImage(f, scale); corners mapped back to f's pixels.
BoardDetection detectBoardInAmplitude(const Frame& f, const BoardSpec& board, int scale = 4);

}  // namespace tofgate::stereo
