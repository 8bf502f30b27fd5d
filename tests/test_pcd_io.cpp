// PCD reading/writing (issue 2 §2): round trips in all encodings, the real PCL clouds, and
// corrupt or truncated input that must end in a PcdError naming the file, never a crash.
#include <cstring>
#include <fstream>
#include <random>

#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/lzf.h"
#include "tofgate/pcd_io.h"

namespace tofgate {
namespace {

Frame randomFrame(int w, int h, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  Frame f(w, h);
  f.index = 42;
  f.timestamp_s = 12.345678901;
  f.intrinsics = CameraIntrinsics{220.5, 231.25, 87.5, 71.5};
  f.amplitude_kind = AmplitudeKind::Tof;
  for (size_t i = 0; i < f.size(); ++i) {
    if (rng() % 7 == 0) continue;  // NaN pixel
    f.points[i] = Point3f{u(rng), u(rng), 1.0f + u(rng)};
    f.amplitude[i] = 1000.f * (1.f + u(rng));
  }
  // A repetitive block, so that LZF back references are exercised.
  for (int k = 0; k < w * 3 && k < static_cast<int>(f.size()); ++k) f.points[k] = Point3f{0.5f, 0.25f, 1.0f};
  return f;
}

void expectSameFrame(const Frame& a, const Frame& b, float tol) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.points[i].valid(), b.points[i].valid()) << "pixel " << i;
    if (!a.points[i].valid()) continue;
    ASSERT_NEAR(a.points[i].x, b.points[i].x, tol);
    ASSERT_NEAR(a.points[i].y, b.points[i].y, tol);
    ASSERT_NEAR(a.points[i].z, b.points[i].z, tol);
    ASSERT_NEAR(a.amplitude[i], b.amplitude[i], tol * 1000);
  }
}

TEST(Lzf, RoundTripRandomAndRepetitive) {
  std::mt19937 rng(3);
  for (size_t n : {0, 1, 2, 3, 31, 32, 33, 1000, 70000}) {
    for (int kind = 0; kind < 3; ++kind) {
      std::vector<std::uint8_t> in(n);
      for (size_t i = 0; i < n; ++i)
        in[i] = kind == 0 ? rng() & 0xff : kind == 1 ? static_cast<std::uint8_t>(i % 7) : 0;
      std::string c = lzf::compress(in.data(), n);
      std::vector<std::uint8_t> out(n);
      ASSERT_TRUE(lzf::decompress(reinterpret_cast<const std::uint8_t*>(c.data()), c.size(), out.data(), n))
          << n << " " << kind;
      EXPECT_EQ(in, out);
      if (kind == 2 && n > 1000) {
        EXPECT_LT(c.size(), n / 20);  // really compresses
      }
    }
  }
}

TEST(Lzf, MalformedInputIsRejected) {
  std::vector<std::uint8_t> out(100);
  const std::uint8_t backref_before_start[] = {0x20, 0x05};
  EXPECT_FALSE(lzf::decompress(backref_before_start, 2, out.data(), out.size()));
  const std::uint8_t literal_past_end[] = {0x1f, 1, 2};
  EXPECT_FALSE(lzf::decompress(literal_past_end, 3, out.data(), out.size()));
}

class PcdRoundTrip : public ::testing::TestWithParam<PcdEncoding> {};

TEST_P(PcdRoundTrip, FrameSurvivesEncoding) {
  Frame f = randomFrame(37, 23, 7);
  const std::string dir = test::freshDir("pcd");
  const std::string path = dir + "/f.pcd";
  writePcd(path, f, GetParam());
  Frame g = readPcd(path);
  expectSameFrame(f, g, GetParam() == PcdEncoding::Ascii ? 1e-6f : 0.0f);
  EXPECT_EQ(g.amplitude_kind, AmplitudeKind::Tof);
  EXPECT_EQ(g.index, 42);
  EXPECT_NEAR(g.timestamp_s, 12.345678901, 1e-9);
  EXPECT_NEAR(g.intrinsics.fx, 220.5, 1e-9);
  EXPECT_EQ(readPcdInfo(path).encoding, GetParam());
  EXPECT_FALSE(std::filesystem::exists(path + ".part"));
}

TEST_P(PcdRoundTrip, AmplitudeMeaningSurvives) {
  // An infrared / luminance image is display-only and must not come back as a ToF weight.
  const std::string dir = test::freshDir("pcd_kind");
  for (AmplitudeKind k : {AmplitudeKind::Tof, AmplitudeKind::Luminance, AmplitudeKind::None}) {
    Frame f = randomFrame(9, 7, 3);
    f.amplitude_kind = k;
    writePcd(dir + "/k.pcd", f, GetParam());
    const Frame g = readPcd(dir + "/k.pcd");
    EXPECT_EQ(g.amplitude_kind, k) << static_cast<int>(k);
    expectSameFrame(f, g, GetParam() == PcdEncoding::Ascii ? 1e-6f : 0.0f);
  }
}

INSTANTIATE_TEST_SUITE_P(AllEncodings, PcdRoundTrip,
                         ::testing::Values(PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed));

