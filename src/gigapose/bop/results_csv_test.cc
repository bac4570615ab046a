#include "gigapose/bop/results_csv.h"

#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

const char* kRow =
    "2,96,6,0.9998466968536377,0.6993810534477234 -0.6788662075996399 -0.22362226247787476 -0.32196521759033203 "
    "-0.01989848166704178 -0.9465423226356506 0.6381258368492126 0.733992338180542 -0.23248788714408875,"
    "340.72003173828125 89.8849105834961 1295.476318359375,37.42189549255371\n";

std::string ErrorOf(const std::string& text) {
  try {
    ParseBopResults(text, "bad.csv");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ResultsCsv, ParsesTheBopRowExactly) {
  const BopResults r = ParseBopResults(std::string("scene_id,im_id,obj_id,score,R,t,time\n") + kRow, "x.csv");
  ASSERT_EQ(r.estimates.size(), 1u);
  EXPECT_TRUE(r.has_header);
  EXPECT_FALSE(r.has_instance_id);
  const BopEstimate& e = r.estimates[0];
  EXPECT_EQ(e.scene_id, 2);
  EXPECT_EQ(e.im_id, 96);
  EXPECT_EQ(e.obj_id, 6);
  EXPECT_EQ(e.score, 0.9998466968536377);
  EXPECT_EQ(e.R(0, 1), -0.6788662075996399);  // row-major
  EXPECT_EQ(e.R(1, 0), -0.32196521759033203);
  EXPECT_EQ(e.t[2], 1295.476318359375);
  EXPECT_EQ(e.time, 37.42189549255371);
  EXPECT_EQ(e.line, 2);
  // Header optional.
  EXPECT_FALSE(ParseBopResults(kRow, "x.csv").has_header);
}

TEST(ResultsCsv, RoundTripsExactly) {
  const BopResults r = ParseBopResults(kRow, "x.csv");
  const std::string dir = testing::CreateTestDir();
  WriteBopResults(JoinPaths(dir, "a.csv"), r.estimates);
  const BopResults back = ReadBopResults(JoinPaths(dir, "a.csv"));
  ASSERT_EQ(back.estimates.size(), 1u);
  EXPECT_TRUE(back.has_header);
  EXPECT_EQ(back.estimates[0].R, r.estimates[0].R);
  EXPECT_EQ(back.estimates[0].t, r.estimates[0].t);
  EXPECT_EQ(back.estimates[0].score, r.estimates[0].score);
  EXPECT_EQ(back.estimates[0].time, r.estimates[0].time);
  EXPECT_EQ(FormatBopResults(r.estimates, false), kRow);
}

TEST(ResultsCsv, MultiHypothesisVariant) {
  std::vector<BopEstimate> es(2);
  es[0].instance_id = 0;
  es[1].instance_id = 1;
  es[1].score = 0.5;
  const std::string text = FormatBopResults(es, true, true);
  EXPECT_THAT(text, ::testing::StartsWith("scene_id,im_id,obj_id,score,R,t,time,instance_id\n"));
  const BopResults r = ParseBopResults(text, "m.csv");
  EXPECT_TRUE(r.has_instance_id);
  ASSERT_EQ(r.estimates.size(), 2u);
  EXPECT_EQ(r.estimates[1].instance_id, 1);
  EXPECT_EQ(r.estimates[1].score, 0.5);
}

TEST(ResultsCsv, BadInputNamesFileLineAndValue) {
  const std::string good = std::string("scene_id,im_id,obj_id,score,R,t,time\n") + kRow;
  EXPECT_THAT(ErrorOf(good + "1,2,3\n"), ::testing::AllOf(::testing::HasSubstr("bad.csv"),
                                                          ::testing::HasSubstr("line 3"),
                                                          ::testing::HasSubstr("expected 7 fields, got 3")));
  EXPECT_THAT(ErrorOf("2,x,6,1,1 0 0 0 1 0 0 0 1,0 0 1,1\n"),
              ::testing::AllOf(::testing::HasSubstr("line 1"), ::testing::HasSubstr("im_id"),
                               ::testing::HasSubstr("'x'")));
  EXPECT_THAT(ErrorOf("2,3,6,1,1 0 0 0 1 0 0 0 abc,0 0 1,1\n"), ::testing::HasSubstr("'abc'"));
  EXPECT_THAT(ErrorOf("2,3,6,1,1 0 0 0 1 0 0 0,0 0 1,1\n"), ::testing::HasSubstr("R must have 9 numbers, got 8"));
  EXPECT_THAT(ErrorOf("2,3,6,1,2 0 0 0 1 0 0 0 1,0 0 1,1\n"),
              ::testing::AllOf(::testing::HasSubstr("not a rotation"), ::testing::HasSubstr("2 0 0 0 1 0 0 0 1")));
  EXPECT_THAT(ErrorOf("2,3,6,1,-1 0 0 0 1 0 0 0 1,0 0 1,1\n"), ::testing::HasSubstr("det = -1"));
  EXPECT_THAT(ErrorOf("2,3,6,1,1 0 0 0 1 0 0 0 1,0 0 1,1\n2,3,7,1,1 0 0 0 1 0 0 0 1,0 0 1,1.5\n"),
              ::testing::AllOf(::testing::HasSubstr("line 2"), ::testing::HasSubstr("inconsistent time"),
                               ::testing::HasSubstr("line 1")));
  EXPECT_THAT(ErrorOf("2,3,6,nan,1 0 0 0 1 0 0 0 1,0 0 1,1\n"), ::testing::HasSubstr("not finite"));
  // Times within 1 ms are consistent (bop_toolkit check_consistent_timings).
  EXPECT_EQ(ParseBopResults("2,3,6,1,1 0 0 0 1 0 0 0 1,0 0 1,1\n2,3,7,1,1 0 0 0 1 0 0 0 1,0 0 1,1.0005\n", "ok.csv")
                .estimates.size(),
            2u);
  EXPECT_THROW(ReadBopResults("/nonexistent/results.csv"), Error);
}

// A real BOP submission's rows for LM-O scene 2 / image 3 (../shared/data/lmo-mini/results).
TEST(ResultsCsv, ReadsTheRealSubmission) {
  const std::string relative = "data/lmo-mini/results/cnos-fastsammegapose_lmo-test.csv";
  GIGAPOSE_SKIP_WITHOUT_SHARED(relative);
  const std::string path = testing::SharedPath(relative);
  const BopResults r = ReadBopResults(path);
  // One estimate per non-empty line after the header.
  size_t lines = 0;
  std::istringstream text(ReadTextFile(path));
  for (std::string line; std::getline(text, line);) lines += line.find_first_not_of(" \t\r") != std::string::npos;
  EXPECT_EQ(r.estimates.size(), lines - (r.has_header ? 1 : 0));
  EXPECT_FALSE(r.estimates.empty());
  for (const BopEstimate& e : r.estimates) {
    EXPECT_EQ(e.scene_id, 2);
    EXPECT_EQ(e.im_id, 3);
  }
}

}  // namespace
}  // namespace gigapose
