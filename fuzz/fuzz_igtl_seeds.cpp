// Writes the seed corpus of fuzz_igtl: streams of the messages igtl-serve sends (TRANSFORM,
// POSITION, STATUS, TDATA, STT_TDATA), made with OpenIGTLink's own classes. Each file starts
// with the chunk-size byte fuzz_igtl reads first.
#include <cstdio>
#include <string>
#include <vector>

#include "tofgate/devices/openigtlink.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  using Bytes = std::vector<std::uint8_t>;
  auto add = [](Bytes& to, const Bytes& m) { to.insert(to.end(), m.begin(), m.end()); };
  tofgate::ToolPose p;
  p.tool = "Probe";
  p.status = tofgate::ToolStatus::Ok;
  p.p_mm = Eigen::Vector3d(10.5, -3.25, 812.0);
  Eigen::Matrix4d m = p.matrix();
  tofgate::TrackerSample s;
  s.t_s = 12.5;
  s.tools = {p};
  tofgate::ToolPose q = p;
  q.tool = "Reference";
  s.tools.push_back(q);
  std::vector<std::pair<std::string, Bytes>> seeds;
  Bytes all{7};
  for (int k = 0; k < 3; ++k) add(all, tofgate::igtlTransformMessage("ProbeToTracker", m, 1.0 + 0.05 * k));
  add(all, tofgate::igtlStatusMessage(1.2));
  add(all, tofgate::igtlTdataMessage(s));
  add(all, tofgate::igtlPositionMessage("ReferenceToTracker", q, 1.3));
  add(all, tofgate::igtlStartTdataMessage(50));
  seeds.push_back({"stream.bin", all});
  Bytes one{96};
  add(one, tofgate::igtlTdataMessage(s));
  seeds.push_back({"tdata.bin", one});
  for (const auto& [name, bytes] : seeds) {
    const std::string path = std::string(argv[1]) + "/" + name;
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) return 1;
    std::fclose(f);
  }
  return 0;
}
