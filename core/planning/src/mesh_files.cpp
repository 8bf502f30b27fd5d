// Reference meshes from files (issue 33 §1): STL, PLY, OBJ and legacy VTK polydata through
// VTK's readers; binary STL written here.
#include <vtkCellArray.h>
#include <vtkCleanPolyData.h>
#include <vtkOBJReader.h>
#include <vtkPLYReader.h>
#include <vtkPolyData.h>
#include <vtkPolyDataReader.h>
#include <vtkSTLReader.h>
#include <vtkSmartPointer.h>
#include <vtkTriangleFilter.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "tofgate/fs_util.h"
#include "tofgate/planning/dicom_rt.h"
#include "vtk_mesh.h"

namespace tofgate::planning {

namespace {
// A binary STL's 80-byte header naming a captured live surface: open by nature (the camera sees
// one side), so the closed-body check does not apply and its border is not used.
constexpr char kCapturedHeader[] = "tofgate captured surface (open), mm";

bool capturedStl(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return false;
  char head[sizeof kCapturedHeader - 1] = {};
  const bool ok = std::fread(head, 1, sizeof head, f) == sizeof head;
  std::fclose(f);
  return ok && std::memcmp(head, kCapturedHeader, sizeof head) == 0;
}
}  // namespace

setup::TriangleMesh readMeshFile(const std::string& path, bool* captured) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) throw PlanningError(path + ": no such file");
  std::string ext = fs::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  vtkSmartPointer<vtkAlgorithm> reader;
  if (ext == ".stl") {
    auto r = vtkSmartPointer<vtkSTLReader>::New();
    r->SetFileName(path.c_str());
    r->MergingOn();
    reader = r;
  } else if (ext == ".ply") {
    auto r = vtkSmartPointer<vtkPLYReader>::New();
    r->SetFileName(path.c_str());
    reader = r;
  } else if (ext == ".obj") {
    auto r = vtkSmartPointer<vtkOBJReader>::New();
    r->SetFileName(path.c_str());
    reader = r;
  } else if (ext == ".vtk") {
    auto r = vtkSmartPointer<vtkPolyDataReader>::New();
    r->SetFileName(path.c_str());
    reader = r;
  } else {
    throw PlanningError(path + ": not a mesh file tofgate reads (.stl, .ply, .obj, .vtk)");
  }
  vtkObject::GlobalWarningDisplayOff();
  auto tri = vtkSmartPointer<vtkTriangleFilter>::New();
  tri->SetInputConnection(reader->GetOutputPort());
  tri->PassVertsOff();
  tri->PassLinesOff();
  auto clean = vtkSmartPointer<vtkCleanPolyData>::New();  // merges coincident points
  clean->SetInputConnection(tri->GetOutputPort());
  clean->PointMergingOn();
  clean->SetTolerance(0.0);
  clean->Update();
  setup::TriangleMesh m = detail::meshOf(clean->GetOutput(), path);
  if (m.empty()) throw PlanningError(path + ": no triangles (empty, or not a " + ext.substr(1) + " file)");
  const bool is_captured = ext == ".stl" && capturedStl(path);
  if (captured) *captured = is_captured;
  if (is_captured) return m;  // its triangles face the camera as written
  const size_t open = m.openEdgeCount();
  if (open > 0)
    throw PlanningError(path + ": the mesh is not closed (" + std::to_string(open) +
                        " edges not shared by exactly two triangles): a reference surface must be a closed body");
  m.orientOutward();
  return m;
}

void writeStlFile(const std::string& path, const setup::TriangleMesh& mesh, bool captured) {
  std::string b(80, '\0');
  const char head[] = "tofgate reference surface, mm";
  if (captured) std::memcpy(&b[0], kCapturedHeader, sizeof kCapturedHeader - 1);
  else std::memcpy(&b[0], head, sizeof head - 1);
  const auto n = static_cast<std::uint32_t>(mesh.triangles.size());
  b.append(reinterpret_cast<const char*>(&n), 4);
  auto put = [&](const Eigen::Vector3d& v) {
    const float f[3] = {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
    b.append(reinterpret_cast<const char*>(f), 12);
  };
  for (auto& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]], c1 = mesh.vertices[t[1]], c2 = mesh.vertices[t[2]];
    Eigen::Vector3d nn = (c1 - a).cross(c2 - a);
    if (nn.norm() > 0) nn.normalize();
    put(nn);
    put(a);
    put(c1);
    put(c2);
    b.append(2, '\0');
  }
  std::string err;
  if (!writeFileAtomic(path, b, &err)) throw PlanningError(path + ": " + err);
}

}  // namespace tofgate::planning
