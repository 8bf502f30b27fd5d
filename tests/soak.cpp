// tofgate_soak (issue 16 §5): a long run of the whole live path - a 30 fps camera stream through
// the engine (signals, gating), the recorder (depth16, in segments as sessions are recorded)
// and the gate stream to a loopback client - time-compressed: the frames carry camera time at
// 30 fps and arrive SPEED times faster. Checked, after a warm-up:
//   - resident memory (VmRSS) grows by at most --max-rss-growth-mb (5 MB),
//   - open file descriptors do not grow (same recording state compared),
//   - nothing is lost uncounted: delivered = processed + dropped by the ring; every recording
//     segment holds its recorded frames and recorded + recorder drops = frames it was given;
//     the client received every line the stream sent, and sent + dropped = decisions.
// Prints one line per camera minute and a JSON summary; exit 1 when a bound is broken.
//   tofgate_soak [--minutes M (60)] [--speed X (2)] [--warmup-minutes W (5)]
//                [--segment-minutes S (10)] [--dir DIR] [--max-rss-growth-mb MB (5)]
#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "tofgate/devices/frame_list_source.h"
#include "tofgate/devices/simulated_patient_camera.h"
#include "tofgate/devices/tcp_gate_stream.h"
#include "tofgate/engine/engine.h"
#include "tofgate/recording.h"

namespace {
using namespace tofgate;

double rssMb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("VmRSS:", 0) == 0) return std::strtod(line.c_str() + 6, nullptr) / 1024.0;
  return NAN;
}

int openFds() {
  int n = 0;
  if (DIR* d = ::opendir("/proc/self/fd")) {
    while (dirent* e = ::readdir(d))
      if (e->d_name[0] != '.') ++n;
    ::closedir(d);
    --n;  // the directory being read
  }
  return n;
}

/// Descriptors held, not the recorder's file of the moment: the least of a few samples (a
/// frame's .part file is open for a millisecond; a leak stays in every sample).
int heldFds() {
  int m = openFds();
  for (int i = 0; i < 6; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(3));
    m = std::min(m, openFds());
  }
  return m;
}

double argD(int argc, char** argv, const char* name, double def) {
  for (int i = 1; i + 1 < argc; ++i)
    if (!std::strcmp(argv[i], name)) return std::strtod(argv[i + 1], nullptr);
  return def;
}
std::string argS(int argc, char** argv, const char* name, const std::string& def) {
  for (int i = 1; i + 1 < argc; ++i)
    if (!std::strcmp(argv[i], name)) return argv[i + 1];
  return def;
}

