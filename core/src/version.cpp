#include "tofgate/version.h"

#include "tofgate/git_commit.h"  // generated in the build tree (cmake/write_git_commit.cmake)

namespace tofgate {

const char* versionNumber() { return TOFGATE_VERSION; }
const char* gitCommit() { return TOFGATE_GIT_COMMIT; }
std::string versionString() { return std::string(TOFGATE_VERSION) + " (git " + TOFGATE_GIT_COMMIT + ")"; }

}  // namespace tofgate
