#pragma once
// PLUS toolkit sequence metafiles (.igs.mha / .mha without image data; DESIGN.md "Tracker
// recording"): a MetaImage text header (ObjectType = Image, NDims = 3, DimSize = 0 0 N,
// Kinds = domain domain list), then per frame Seq_FrameNNNN_<Tool>ToTrackerTransform (16
// numbers, row-major 4x4, mm), ..._<Tool>ToTrackerTransformStatus (OK, MISSING, ...),
// ..._Timestamp (s), and ElementDataFile = LOCAL. Only ...ToTracker transforms are read (a
// ProbeToReference is another frame).
#include <string>

#include "tofgate/tracker/tracker_sample.h"

namespace tofgate {

/// Throws TrackerFormatError: not a metafile, a frame without Timestamp, a transform that is
/// not 16 numbers, fewer frames than DimSize says (a truncated file), frames out of order.
TrackerRecording parsePlusSequence(const std::string& text, const std::string& name);
TrackerRecording readPlusSequence(const std::string& path);
std::string serializePlusSequence(const TrackerRecording& rec);
/// Atomically (path.part, fsync, rename).
void writePlusSequence(const std::string& path, const TrackerRecording& rec);

}  // namespace tofgate
