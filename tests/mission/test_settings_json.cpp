// Mission settings as JSON (mission/settings_json.hpp): every key round-trips, bad keys, types
// and values are reported with the key's path, and the one-key form (--set) reaches the runner.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <string>

#include "flytrap/mission/settings_json.hpp"
#include "flytrap/sim/scenario.hpp"

namespace {

using flytrap::Result;
using flytrap::Status;
using namespace flytrap::mission;

bool has(const Result& r, const std::string& text) { return r.message.view().find(text) != std::string_view::npos; }

TEST(MissionSettingsJson, EveryKeyRoundTripsIncludingInfinity) {
  const MissionSettings defaults;
  const nlohmann::json dump = mission_settings_to_json(defaults);
  // the default remembered-height climb is unlimited: JSON has no infinity, the dump says "inf"
  ASSERT_TRUE(std::isinf(defaults.target_keepout_max_climb));
  EXPECT_EQ(dump.at("target_keepout_max_climb"), "inf");
  // load the dump over settings that differ in every visited field (each dumped number
  // changed), then the result must dump to the defaults again
  MissionSettings changed;
  changed.target_keepout_max_climb = 0.5;
  changed.guidance.standoff = 7.0;
  changed.intercept.lead_time = 0.2;
  changed.intercept.learner.capacity = 512;
  changed.chase_path.learner.capacity = 256;
  changed.intercept.planner.use_chomp = false;
  changed.events.ball_k = 3;
  changed.search.lower_border = false;
  ASSERT_NE(mission_settings_to_json(changed), dump);
  ASSERT_TRUE(load_mission_settings(dump, changed).ok());
  EXPECT_EQ(mission_settings_to_json(changed), dump);
  EXPECT_TRUE(std::isinf(changed.target_keepout_max_climb));
  EXPECT_EQ(changed.guidance.standoff, defaults.guidance.standoff);
  EXPECT_EQ(changed.intercept.learner.capacity, defaults.intercept.learner.capacity);
  EXPECT_EQ(changed.chase_path.learner.capacity, defaults.chase_path.learner.capacity);
  EXPECT_TRUE(changed.intercept.planner.use_chomp);
  EXPECT_TRUE(changed.search.lower_border);
}

TEST(MissionSettingsJson, AbsentKeysKeepTheirValues) {
  MissionSettings m;
  m.guidance.standoff = 5.0;
  ASSERT_TRUE(load_mission_settings(nlohmann::json::parse(R"({"intercept": {"lead_time": 0.09}})"), m).ok());
  EXPECT_EQ(m.intercept.lead_time, 0.09);
  EXPECT_EQ(m.guidance.standoff, 5.0);
  EXPECT_EQ(m.nmpc_bounds_weight, MissionSettings{}.nmpc_bounds_weight);
}

TEST(MissionSettingsJson, BadKeysTypesAndValuesNameTheKeyAndChangeNothing) {
  MissionSettings m;
  const nlohmann::json before = mission_settings_to_json(m);
  struct Case {
    const char* json;
    const char* message;
  };
  const Case cases[] = {
      {R"({"intercept": {"lead_tim": 0.1}})", "mission.intercept.lead_tim: unknown key"},
      {R"({"guidance": {"standoff": "far"}})", "mission.guidance.standoff: must be a number"},
      {R"({"guidance": 3})", "mission.guidance: must be an object"},
      {R"({"events": {"ball_n": 2.5}})", "mission.events.ball_n: must be an integer"},
      {R"({"use_true_state": 1})", "mission.use_true_state: must be true or false"},
      // the mode switches belong to the app's flags, the scenario's geometry to the scenario
      {R"({"strategy": "intercept"})", "mission.strategy: unknown key"},
      {R"({"guidance": {"tether_length": 2}})", "mission.guidance.tether_length: unknown key"},
      // out of range: each nested settings' validate(), prefixed with the key's path
      {R"({"intercept": {"lead_time": 2}})", "mission.intercept.lead_time"},
      {R"({"events": {"ball_k": 9}})", "mission.events.ball_k"},
      {R"({"target_filter": {"gate": -1}})", "mission.target_filter.gate"},
      {R"({"ball_pendulum": {"max_substep": 1}})", "mission.ball_pendulum.max_substep"},
      {R"({"search": {"speed": 0}})", "mission.search.speed"},
      {R"({"ranging": {"max_range": -5}})", "mission.ranging.max_range"},
      {R"({"guidance": {"v_max": -1}})", "mission.guidance.v_max"},
      {R"({"intercept": {"learner": {"min_points": 5}}})", "mission.intercept.learner.min_points"},
      {R"({"chase_path": {"learner": {"capacity": 8}}})", "mission.chase_path.learner.capacity"},
      {R"({"chase_path": {"learner": {"shape_tolerance": 2}}})", "mission.chase_path.learner.shape_tolerance"},
      {R"({"intercept": {"learner": {"shape_tolerance": -1e-4}}})", "mission.intercept.learner.shape_tolerance"},
      {R"({"chase_path": {"fit_period": 0}})", "mission.chase_path.fit_period"},
      {R"({"guidance": {"catch_turn_horizon": -1}})", "mission.guidance.catch_turn_horizon"},
      {R"({"intercept": {"guidance": {"replan_period": 0}}})", "mission.intercept.guidance.replan_period"},
      {R"({"intercept": {"planner": {"t_min": 0.5}}})", "mission.intercept.planner.t_min - pre_time"},
      {R"({"target_keepout_sink": "inf"})", "target_keepout_sink"},
      {R"({"target_keepout_trust_vertical_sigma": 0})", "mission.target_keepout_trust_vertical_sigma"},
      {R"({"target_keepout_max_climb": -1})", "mission.target_keepout_max_climb"},
      {R"([1, 2])", "top level must be a JSON object"},
  };
  for (const Case& c : cases) {
    const Result r = load_mission_settings(nlohmann::json::parse(c.json), m);
    EXPECT_EQ(r.status, Status::InvalidInput) << c.json;
    EXPECT_TRUE(has(r, c.message)) << c.json << " -> " << r.message.c_str();
    EXPECT_EQ(mission_settings_to_json(m), before) << c.json;
  }
}

TEST(MissionSettingsJson, OneKeyFormParsesValuesAndCollectsWhatWasSet) {
  MissionSettings m;
  nlohmann::json patch = nlohmann::json::object();
  ASSERT_TRUE(set_mission_setting("intercept.lead_time", "0.09", m, &patch).ok());
  ASSERT_TRUE(set_mission_setting("intercept.learner.capacity", "1024", m, &patch).ok());
  ASSERT_TRUE(set_mission_setting("target_keepout_max_climb", "0", m, &patch).ok());
  ASSERT_TRUE(set_mission_setting("search.lower_border", "false", m, &patch).ok());
  EXPECT_EQ(m.intercept.lead_time, 0.09);
  EXPECT_EQ(m.intercept.learner.capacity, 1024);
  EXPECT_EQ(m.target_keepout_max_climb, 0.0);
  EXPECT_FALSE(m.search.lower_border);
  EXPECT_EQ(patch, nlohmann::json::parse(R"({"intercept": {"lead_time": 0.09, "learner": {"capacity": 1024}},
                                             "target_keepout_max_climb": 0, "search": {"lower_border": false}})"));
  ASSERT_TRUE(set_mission_setting("target_keepout_max_climb", "inf", m, &patch).ok());
  EXPECT_TRUE(std::isinf(m.target_keepout_max_climb));

  const nlohmann::json before = patch;
  for (const char* key : {"", ".lead_time", "intercept.", "intercept..lead_time"}) {
    const Result r = set_mission_setting(key, "1", m, &patch);
    EXPECT_EQ(r.status, Status::InvalidInput) << key;
    EXPECT_TRUE(has(r, "not a dotted key")) << r.message.c_str();
  }
  Result r = set_mission_setting("intercept.lead_time", "fast", m, &patch);  // a bare word is a string
  EXPECT_TRUE(has(r, "mission.intercept.lead_time: must be a number")) << r.message.c_str();
  r = set_mission_setting("intercept.lead_time.x", "1", m, &patch);  // a number is not an object
  EXPECT_TRUE(has(r, "mission.intercept.lead_time: must be a number")) << r.message.c_str();
  EXPECT_EQ(patch, before);  // failures are not recorded
  EXPECT_EQ(m.intercept.lead_time, 0.09);
}

// The path learner's keys are one list (mission/learned_path_json.hpp): the mission's chase_path
// and intercept objects carry it, and flytrap-fit-replay's --set reads it on its own.
TEST(MissionSettingsJson, PathLearningKeysAreOneListForTheMissionAndTheReplay) {
  const nlohmann::json mission = mission_settings_to_json(MissionSettings{});
  flytrap::detail::JsonWriter w;
  LearnedPathSettings alone;
  detail::visit_learned_path(w, alone);
  const nlohmann::json& chase = mission.at("chase_path");
  ASSERT_EQ(chase.size(), w.root.size());
  for (auto it = w.root.begin(); it != w.root.end(); ++it) {
    ASSERT_TRUE(chase.contains(it.key())) << it.key();
    if (it->is_object()) {
      for (auto jt = it->begin(); jt != it->end(); ++jt)
        EXPECT_TRUE(chase.at(it.key()).contains(jt.key())) << it.key() << "." << jt.key();
    }
    EXPECT_TRUE(mission.at("intercept").contains(it.key())) << it.key();
  }
  EXPECT_EQ(chase.at("learner").size(), w.root.at("learner").size());
  // the mission's chase_path object loads as standalone settings
  LearnedPathSettings from_mission;
  ASSERT_TRUE(load_learned_path_settings(chase, from_mission).ok());
  EXPECT_EQ(from_mission.learner.capacity, MissionSettings{}.chase_path.learner.capacity);
}

TEST(MissionSettingsJson, PathLearningOneKeyFormChecksKeysAndValues) {
  LearnedPathSettings s;
  ASSERT_TRUE(set_learned_path_setting("learner.accept_rms", "0.4", s).ok());
  ASSERT_TRUE(set_learned_path_setting("fit_period", "0.25", s).ok());
  EXPECT_EQ(s.learner.accept_rms, 0.4);
  EXPECT_EQ(s.fit_period, 0.25);
  Result r = set_learned_path_setting("learner.nope", "1", s);
  EXPECT_TRUE(has(r, "learner.nope: unknown key")) << r.message.c_str();
  r = set_learned_path_setting("learner.capacity", "abc", s);
  EXPECT_TRUE(has(r, "learner.capacity")) << r.message.c_str();
  r = set_learned_path_setting("sample_period", "-1", s);  // read, then rejected by validate()
  EXPECT_TRUE(has(r, "sample_period")) << r.message.c_str();
  r = set_learned_path_setting("learner..capacity", "1", s);
  EXPECT_TRUE(has(r, "not a dotted key")) << r.message.c_str();
  EXPECT_EQ(s.sample_period, LearnedPathSettings{}.sample_period);  // failures change nothing
  EXPECT_EQ(s.learner.accept_rms, 0.4);
}

// What --set changes is what the runner flies: the keep-out's settings come out of setup.
TEST(MissionSettingsJson, ASettingReachesTheRunner) {
  MissionSettings m;
  ASSERT_TRUE(set_mission_setting("target_keepout_sink", "0.7", m).ok());
  ASSERT_TRUE(set_mission_setting("target_keepout_max_climb", "0.25", m).ok());
  ASSERT_TRUE(set_mission_setting("target_keepout_trust_vertical_sigma", "0.3", m).ok());
  flytrap::sim::Scenario sc;
  sc.duration = 60;
  auto runner = std::make_unique<MissionRunner>();
  ASSERT_TRUE(runner->setup(sc, m).ok());
  EXPECT_EQ(runner->keepout().settings().unseen_sink, 0.7);
  EXPECT_EQ(runner->keepout().settings().max_unseen_climb, 0.25);
  EXPECT_EQ(runner->keepout().settings().trust_vertical_sigma, 0.3);
  EXPECT_EQ(runner->keepout().settings().trust_sigma, 1.0);
}

}  // namespace
