#pragma once
// core/planning/src's private VTK glue: a triangulated vtkPolyData as a TriangleMesh (the
// contour surface and the mesh files both end in it).
#include <vtkCellArray.h>
#include <vtkPolyData.h>

#include <cmath>
#include <string>

#include "tofgate/planning/dicom_rt.h"

namespace tofgate::planning::detail {

/// The points (mm) and the non-degenerate triangles of pd; a non-finite vertex is refused with
/// `what` (the file or ROI) in the error.
inline setup::TriangleMesh meshOf(vtkPolyData* pd, const std::string& what) {
  setup::TriangleMesh m;
  m.vertices.reserve(static_cast<size_t>(pd->GetNumberOfPoints()));
  for (vtkIdType i = 0; i < pd->GetNumberOfPoints(); ++i) {
    double p[3];
    pd->GetPoint(i, p);
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw PlanningError(what + ": vertex " + std::to_string(i) + " is not a finite number");
    m.vertices.emplace_back(p[0], p[1], p[2]);
  }
  vtkCellArray* polys = pd->GetPolys();
  if (!polys) return m;
  polys->InitTraversal();
  vtkIdType npts;
  const vtkIdType* ids;
  while (polys->GetNextCell(npts, ids))
    if (npts == 3 && ids[0] != ids[1] && ids[1] != ids[2] && ids[0] != ids[2])
      m.triangles.push_back({static_cast<int>(ids[0]), static_cast<int>(ids[1]), static_cast<int>(ids[2])});
  return m;
}

}  // namespace tofgate::planning::detail
