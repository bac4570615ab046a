// The JSON binding of TrainOptions (train_options.cc): the repository's configs read to the values they state,
// and what is written reads back to the same JSON.
#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "gigapose/train/trainer.h"
#include "gigapose/util/check.h"
#include "gigapose/util/file.h"
#include "gigapose/util/testing.h"

namespace gigapose {
namespace {

using nlohmann::json;

// The training configs of the repository: configs/*.json and configs/model_candidates/*.json.
std::vector<std::string> RepositoryConfigs() {
  std::vector<std::string> files;
  for (const char* folder : {"configs", "configs/model_candidates"}) {
    for (const auto& entry : std::filesystem::directory_iterator(JoinPaths(testing::SourceDir(), folder))) {
      if (entry.is_regular_file() && entry.path().extension() == ".json") files.push_back(entry.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

// Every key of `stated` is in `written` with the same value (the architecture as a whole); `where` names it.
void ExpectStatedValues(const json& stated, const json& written, const std::string& where) {
  for (const auto& item : stated.items()) {
    const std::string key = where.empty() ? item.key() : where + "." + item.key();
    ASSERT_TRUE(written.contains(item.key())) << key << " is not written";
    if (item.value().is_object() && key != "architecture") {
      ExpectStatedValues(item.value(), written.at(item.key()), key);
    } else if (key == "queue.cache_dir" || key == "corpus.cache_dir" || key == "corpus.kicad_dir") {
      // the paths besides init_weights that FromJson expands
      EXPECT_EQ(written.at(item.key()), ExpandUser(item.value().get<std::string>())) << key;
    } else {
      EXPECT_EQ(written.at(item.key()), item.value()) << key;
    }
  }
}

TEST(TrainOptions, RepositoryConfigsReadToTheirValuesAndRoundTrip) {
  const std::string dir = testing::CreateTestDir();
  const std::string weights = JoinPaths(dir, "init.gpw");
  WriteTextFile(weights, "");  // Check() only asks that init_weights exists
  const std::vector<std::string> files = RepositoryConfigs();
  ASSERT_GE(files.size(), 10u);
  for (const std::string& path : files) {
    SCOPED_TRACE(path);
    json stated = ReadJsonFile(path);
    if (!stated.value("init_weights", std::string()).empty()) stated["init_weights"] = weights;
    const TrainOptions options = TrainOptionsFromJson(stated);
    const json written = ToJson(options);
    ExpectStatedValues(stated, written, "");
    EXPECT_EQ(ToJson(TrainOptionsFromJson(written)), written);
  }
}

TEST(TrainOptions, ToJsonWritesEveryFieldAndOmitsANullArchitecture) {
  TrainOptions o;
  o.seed = 7;
  o.sampler.inplane_deg = 12.5;
  o.corpus.excluded_categories = {"Lights"};
  o.validation.seed = 99;
  o.loss.rotation_weight = 0.75;
  o.loss.angle_rank_weight = 0.5;
  const json j = ToJson(o);
  EXPECT_FALSE(j.contains("architecture"));
  EXPECT_EQ(j.at("seed"), 7);
  EXPECT_EQ(j.at("sampler").at("inplane_deg"), 12.5);
  EXPECT_EQ(j.at("corpus").at("excluded_categories"), json({"Lights"}));
  EXPECT_EQ(j.at("validation").at("seed"), 99);
  EXPECT_EQ(j.at("queue").size(), 3u);
  EXPECT_EQ(j.at("loss").size(), 12u);
  EXPECT_EQ(j.at("loss").at("angle_rank_weight"), 0.5);
  EXPECT_EQ(j.at("loss").at("rotation_weight"), 0.75);
  EXPECT_EQ(j.at("corpus").size(), 9u);
  EXPECT_EQ(j.at("sampler").size(), 24u);
  EXPECT_EQ(j.at("validation").size(), 7u);
  EXPECT_EQ(j.size(), 27u);
  const TrainOptions back = TrainOptionsFromJson(j);
  EXPECT_EQ(back.seed, 7u);
  EXPECT_EQ(back.sampler.inplane_deg, 12.5);
  EXPECT_EQ(back.loss.rotation_weight, 0.75);
  EXPECT_EQ(back.corpus.excluded_categories, std::vector<std::string>({"Lights"}));
  o.architecture = ToJson(NetworkArchitecture());
  EXPECT_EQ(ToJson(o).at("architecture"), o.architecture);
  EXPECT_EQ(TrainOptionsFromJson(ToJson(o)).architecture, o.architecture);
}

TEST(TrainOptions, FromJsonExpandsTheUserInPathsAndRejectsUnknownKeysAndWrongTypes) {
  json j = json::object();
  j["queue"] = {{"cache_dir", "~/pairs"}};
  EXPECT_EQ(TrainOptionsFromJson(j).queue.cache_dir, ExpandUser("~/pairs"));
  EXPECT_NE(TrainOptionsFromJson(j).queue.cache_dir, "~/pairs");
  j["corpus"] = {{"cache_dir", "~/corpus"}, {"kicad_dir", "~/kicad"}};
  EXPECT_EQ(TrainOptionsFromJson(j).corpus.cache_dir, ExpandUser("~/corpus"));
  EXPECT_EQ(TrainOptionsFromJson(j).corpus.kicad_dir, ExpandUser("~/kicad"));
  for (const json& bad : {json{{"sampler", {{"bogus", 1}}}}, json{{"bogus", 1}}, json{{"loss", {{"tau", "x"}}}},
                          json{{"train_ae", 1}}, json{{"sampler", 3}}, json{{"corpus", {{"deep", {{"x", 1}}}}}}}) {
    EXPECT_THROW(TrainOptionsFromJson(bad), Error) << bad.dump();
  }
  EXPECT_THROW(TrainOptionsFromJson(json::array()), Error);
}

}  // namespace
}  // namespace gigapose
