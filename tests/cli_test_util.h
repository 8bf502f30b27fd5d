#pragma once
// Test helpers for the tofgate-cli end-to-end tests (test_cli*.cpp): run the real binary
// (TOFGATE_CLI) with its output captured, read its JSON last line, read a CSV it wrote, and
// check a list of bad invocations for their exit codes and one-line errors.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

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

/// The decision lines of a gate stream (monitor's stdout: t_s,roi,value_mm,phase_rad,gate,reason
/// [,pred_mm]), split into their fields; the header, blank lines and the JSON summary skipped.
inline std::vector<std::vector<std::string>> gateStreamLines(const std::string& out) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream is(out);
  std::string line;
  while (std::getline(is, line)) {
    if (line.empty() || line[0] == '#' || line[0] == '{') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    if (!line.empty() && line.back() == ',') f.push_back("");
    rows.push_back(std::move(f));
  }
  return rows;
}

/// A TCP port on 127.0.0.1 free a moment ago (for a server process started next).
inline int freeLoopbackPort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof a);
  socklen_t len = sizeof a;
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &len);
  close(s);
  return ntohs(a.sin_port);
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
