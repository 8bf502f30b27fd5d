// The one text-line reader (core text_lines.h, issue 13 §3) and the readers built on it: line
// numbers, CR LF, a partial last line, cells - the same answers for every format.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "test_util.h"
#include "tofgate/registration/nicp.h"
#include "tofgate/signals_csv.h"
#include "tofgate/text_lines.h"
#include "tofgate/tracker/tracker_csv.h"
#include "tofgate/vxp.h"

using namespace tofgate;

namespace {
std::vector<TextLine> allLines(std::string_view text) {
  std::vector<TextLine> out;
  TextLines lines(text);
  TextLine l;
  while (lines.next(&l)) out.push_back(l);
  return out;
}

std::string writeText(const std::string& dir, const std::string& name, const std::string& text) {
  const std::string path = dir + "/" + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}
}  // namespace

TEST(TextLines, NumbersEveryLineStripsCrLfAndFlagsAPartialLastLine) {
  const auto l = allLines("a,b\r\n\r\nc\nd");
  ASSERT_EQ(l.size(), 4u);
  EXPECT_EQ(l[0].text, "a,b");
  EXPECT_EQ(l[1].text, "");  // blank lines are lines (the formats decide about them)
  EXPECT_EQ(l[2].text, "c");
  EXPECT_EQ(l[3].text, "d");
  EXPECT_EQ(l[3].number, 4u);
  EXPECT_TRUE(l[0].complete && l[1].complete && l[2].complete);
  EXPECT_FALSE(l[3].complete);  // no line end: a writer stopped mid-line
  EXPECT_TRUE(allLines("").empty());
  const auto one = allLines("x\n");
  ASSERT_EQ(one.size(), 1u);
  EXPECT_TRUE(one[0].complete);
}

TEST(TextLines, SplitsCellsKeepingEmptyOnes) {
  using V = std::vector<std::string_view>;
  EXPECT_EQ(splitCells("a,,b", ','), (V{"a", "", "b"}));
  EXPECT_EQ(splitCells("a,", ','), (V{"a", ""}));
  EXPECT_EQ(splitCells("", ','), (V{""}));
  EXPECT_EQ(splitCells("1;2,5;3", ';'), (V{"1", "2,5", "3"}));
}

TEST(TextLines, EveryReaderNamesTheSameLineAndReadsCrLf) {
  const std::string d = test::freshDir("text_lines");
  // Signals CSV with CR LF and a blank line: the bad row is line 4 in the message.
  {
    const std::string p = writeText(d, "s.csv", "t,thorax_mm,abdomen_mm\r\n0.0,1.5,2\r\n\r\n0.1,x,3\r\n");
    try {
      readSignalsCsv(p);
      FAIL() << "a non-number was read";
    } catch (const SignalsCsvError& e) {
      EXPECT_NE(std::string(e.what()).find(":4: column 'thorax_mm' is not a number: 'x'"), std::string::npos)
          << e.what();
    }
    const std::string ok = writeText(d, "ok.csv", "t,thorax_mm,abdomen_mm\r\n0.0,1.5, nan\r\n0.05,,2.25\r\n");
    const SignalsTable t = readSignalsCsv(ok);
    ASSERT_EQ(t.rows(), 2u);
    EXPECT_EQ(t.header_line, "t,thorax_mm,abdomen_mm");
    EXPECT_EQ(t.raw_rows[1], "0.05,,2.25");
    EXPECT_TRUE(std::isnan(t.values[2][0]) && std::isnan(t.values[1][1]));
    EXPECT_EQ(t.values[2][1], 2.25);
  }
  // Two-column trace: ';' or ',', a header on line 1 and '#' comments skipped.
  {
    std::vector<double> t, v;
    readTwoColumnCsv(writeText(d, "tr.csv", "time;value\r\n# comment\r\n0;1.5\r\n0.1;2.5"), &t, &v);
    ASSERT_EQ(t.size(), 2u);
    EXPECT_EQ(v[1], 2.5);
  }
  // Markers CSV: header, CR LF, a fifth cell ignored; metres checked on the right line.
  {
    const auto ms = readMarkersCsv(writeText(d, "m.csv", "id,x,y,z\r\n3,0.1,-0.2,1.1,extra\r\n7,0,0,1.2\r\n"));
    ASSERT_EQ(ms.size(), 2u);
    EXPECT_EQ(ms[0].id, 3);
    EXPECT_DOUBLE_EQ(ms[0].p.y(), -0.2);
    try {
      readMarkersCsv(writeText(d, "mm.csv", "id,x,y,z\n1,0,0,1\n2,100,0,1200\n"));
      FAIL() << "millimetres were read as metres";
    } catch (const RegistrationError& e) {
      EXPECT_NE(std::string(e.what()).find(":3: coordinates must be metres"), std::string::npos) << e.what();
    }
  }
  // VXP: a data row's empty last cell is a cell (7 columns), CR LF kept for writing back.
  {
    const std::string vxp =
        "[Header]\r\nVersion=1.6\r\n[Data]\r\n0.1,0.5,0,0,0,Z,0\r\n0.2,0.6,40,0,0,,0\r\n0.3,0.7,80,0,0,P,\r\n";
    try {
      parseVxp(vxp, "x.vxp");
      FAIL() << "an empty ttlout was read";
    } catch (const VxpError& e) {
      EXPECT_NE(std::string(e.what()).find("x.vxp: line 6: bad ttlout ''"), std::string::npos) << e.what();
    }
  }
  // tracker.csv: a partial last line is dropped with a warning, not an error.
  {
    const std::string text = std::string(kTrackerCsvHeader) + "\r\n" +
                             "0.0,Marker1,OK,1,2,3,1,0,0,0\r\n"
                             "0.05,Marker1,OK,1,2,3,1,0,0,0\r\n"
                             "0.10,Marker1,O";
    const TrackerRecording rec = parseTrackerCsv(text, "tracker.csv");
    EXPECT_EQ(rec.report.truncated_lines, 1u);
    ASSERT_FALSE(rec.report.warnings.empty());
    EXPECT_NE(rec.report.warnings.back().find("line 4 is incomplete"), std::string::npos) << rec.report.warnings.back();
  }
}
