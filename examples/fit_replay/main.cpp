// flytrap-fit-replay: feed the target track of a flytrap-mission log (DIR/trajectory.csv, written
// by --out DIR) through the figure-eight learner exactly as the mission does
// (mission::LearnedTargetPath: the same sampling, refit period and settings), and report its fits
// and how well they predict the true target.
//
//   flytrap-fit-replay --csv DIR/trajectory.csv [--from S] [--to S] [--set KEY=VALUE]...
//       [--fits FILE.csv] [--json FILE] [--quiet]
//
// The settings are the intercept's (mission::LearnedPathSettings' defaults with
// mission::intercept_learner_settings(): mission.intercept.* in flytrap-mission's --set); the
// chase's turn-guard path (mission.chase_path.*) differs only by --set learner.cold_starts=1.
// --set changes one of them with the same key names below those prefixes (learner.capacity,
// learner.speed_window_s, ..., sample_period, fit_period, max_track_sigma; the one key list is
// mission/learned_path_json.hpp), so a change to the learner can be tried on a logged track
// without flying the mission again. A value is checked as the mission checks it.
// The log is written at the guidance rate (20 Hz), so the replay sees the samples the mission's
// learner saw (rounded to the log's 1 mm); its fit counts match the trial's path_fits /
// path_fits_accepted (test example_fit_replay_matches_the_mission).
//
// Prints: refits, accepted, the first accepted fit's time, the rejected refits by the test they
// failed, and the accepted fits' prediction error against the logged truth (tx, ty, tz) at 0, 1,
// 2 and 4 s ahead (median / p90 / max; horizons past the log's end are not counted).
// --fits FILE.csv writes one row per refit (t, points, accepted, failed flags, rms, max_distance,
// coverage, phase_rms, outlier_fraction, speed, a, b).
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "flytrap/core/stats.hpp"
#include "flytrap/mission/learned_path_json.hpp"

using namespace flytrap;

namespace {
[[noreturn]] void usage(const std::string& msg) {
  std::fprintf(stderr,
               "error: %s\nusage: flytrap-fit-replay --csv DIR/trajectory.csv [--from S] [--to S] "
               "[--set KEY=VALUE]... [--fits FILE.csv] [--json FILE] [--quiet]\n",
               msg.c_str());
  std::exit(2);
}
double to_double(const std::string& s, bool& ok) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  ok = end != s.c_str() && *end == '\0';
  return v;
}

constexpr std::array<double, 4> kHorizons = {0.0, 1.0, 2.0, 4.0};

struct Truth {  // the logged true target, for the prediction errors
  std::vector<double> t;
  std::vector<Eigen::Vector3d> p;
  /// linear interpolation; false outside the log
  bool at(double tau, Eigen::Vector3d& out) const {
    if (t.empty() || tau < t.front() || tau > t.back()) return false;
    const auto it = std::lower_bound(t.begin(), t.end(), tau);
    const std::size_t j = static_cast<std::size_t>(it - t.begin());
    if (j == 0) return out = p[0], true;
    const double f = (tau - t[j - 1]) / std::max(1e-9, t[j] - t[j - 1]);
    out = p[j - 1] + f * (p[j] - p[j - 1]);
    return true;
  }
};

struct Quantiles {
  double median = NAN, p90 = NAN, max = NAN;
  int n = 0;
};
Quantiles quantiles(const std::vector<double>& v) {
  return {flytrap::quantile(v, 0.5), flytrap::quantile(v, 0.9), flytrap::quantile(v, 1.0), static_cast<int>(v.size())};
}
}  // namespace

