# tofgate_planning: DICOM RT (DCMTK's dcmdata) and reference meshes (VTK: flying edges and the
# STL/PLY/OBJ/VTK readers) for patient setup. DCMTK and VTK stay inside this library's .cpp
# files; its header is free of both, and tofgate_core (room frame, setup registration,
# room.json/setup.json) links neither.
find_package(DCMTK REQUIRED CONFIG)
find_package(VTK REQUIRED COMPONENTS CommonCore CommonDataModel FiltersCore IOGeometry IOPLY IOLegacy)
add_library(tofgate_planning STATIC src/dicom_rt.cpp src/contour_mesh.cpp src/mesh_files.cpp src/reference.cpp
  src/setup_session.cpp)
target_include_directories(tofgate_planning PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(tofgate_planning SYSTEM PRIVATE ${DCMTK_INCLUDE_DIRS})
target_link_libraries(tofgate_planning PUBLIC tofgate_core PRIVATE DCMTK::dcmdata DCMTK::oflog DCMTK::ofstd
  VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore VTK::IOGeometry VTK::IOPLY VTK::IOLegacy)
target_compile_options(tofgate_planning PRIVATE ${TOFGATE_WARNINGS})
