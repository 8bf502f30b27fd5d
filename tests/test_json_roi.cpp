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