int main(int argc, char** argv) {
  std::string csv, fits_path, json_path;
  double from = -INFINITY, to = INFINITY;
  bool quiet = false;
  mission::LearnedPathSettings ls;
  ls.learner = mission::intercept_learner_settings();
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) usage("missing value for " + a);
      return argv[++i];
    };
    bool ok = true;
    if (a == "--csv") csv = next();
    else if (a == "--from") from = to_double(next(), ok);
    else if (a == "--to") to = to_double(next(), ok);
    else if (a == "--fits") fits_path = next();
    else if (a == "--json") json_path = next();
    else if (a == "--quiet") quiet = true;
    else if (a == "--set") {
      const std::string kv = next();
      const auto eq = kv.find('=');
      if (eq == std::string::npos) usage("--set needs KEY=VALUE, got '" + kv + "'");
      if (Result r = mission::set_learned_path_setting(kv.substr(0, eq), kv.substr(eq + 1), ls); !r)
        usage(std::string("--set: ") + r.message.c_str());
    } else usage("unknown option " + a);
    if (!ok) usage("bad number for " + a);
  }
  if (csv.empty()) usage("--csv is required");
  if (!(from <= to)) usage("--from must not be after --to");
  if (Result r = ls.validate(); !r) usage(std::string("learner settings: ") + r.message.c_str());

  std::ifstream in(csv);
  if (!in) usage("cannot open " + csv);
  std::string line;
  if (!std::getline(in, line)) usage(csv + ": empty file");
  std::map<std::string, int> col;
  {
    std::stringstream ss(line);
    std::string name;
    for (int k = 0; std::getline(ss, name, ','); ++k) col[name] = k;
  }
  const std::array<const char*, 9> needed = {"t", "tx", "ty", "tz", "tex", "tey", "tez", "tsig", "tage"};
  std::array<int, 9> c{};
  for (std::size_t k = 0; k < needed.size(); ++k) {
    const auto it = col.find(needed[k]);
    if (it == col.end())
      usage(csv + ": no column '" + needed[k] + "' (a trajectory.csv from flytrap-mission --out is expected)");
    c[k] = it->second;
  }

  std::FILE* fits_csv = nullptr;
  if (!fits_path.empty()) {
    fits_csv = std::fopen(fits_path.c_str(), "w");
    if (!fits_csv) usage("cannot write " + fits_path);
    std::fprintf(fits_csv, "t,points,accepted,failed,rms,max_distance,coverage,phase_rms,outlier_fraction,speed,a,b\n");
  }

  mission::LearnedTargetPath path(ls);
  Truth truth;
  struct Forecast {
    std::array<double, kHorizons.size()> t;
    std::array<Eigen::Vector3d, kHorizons.size()> p;
  };
  std::vector<Forecast> forecasts;
  double first_accepted = NAN, last_t = NAN;
  long rows = 0, line_no = 1;
  std::vector<double> v;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty()) continue;
    v.clear();
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) v.push_back(std::strtod(cell.c_str(), nullptr));
    if (v.size() < col.size()) usage(csv + ": line " + std::to_string(line_no) + " has too few columns");
    const double t = v[c[0]];
    if (!std::isfinite(t) || (std::isfinite(last_t) && t < last_t))
      usage(csv + ": line " + std::to_string(line_no) + ": time not finite or going backwards");
    last_t = t;
    const Eigen::Vector3d target(v[c[1]], v[c[2]], v[c[3]]);
    if (target.allFinite()) truth.t.push_back(t), truth.p.push_back(target);
    if (t < from || t > to) continue;
    ++rows;
    mission::TrackEstimate te;
    te.position = Eigen::Vector3d(v[c[4]], v[c[5]], v[c[6]]);
    te.position_sigma = v[c[7]];
    te.age_s = v[c[8]];
    te.valid = te.started = te.position.allFinite() && std::isfinite(te.position_sigma) && std::isfinite(te.age_s);
    const int before = path.fits();
    path.observe(t, te);
    if (path.fits() == before) continue;
    const est::PathFit& f = path.learner().last_fit();
    if (fits_csv)
      std::fprintf(fits_csv, "%.3f,%d,%d,%u,%.4f,%.4f,%.3f,%.4f,%.3f,%.3f,%.3f,%.3f\n", t, f.points,
                   f.accepted ? 1 : 0, f.failed, f.rms, f.max_distance, f.coverage, f.phase_rms,
                   f.outlier_fraction, f.speed, f.curve.a, f.curve.b);
    if (!f.accepted) continue;
    if (std::isnan(first_accepted)) first_accepted = t;
    Forecast fc;
    for (std::size_t h = 0; h < kHorizons.size(); ++h) {
      fc.t[h] = t + kHorizons[h];
      fc.p[h] = path.learner().predict_target(fc.t[h]).p;
    }
    forecasts.push_back(fc);
  }
  if (fits_csv) std::fclose(fits_csv);

  std::array<Quantiles, kHorizons.size()> err;
  for (std::size_t h = 0; h < kHorizons.size(); ++h) {
    std::vector<double> e;
    for (const Forecast& fc : forecasts)
      if (Eigen::Vector3d p; truth.at(fc.t[h], p)) e.push_back((fc.p[h] - p).norm());
    err[h] = quantiles(e);
  }

  const mission::FitRejections& rj = path.rejections();
  char first_text[32] = "never";
  if (!std::isnan(first_accepted)) std::snprintf(first_text, sizeof first_text, "%.2f s", first_accepted);
  std::printf("rows %ld, refits %d, accepted %d (%.1f %%), first accepted at %s\n", rows, path.fits(),
              path.accepted_fits(), 100.0 * path.accepted_fits() / std::max(1, path.fits()),
              first_text);
  std::printf("rejected refits failing: rms %d, max distance %d, coverage %d, phase rms %d, outliers %d, "
              "non-finite %d, other %d\n",
              rj.rms, rj.max_distance, rj.coverage, rj.phase_rms, rj.outliers, rj.non_finite, rj.other);
  if (!quiet) {
    std::printf("accepted fits' prediction error against the truth [m]:\n  ahead  median    p90    max      n\n");
    for (std::size_t h = 0; h < kHorizons.size(); ++h)
      std::printf("  %3.0f s  %6.2f %6.2f %6.2f %6d\n", kHorizons[h], err[h].median, err[h].p90, err[h].max, err[h].n);
  }

  if (!json_path.empty()) {
    nlohmann::json j;
    j["csv"] = csv;
    j["rows"] = rows;
    j["path_fits"] = path.fits();
    j["path_fits_accepted"] = path.accepted_fits();
    j["first_accepted_s"] = std::isnan(first_accepted) ? nlohmann::json() : nlohmann::json(first_accepted);
    j["path_fit_rejections"] = {{"rms", rj.rms},           {"max_distance", rj.max_distance},
                                {"coverage", rj.coverage}, {"phase_rms", rj.phase_rms},
                                {"outliers", rj.outliers}, {"non_finite", rj.non_finite},
                                {"other", rj.other}};
    auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); };
    for (std::size_t h = 0; h < kHorizons.size(); ++h)
      j["prediction_error_m"].push_back({{"ahead_s", kHorizons[h]},
                                         {"median", num(err[h].median)},
                                         {"p90", num(err[h].p90)},
                                         {"max", num(err[h].max)},
                                         {"n", err[h].n}});
    std::ofstream o(json_path);
    if (!o) usage("cannot write " + json_path);
    o << j.dump(2) << "\n";
  }
  return 0;
}