/// A beam-control client on loopback: reads every line of the gate stream.
struct Client {
  int fd = -1;
  std::atomic<std::uint64_t> lines{0};
  std::atomic<bool> stop{false};
  std::thread th;
  bool connectTo(int port) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return false;
    th = std::thread([this] {
      char buf[65536];
      bool line_start = true, comment = false;  // the stream's "#" header is not a decision
      while (!stop) {
        const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
        if (n <= 0) break;
        for (ssize_t i = 0; i < n; ++i) {
          if (line_start) comment = buf[i] == '#';
          line_start = buf[i] == '\n';
          if (line_start && !comment) ++lines;
        }
      }
    });
    return true;
  }
  ~Client() {
    stop = true;
    if (fd >= 0) ::shutdown(fd, SHUT_RDWR);
    if (th.joinable()) th.join();
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

int main(int argc, char** argv) {
  const double minutes = argD(argc, argv, "--minutes", 60);
  const double speed = argD(argc, argv, "--speed", 2);
  const double warmup_min = argD(argc, argv, "--warmup-minutes", std::min(5.0, minutes / 3));
  const double segment_min = argD(argc, argv, "--segment-minutes", std::min(10.0, minutes / 3));
  const double max_growth_mb = argD(argc, argv, "--max-rss-growth-mb", 5);
  const std::string dir = argS(argc, argv, "--dir", "soak_recordings");
  constexpr double kFps = 30;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);

  // 10 s of a regular breather (4 breaths of 2.5 s: the loop joins without a step), SR4000.
  SimulatedPatientConfig sc;
  sc.realtime = false;
  sc.fps = kFps;
  sc.breathing.irregular = false;
  sc.breathing.period_s = 2.5;
  SimulatedPatientCamera cam(sc);
  std::vector<FramePtr> frames;
  for (int k = 0; k < 10 * static_cast<int>(kFps); ++k) frames.push_back(std::make_shared<const Frame>(cam.render(k)));
  const int total = static_cast<int>(std::lround(minutes * 60 * kFps));
  FrameListSource src(frames, total, kFps, true, speed);

  Engine engine;
  engine.setGating({{"abdomen", GateConfig::window(GateMode::AmplitudePercent, 0, 30)}});
  auto stream = std::make_shared<TcpGateStream>(0);
  engine.addGateOutput(stream);
  Client client;
  if (!client.connectTo(stream->port())) {
    std::fprintf(stderr, "soak: cannot connect to the gate stream\n");
    return 1;
  }
  while (stream->clients() < 1) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  if (!engine.start(&src)) {
    std::fprintf(stderr, "soak: engine did not start\n");
    return 1;
  }

  std::printf(
      "soak: %.0f camera minutes at %.0f fps, %.1fx real time, warm-up %.1f min, recording segments of %.1f min\n",
      minutes, kFps, speed, warmup_min, segment_min);
  // rec: frames of the open segment written; queued: waiting in the recorder's queue; wr_max:
  // the segment's slowest frame write (ms); rec_drop: the segment's frames the queue dropped.
  std::printf("%8s %10s %8s %5s %10s %8s %10s %10s %8s %7s %8s %8s\n", "min", "processed", "dropped", "fds", "rss_mb",
              "beam_on", "decisions", "client", "rec", "queued", "wr_max", "rec_drop");
  int segment = 0;
  std::string seg_dir;
  std::uint64_t seg_start_processed = 0;
  std::string problems;
  auto startSegment = [&] {
    seg_dir = dir + "/segment" + std::to_string(segment++);
    std::string err;
    if (!engine.startRecording(seg_dir, &err)) problems += "recording did not start: " + err + "; ";
    seg_start_processed = engine.status().frames_processed;
  };
  std::uint64_t recorded_total = 0, rec_dropped_total = 0;
  auto endSegment = [&] {
    const std::uint64_t given_before = engine.status().frames_processed;
    engine.stopRecording();
    const EngineStatus st = engine.status();
    RecordingReader rec(seg_dir);
    if (rec.size() != st.recorded_frames)
      problems += seg_dir + ": " + std::to_string(rec.size()) + " frames on disk, " +
                  std::to_string(st.recorded_frames) + " counted; ";
    if (!st.recording_error.empty()) problems += seg_dir + ": " + st.recording_error + "; ";
    // Frames the engine processed while recording went to the recorder (one more may be in flight).
    const std::uint64_t given = given_before - seg_start_processed;
    const std::uint64_t accounted = st.recorded_frames + st.recording_dropped_frames;
    if (accounted + 2 < given || accounted > given + 2)
      problems += seg_dir + ": " + std::to_string(given) + " frames given, " + std::to_string(accounted) +
                  " recorded or counted dropped; ";
    recorded_total += st.recorded_frames;
    rec_dropped_total += st.recording_dropped_frames;
    std::filesystem::remove_all(seg_dir);  // a session archived elsewhere: the disk stays bounded
  };
  startSegment();

  double rss_warm = NAN, rss_max = 0, rss_end = NAN;
  int fds_warm = -1, fds_max = 0;
  std::uint64_t beam_on_count = 0, seen = 0;
  const auto t0 = std::chrono::steady_clock::now();
  int next_minute = 1;
  double next_segment = segment_min;
  while (true) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    auto r = engine.latest();
    if (r && !r->frameless) {
      ++seen;
      if (r->beam.on) ++beam_on_count;
    }
    const EngineStatus st = engine.status();
    const double cam_min = st.frames_processed / kFps / 60.0;
    const bool done = st.source.state == SourceState::Finished &&
                      st.frames_processed + st.frames_dropped >= static_cast<std::uint64_t>(total);
    if (cam_min >= next_segment && !done) {
      endSegment();
      startSegment();
      next_segment += segment_min;
    }
    if (cam_min >= next_minute || done) {
      const double rss = rssMb();
      const int fds = heldFds();  // always with a segment open: the same recording state
      if (cam_min >= warmup_min) {
        if (!std::isfinite(rss_warm)) {
          rss_warm = rss;
          fds_warm = fds;
        }
        rss_max = std::max(rss_max, rss);
        fds_max = std::max(fds_max, fds);
        rss_end = rss;
      }
      std::printf(
          "%8.1f %10llu %8llu %5d %10.1f %8.2f %10llu %10llu %8llu %7llu %8.1f %8llu\n", cam_min,
          static_cast<unsigned long long>(st.frames_processed), static_cast<unsigned long long>(st.frames_dropped), fds,
          rss, seen ? static_cast<double>(beam_on_count) / seen : 0.0,
          static_cast<unsigned long long>(st.gate_decisions), static_cast<unsigned long long>(client.lines.load()),
          static_cast<unsigned long long>(st.recorded_frames),
          static_cast<unsigned long long>(st.recording_queued_frames), st.recording_write_ms_max,
          static_cast<unsigned long long>(st.recording_dropped_frames));
      std::fflush(stdout);
      ++next_minute;
    }
    if (done) break;
    if (std::chrono::steady_clock::now() - t0 > std::chrono::duration<double>(minutes * 60 / speed * 3 + 120)) {
      problems += "the run took 3x longer than planned; ";
      break;
    }
  }
  endSegment();
  const EngineStatus st = engine.status();
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  engine.stop();
  // The stream's lines: sent + dropped (a slow client) = decisions; the client got what was sent.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const std::uint64_t sent = stream->linesSent(), sdrop = stream->linesDropped(), got = client.lines.load();
  if (st.frames_processed + st.frames_dropped != st.source.frames_delivered)
    problems += std::to_string(st.source.frames_delivered) + " frames delivered, " +
                std::to_string(st.frames_processed) + " processed + " + std::to_string(st.frames_dropped) +
                " dropped; ";
  if (got != sent)
    problems += "client received " + std::to_string(got) + " of " + std::to_string(sent) + " lines sent; ";
  if (sent + sdrop < st.gate_decisions)
    problems += std::to_string(st.gate_decisions) + " decisions, " + std::to_string(sent) + " lines sent + " +
                std::to_string(sdrop) + " dropped; ";
  const double growth = rss_max - rss_warm;
  if (!(growth <= max_growth_mb)) problems += "RSS grew " + std::to_string(growth) + " MB after the warm-up; ";
  if (fds_max > fds_warm)
    problems += "open files grew from " + std::to_string(fds_warm) + " to " + std::to_string(fds_max) + "; ";
  if (beam_on_count == 0) problems += "the beam never opened; ";
  std::printf(
      "{\"soak\":\"engine\",\"camera_minutes\":%.1f,\"wall_s\":%.1f,\"frames_delivered\":%llu,\"processed\":%llu,"
      "\"ring_dropped\":%llu,\"recorded\":%llu,\"recording_dropped\":%llu,\"segments\":%d,\"decisions\":%llu,"
      "\"lines_sent\":%llu,\"lines_dropped\":%llu,\"client_lines\":%llu,\"rss_warm_mb\":%.2f,\"rss_max_mb\":%.2f,"
      "\"rss_end_mb\":%.2f,\"rss_growth_mb\":%.2f,\"fds_warm\":%d,\"fds_max\":%d,\"ok\":%s}\n",
      st.frames_processed / kFps / 60.0, wall_s, static_cast<unsigned long long>(st.source.frames_delivered),
      static_cast<unsigned long long>(st.frames_processed), static_cast<unsigned long long>(st.frames_dropped),
      static_cast<unsigned long long>(recorded_total), static_cast<unsigned long long>(rec_dropped_total), segment,
      static_cast<unsigned long long>(st.gate_decisions), static_cast<unsigned long long>(sent),
      static_cast<unsigned long long>(sdrop), static_cast<unsigned long long>(got), rss_warm, rss_max, rss_end, growth,
      fds_warm, fds_max, problems.empty() ? "true" : "false");
  if (!problems.empty()) {
    std::fprintf(stderr, "soak: FAILED: %s\n", problems.c_str());
    return 1;
  }
  std::filesystem::remove_all(dir);
  return 0;
}
