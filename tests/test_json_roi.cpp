// JSON and ROI files.
#include "test_util.h"
#include "tofgate/fs_util.h"
#include "tofgate/json.h"
#include "tofgate/signal/roi.h"

namespace tofgate {
namespace {

TEST(Json, ParseDumpRoundTrip) {
  Json j = Json::parse(R"({"a": [1, 2.5, -3e2], "b": {"c": "x\ny\u00e9"}, "d": true, "e": null})");
  EXPECT_EQ(j.at("a").items().size(), 3u);
  EXPECT_DOUBLE_EQ(j.at("a").items()[2].number(), -300);
  EXPECT_EQ(j.at("b").at("c").string(), "x\ny\xc3\xa9");
  Json k = Json::parse(j.dump());
  EXPECT_EQ(k.dump(), j.dump());
  EXPECT_THROW(Json::parse("{\"a\": }"), JsonError);
  EXPECT_THROW(Json::parse("[1, 2"), JsonError);
  EXPECT_THROW(Json::parse("{} x"), JsonError);
  EXPECT_EQ(Json(NAN).dump(), "null");
}

// nlohmann/json parses (issue 13 §5): the cases the own parser got wrong or let through.
TEST(Json, StrictRfc8259Parsing) {
  // A surrogate pair is one code point (U+1F600, 4 UTF-8 bytes), not two 3-byte sequences.
  EXPECT_EQ(Json::parse(R"("\ud83d\ude00")").string(), "\xf0\x9f\x98\x80");
  EXPECT_THROW(Json::parse(R"("\ud83d")"), JsonError);             // a lone high surrogate
  EXPECT_THROW(Json::parse("\"a\x01\""), JsonError);               // an unescaped control character
  EXPECT_THROW(Json::parse("01"), JsonError);                      // a leading zero
  EXPECT_THROW(Json::parse("[1,]"), JsonError);                    // a trailing comma
  EXPECT_THROW(Json::parse("1e999"), JsonError);                   // out of the double range
  EXPECT_THROW(Json::parse(std::string(100000, '[')), JsonError);  // no stack overflow
  try {
    Json::parse("{\n  \"a\": 1,\n  \"b\": trux\n}");
    FAIL() << "accepted an invalid literal";
  } catch (const JsonError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3"), std::string::npos) << e.what();
  }
  // Duplicate keys: the last value wins, at the first one's place; member order is kept.
  EXPECT_EQ(Json::parse(R"({"z": 1, "a": 2, "z": 3})").dump(), R"({"z":3,"a":2})");
}

TEST(Json, NumberPolicyOnOutput) {
  Json j = Json::object();
  j.set("int", 42);
  j.set("neg_zero", -0.0);
  j.set("mm", 173.38081234567);
  j.set("small", 1.5e-5);
  j.set("t_s", 1700000371.2);
  j.set("big", 2.5e18);
  j.set("nan", NAN);
  EXPECT_EQ(j.dump(), R"({"int":42,"neg_zero":0,"mm":173.3808123,"small":1.5e-05,"t_s":1700000371,)"
                      R"("big":2.5e+18,"nan":null})");
  EXPECT_EQ(Json::parse(R"([1, 2])").dump(2), "[\n  1,\n  2\n]");
  EXPECT_EQ(Json(std::string("a\xff")).dump(), "\"a\xef\xbf\xbd\"");  // invalid UTF-8 -> U+FFFD
}

TEST(Roi, RectAndPolygonMasks) {
  Roi r = Roi::rect("a", 2, 3, 4, 2);
  auto m = r.rasterize(10, 10);
  size_t n = 0;
  for (auto v : m) n += v;
  EXPECT_EQ(n, 8u);
  EXPECT_TRUE(m[3 * 10 + 2]);
  EXPECT_FALSE(m[5 * 10 + 2]);
  Roi tri;
  tri.name = "t";
  tri.polygon = {{0, 0}, {10, 0}, {0, 10}};
  auto mt = tri.rasterize(10, 10);
  n = 0;
  for (auto v : mt) n += v;
  EXPECT_EQ(n, 45u);  // pixel centres strictly below the diagonal
}

TEST(Roi, JsonFileRoundTripAndErrors) {
  std::vector<Roi> rois = {Roi::rect("thorax", 0, 0, 10, 5), Roi::rect("abdomen", 0, 5, 10, 5)};
  Roi p;
  p.name = "liver";
  p.polygon = {{1, 1}, {5, 1}, {3, 4}};
  p.color_rgb = 0x123456;
  rois.push_back(p);
  auto back = roisFromJson(Json::parse(roisToJson(rois).dump(2)));
  ASSERT_EQ(back.size(), 3u);
  EXPECT_TRUE(back[0].is_rect);
  EXPECT_EQ(back[2].name, "liver");
  EXPECT_EQ(back[2].polygon.size(), 3u);
  EXPECT_EQ(back[2].color_rgb, 0x123456u);
  EXPECT_THROW(roisFromJson(Json::parse(R"({"rois": [{"type": "rect", "w": 1, "h": 1}]})")), JsonError);
  EXPECT_THROW(roisFromJson(Json::parse(R"({"rois": [{"name": "a", "type": "rect", "w": 0, "h": 1}]})")), JsonError);
  EXPECT_THROW(roisFromJson(Json::parse(R"({"rois": [{"name": "a", "type": "polygon", "points": [[0,0]]}]})")),
               JsonError);
  EXPECT_THROW(roisFromJson(Json::parse(R"({"rois": [{"name": "a,b", "w": 1, "h": 1}]})")), JsonError);
  EXPECT_THROW(roisFromJson(Json::parse(R"({"rois": [{"name": "a", "w": 1, "h": 1}, {"name": "a", "w": 1, "h": 1}]})")),
               JsonError);
  const std::string dir = test::freshDir("roi");
  std::string err;
  writeWholeFile(dir + "/bad.json", "{not json", &err);
  try {
    loadRoisFile(dir + "/bad.json");
    ADD_FAILURE();
  } catch (const JsonError& e) {
    EXPECT_NE(std::string(e.what()).find("bad.json"), std::string::npos);
  }
}

}  // namespace
}  // namespace tofgate
