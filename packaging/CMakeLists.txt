# make package: a release Debian package (CPack DEB): stripped binaries, their debug symbols in
# a separate -dbgsym package (.ddeb), man pages, the desktop entry, icon and udev rule, the
# copyright and changelog Debian requires, Depends from dpkg-shlibdeps. scripts/package_test.sh
# (ctest: package_install) builds it, runs lintian and runs the programs from an extracted root.
install(FILES tofgate.desktop DESTINATION share/applications)
install(FILES tofgate.svg DESTINATION share/icons/hicolor/scalable/apps)
install(FILES 60-tofgate-cameras.rules DESTINATION lib/udev/rules.d)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/resources/ DESTINATION share/tofgate OPTIONAL)
install(FILES copyright DESTINATION share/doc/tofgate)

# Man pages and the changelog, compressed as Debian installs them (gzip -9n: no name, no time).
set(TOFGATE_MAN_DIR ${CMAKE_CURRENT_BINARY_DIR}/man)
add_custom_command(
  OUTPUT ${TOFGATE_MAN_DIR}/tofgate.1.gz ${TOFGATE_MAN_DIR}/tofgate-cli.1.gz
  COMMAND ${CMAKE_COMMAND} -DCLI=$<TARGET_FILE:tofgate-cli> -DMAN_DIR=${CMAKE_CURRENT_SOURCE_DIR}/man
          -DOUT_DIR=${TOFGATE_MAN_DIR} -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/make_man_pages.cmake
  DEPENDS tofgate-cli ${CMAKE_CURRENT_SOURCE_DIR}/man/tofgate.1 ${CMAKE_CURRENT_SOURCE_DIR}/man/tofgate-cli.1.in
          ${CMAKE_SOURCE_DIR}/cmake/make_man_pages.cmake
  COMMENT "man pages")
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz
  COMMAND gzip -9n -c ${CMAKE_CURRENT_SOURCE_DIR}/changelog > ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/changelog)
add_custom_target(tofgate_package_docs ALL DEPENDS ${TOFGATE_MAN_DIR}/tofgate.1.gz ${TOFGATE_MAN_DIR}/tofgate-cli.1.gz
                                                   ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz)
install(FILES ${TOFGATE_MAN_DIR}/tofgate-cli.1.gz DESTINATION share/man/man1)
if(TOFGATE_BUILD_GUI)
  install(FILES ${TOFGATE_MAN_DIR}/tofgate.1.gz DESTINATION share/man/man1)
endif()
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/changelog.gz DESTINATION share/doc/tofgate)

set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "tofgate")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_CONTACT "tofgate maintainers <maintainers@tofgate.example.org>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "respiratory surface monitoring and gating from a ToF camera")
set(CPACK_PACKAGE_DESCRIPTION
    "tofgate turns the surface of the chest and abdomen seen by a time-of-flight\n"
    "camera above the patient table into several respiratory signals at once (one\n"
    "per region of interest), gates the beam on them and registers inhale and\n"
    "exhale surfaces with non-rigid ICP. The package has the operator workstation\n"
    "(tofgate) and the command line (tofgate-cli), which also runs the live engine\n"
    "and gating headless.")
string(REPLACE ";" "" CPACK_PACKAGE_DESCRIPTION "${CPACK_PACKAGE_DESCRIPTION}")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The registration's CHOLMOD runs on any BLAS; the optimised serial one makes it 2.6x faster.
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libopenblas0-serial")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
# Not CPACK_STRIP_FILES: the debuginfo step needs the unstripped files; it splits the symbols into
# tofgate-dbgsym (/usr/lib/debug/.build-id/...) and strips the binaries itself (--strip-unneeded).
set(CPACK_STRIP_FILES OFF)
set(CPACK_DEBIAN_DEBUGINFO_PACKAGE ON)
# gzip: xz took 2.5 min over the 200 MB of debug symbols, gzip a few seconds.
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)
include(CPack)

if(TOFGATE_BUILD_TESTS AND TOFGATE_BUILD_GUI)
  add_test(NAME package_install COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/package_test.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(package_install PROPERTIES TIMEOUT 900)
endif()