TEST(PcdRead, RealPclCloudsLoad) {
  const std::string d = test::dataDir() + "/pcl/";
  for (const char* name : {"table_scene_mug_stereo_textured.pcd", "milk_cartoon_all_small_clorox.pcd",
                           "frame_20121214T142255.814212.pcd"}) {
    Frame f = readPcd(d + name);
    EXPECT_EQ(f.width, 640) << name;
    EXPECT_EQ(f.height, 480) << name;
    const size_t nan = f.size() - f.validCount();
    EXPECT_GT(nan, 1000u) << name;  // real sensor holes (exact count checked against PCL in pcl_interop_tests)
    EXPECT_LT(nan, f.size() / 2) << name;
    EXPECT_EQ(f.amplitude_kind, AmplitudeKind::Luminance) << name;
    float maxa = 0;
    for (float a : f.amplitude) maxa = std::max(maxa, a);
    EXPECT_GT(maxa, 50.f) << name;  // luminance from the rgba field
    EXPECT_LE(maxa, 255.f) << name;
  }
}

TEST(PcdRead, AsciiRgbIsLuminance) {
  const std::string dir = test::freshDir("rgb");
  // rgb packed as a float (PCL's convention): pure red 0x00ff0000 and white.
  std::uint32_t red = 0x00ff0000, white = 0x00ffffff;
  float fr, fw;
  std::memcpy(&fr, &red, 4);
  std::memcpy(&fw, &white, 4);
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\nWIDTH 2\nHEIGHT 1\n"
                "POINTS 2\nDATA ascii\n0 0 1 %.9g\nnan nan nan %.9g\n",
                fr, fw);
  std::string err;
  ASSERT_TRUE(writeWholeFile(dir + "/c.pcd", buf, &err));
  Frame f = readPcd(dir + "/c.pcd");
  EXPECT_NEAR(f.amplitude[0], 0.299f * 255, 0.01);
  EXPECT_NEAR(f.amplitude[1], 255.f, 0.01);
  EXPECT_TRUE(f.points[0].valid());
  EXPECT_FALSE(f.points[1].valid());
}

TEST(PcdRead, TruncatedFilesThrowNamingTheFile) {
  Frame f = randomFrame(40, 30, 9);
  const std::string dir = test::freshDir("trunc");
  for (auto enc : {PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed}) {
    const std::string bytes = serializePcd(f, enc);
    for (int k = 0; k < 25; ++k) {
      const size_t cut = bytes.size() * k / 25;
      const std::string path = dir + "/cut_" + std::to_string(k) + ".pcd";
      std::string err;
      ASSERT_TRUE(writeWholeFile(path, bytes.substr(0, cut), &err));
      try {
        (void)readPcd(path);
        // An ascii file cut exactly after a complete line of the last point may still be whole.
        ADD_FAILURE() << toString(enc) << " cut at " << cut << " of " << bytes.size() << " was accepted";
      } catch (const PcdError& e) {
        EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      }
    }
  }
}

TEST(PcdRead, CorruptHeadersAndDataAreRejected) {
  const std::string dir = test::freshDir("corrupt");
  const std::string head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n";
  const std::vector<std::string> bad = {
      "",
      "garbage\n",
      head + "WIDTH 2\nHEIGHT 2\nPOINTS 5\nDATA ascii\n",                                         // POINTS != W*H
      head + "WIDTH -1\nHEIGHT 2\nDATA ascii\n",                                                  // negative width
      "VERSION 0.7\nFIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n0 0\n",        // no z
      "VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nDATA ascii\n0 0 0\n",  // SIZE short
      head + "WIDTH 1\nHEIGHT 1\nDATA lzma\n",                                                    // unknown encoding
      head + "WIDTH 1\nHEIGHT 1\nDATA ascii\n0 zero 1\n",                                         // bad number
      head + "WIDTH 100000\nHEIGHT 100000\nDATA binary\n",  // absurd size, no data
  };
  for (size_t k = 0; k < bad.size(); ++k) {
    const std::string path = dir + "/bad_" + std::to_string(k) + ".pcd";
    std::string err;
    ASSERT_TRUE(writeWholeFile(path, bad[k], &err));
    EXPECT_THROW((void)readPcd(path), PcdError) << "case " << k;
  }
  // Flipped bytes inside compressed data: either a clean error or a decoded frame, never a crash.
  Frame f = randomFrame(30, 20, 5);
  std::string bytes = serializePcd(f, PcdEncoding::BinaryCompressed);
  std::mt19937 rng(1);
  int rejected = 0;
  for (int k = 0; k < 200; ++k) {
    std::string b = bytes;
    for (int j = 0; j < 4; ++j) b[bytes.size() - 1 - rng() % 2000] ^= static_cast<char>(1 + rng() % 255);
    try {
      (void)parsePcd(b, "mutated.pcd");
    } catch (const PcdError& e) {
      ++rejected;
      EXPECT_NE(std::string(e.what()).find("mutated.pcd"), std::string::npos);
    }
  }
  EXPECT_GT(rejected, 50);
  EXPECT_THROW((void)readPcd(dir + "/does_not_exist.pcd"), PcdError);
}

}  // namespace
}  // namespace tofgate
