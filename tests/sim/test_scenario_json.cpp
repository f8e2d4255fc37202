// Scenario JSON: round trip, the shipped default file, partial files, and errors that name the key.
#include <gtest/gtest.h>

#include <fstream>
#include <string>

#include "flytrap/sim/scenario_json.hpp"

using namespace flytrap;
using namespace flytrap::sim;
using nlohmann::json;

namespace {
// Loads `text` over the defaults; returns the message ("" on success).
std::string load_error(const std::string& text) {
  Scenario s;
  const Result r = load_scenario(json::parse(text), s);
  if (r) return "";
  EXPECT_EQ(r.status, Status::InvalidInput);
  return r.message.c_str();
}
bool mentions(const std::string& msg, const std::string& key) { return msg.find(key) != std::string::npos; }
}  // namespace

TEST(SimScenarioJson, RoundTripKeepsEveryField) {
  Scenario s;
  s.seed = 123456789012345ull;
  s.target.shape = PathShape::ArcsAndLines;
  s.target.speed_fast = 6.5;
  s.wind.preset = WindPreset::Custom;
  s.wind.mean_speed = 2.5;
  s.camera.offset_body = Vec3(0.1, 0.02, -0.2);
  s.arena.delivery_zone_center = Vec2(10, 30);
  s.short_range.recall = 0.75;
  s.long_range.max_range = 70;
  s.balloons.count_min = 2;
  s.gripper.needles_on_hull = false;
  const json j = scenario_to_json(s);
  Scenario back;
  const Result r = load_scenario(j, back);
  ASSERT_TRUE(r) << r.message.c_str();
  EXPECT_EQ(scenario_to_json(back).dump(), j.dump());
  EXPECT_EQ(back.seed, s.seed);
  EXPECT_EQ(back.target.shape, PathShape::ArcsAndLines);
  EXPECT_EQ(back.camera.offset_body, s.camera.offset_body);
  EXPECT_FALSE(back.gripper.needles_on_hull);
}

TEST(SimScenarioJson, ShippedDefaultFileIsTheDefaultScenario) {
  const std::string path = std::string(FLYTRAP_SOURCE_DIR) + "/examples/scenarios/default.json";
  Scenario s;
  s.seed = 999;  // the file must set everything back
  s.target.speed_fast = 1.0;
  const Result r = load_scenario_file(path, s);
  ASSERT_TRUE(r) << r.message.c_str();
  EXPECT_EQ(scenario_to_json(s).dump(), scenario_to_json(Scenario{}).dump());
}

TEST(SimScenarioJson, PartialFileKeepsOtherDefaults) {
  Scenario s;
  ASSERT_TRUE(load_scenario(json::parse(R"({"target": {"speed_fast": 6}, "wind": {"preset": "light"}})"), s));
  EXPECT_EQ(s.target.speed_fast, 6.0);
  EXPECT_EQ(s.target.speed_slow, 5.0);
  EXPECT_EQ(s.wind.preset, WindPreset::Light);
  EXPECT_EQ(s.arena.size, Vec3(100, 40, 20));
}

TEST(SimScenarioJson, ErrorsNameTheKey) {
  EXPECT_TRUE(mentions(load_error(R"({"sead": 3})"), "sead: unknown key"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"speedfast": 3}})"), "target.speedfast: unknown key"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"speed_fast": "fast"}})"), "target.speed_fast: must be a number"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"speed_fast": 50}})"), "target.speed_fast"));
  EXPECT_TRUE(mentions(load_error(R"({"target": 3})"), "target: must be an object"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"shape": "circle"}})"), "target.shape: must be one of lemniscate | arcs_and_lines"));
  EXPECT_TRUE(mentions(load_error(R"({"wind": {"preset": "stormy"}})"), "wind.preset"));
  EXPECT_TRUE(mentions(load_error(R"({"arena": {"size": [100, 40]}})"), "arena.size: must be an array of 3 numbers"));
  EXPECT_TRUE(mentions(load_error(R"({"seed": -4})"), "seed: must be a non-negative integer"));
  EXPECT_TRUE(mentions(load_error(R"({"balloons": {"count_min": 2.5}})"), "balloons.count_min: must be an integer"));
  EXPECT_TRUE(mentions(load_error(R"({"gripper": {"needles_on_hull": 1}})"), "gripper.needles_on_hull: must be true or false"));
  EXPECT_TRUE(mentions(load_error(R"({"short_range": {"recall": 1.5}})"), "short_range.recall"));
  EXPECT_TRUE(mentions(load_error(R"({"long_range": {"max_range": 1}})"), "long_range.max_range"));
  // inconsistent values
  EXPECT_TRUE(mentions(load_error(R"({"balloons": {"count_min": 5, "count_max": 3}})"), "balloons.count_max"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"center_altitude": 18}})"), "target.center_altitude"));
  EXPECT_TRUE(mentions(load_error(R"({"target": {"center_altitude": 4}})"), "target.center_altitude"));
  EXPECT_TRUE(mentions(load_error(R"({"sensors": {"imu_rate": 300}})"), "sensors.imu_rate: must divide physics_rate"));
  EXPECT_TRUE(mentions(load_error(R"({"sensors": {"sonar_min_range": 8}})"), "sensors.sonar_max_range"));
  EXPECT_TRUE(mentions(load_error(R"({"short_range": {"p_detect_good": 0.5}})"), "short_range.p_detect_good"));
  EXPECT_TRUE(mentions(load_error(R"({"sensors": {"rtk_rate": 100, "rtk_delay": 0.9}})"), "sensors.rtk_delay"));
  EXPECT_TRUE(mentions(load_error(R"({"short_range": {"rate": 50, "latency": 0.5}})"), "short_range.latency"));
  EXPECT_TRUE(mentions(load_error(R"({"arena": {"takeoff_pad_center": [0.2, 5]}})"), "arena.takeoff_pad_center"));
  EXPECT_TRUE(mentions(load_error("[1, 2]"), "top level must be a JSON object"));
}

TEST(SimScenarioJson, FailureLeavesTheScenarioUnchanged) {
  Scenario s;
  s.target.speed_fast = 7.0;
  EXPECT_FALSE(load_scenario(json::parse(R"({"target": {"speed_slow": 4, "speed_fast": -1}})"), s));
  EXPECT_EQ(s.target.speed_fast, 7.0);
  EXPECT_EQ(s.target.speed_slow, 5.0);
}

TEST(SimScenarioJson, FileErrors) {
  Scenario s;
  EXPECT_TRUE(mentions(load_scenario_file("/nonexistent/x.json", s).message.c_str(), "cannot be opened"));
  const std::string path = testing::TempDir() + "/flytrap_bad_scenario.json";
  std::ofstream(path) << "{ \"seed\": 3, ";
  const Result r = load_scenario_file(path, s);
  EXPECT_EQ(r.status, Status::InvalidInput);
  EXPECT_TRUE(mentions(r.message.c_str(), "flytrap_bad_scenario.json"));
}
