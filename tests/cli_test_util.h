#pragma once
// Test helpers for the tofgate-cli end-to-end tests (test_cli*.cpp): run the real binary
// (TOFGATE_CLI) with its output captured, read its JSON last line, read a CSV it wrote, and
// check a list of bad invocations for their exit codes and one-line errors.
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"

namespace tofgate::clitest {

struct Result {
  int code = -1;
  std::string out, err;
  Json last() const {
    std::istringstream is(out);
    std::string line, last_line;
    while (std::getline(is, line))
      if (!line.empty()) last_line = line;
    return Json::parse(last_line);
  }
};

inline Result cli(const std::string& args) {
  const std::string dir = test::freshDir("io");
  const std::string cmd = std::string(TOFGATE_CLI) + " " + args + " >" + dir + "/out 2>" + dir + "/err";
  Result r;
  const int st = std::system(cmd.c_str());
  r.code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  std::string e;
  readWholeFile(dir + "/out", r.out, &e);
  readWholeFile(dir + "/err", r.err, &e);
  return r;
}

inline std::vector<std::vector<std::string>> readCsv(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> cells;
    std::string c;
    std::istringstream ls(line);
    while (std::getline(ls, c, ',')) cells.push_back(c);
    if (!line.empty() && line.back() == ',') cells.push_back("");
    rows.push_back(cells);
  }
  return rows;
}

struct ErrorCase {
  std::string args;
  int code;
  std::string needle;  ///< must appear in the one-line error
};

/// Each command fails with its exit code and an error naming the problem.
template <typename Cases>
void expectErrors(const Cases& cases) {
  for (auto& c : cases) {
    Result r = cli(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.needle), std::string::npos) << c.args << "\n" << r.err;
  }
}

}  // namespace tofgate::clitest
