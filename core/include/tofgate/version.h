#pragma once
// The program's version: the release number (CMake's PROJECT_VERSION) and the git commit it
// was built from ("-modified" when tracked files differed from it; "unknown" without git), as
// `tofgate-cli --version`, `tofgate --version` and the About box show it.
#include <string>

namespace tofgate {

const char* versionNumber();  ///< "0.1.0"
const char* gitCommit();      ///< "1a2b3c4d5e6f", "1a2b3c4d5e6f-modified" or "unknown"
std::string versionString();  ///< "0.1.0 (git 1a2b3c4d5e6f)"

}  // namespace tofgate
