# Builds the man pages into OUT_DIR (gzip -9n, as Debian installs them): tofgate.1 from its
# source, tofgate-cli.1 from its template with the command list the program itself prints
# (tofgate-cli --help-all, CLI11's help from the declarations), so the page and the program cannot disagree.
# Usage: cmake -DCLI=<tofgate-cli> -DMAN_DIR=<packaging/man> -DOUT_DIR=<dir> -DVERSION=<x.y.z> -P make_man_pages.cmake
execute_process(COMMAND ${CLI} --help-all OUTPUT_VARIABLE usage RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${CLI} --help-all failed (${rc})")
endif()
# roff: a backslash is \e, a line may not start with a control character, a minus is \-.
string(REPLACE "\\" "\\e" usage "${usage}")
string(REPLACE "-" "\\-" usage "${usage}")
string(REGEX REPLACE "(^|\n)([.'])" "\\1\\\\&\\2" usage "${usage}")
string(REGEX REPLACE "\n$" "" usage "${usage}")
set(USAGE "${usage}")
file(MAKE_DIRECTORY ${OUT_DIR})
configure_file(${MAN_DIR}/tofgate-cli.1.in ${OUT_DIR}/tofgate-cli.1 @ONLY)
configure_file(${MAN_DIR}/tofgate.1 ${OUT_DIR}/tofgate.1 @ONLY)
foreach(page tofgate.1 tofgate-cli.1)
  execute_process(COMMAND gzip -9n -c ${OUT_DIR}/${page} OUTPUT_FILE ${OUT_DIR}/${page}.gz RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "gzip ${page} failed")
  endif()
endforeach()
