# make package: a Debian package (CPack DEB) with the binaries, desktop entry, icon, udev rule.
install(FILES tofgate.desktop DESTINATION share/applications)
install(FILES tofgate.svg DESTINATION share/icons/hicolor/scalable/apps)
install(FILES 60-tofgate-cameras.rules DESTINATION lib/udev/rules.d)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/resources/ DESTINATION share/tofgate OPTIONAL)

set(CPACK_GENERATOR "DEB")
set(CPACK_PACKAGE_NAME "tofgate")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_CONTACT "tofgate maintainers <tofgate@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Respiratory surface monitoring and gating from a ToF camera")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The registration's CHOLMOD runs on any BLAS; the optimised serial one makes it 2.6x faster.
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libopenblas0-serial")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
include(CPack)
