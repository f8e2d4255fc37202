// flytrap-detections-replay: replay a darknet/YOLO-style CSV of detections
// (frame, class, confidence, box) through the perception adapters into world-frame target
// estimates, filtered by est::TargetFilter.
//
//   flytrap-detections-replay --csv detections.csv [--fps 30] [--box-format xywh|xyxy]
//       [--vehicle x,y,z] [--yaw-deg 0] [--gimbal-pitch-deg -10] [--gimbal-yaw-deg 0]
//       [--model cv|ca] [--method fused|trig|epnp] [--json out.json] [--quiet]
//
// CSV rows: frame,class,confidence,a,b,c,d with (a,b,c,d) = (left, top, width, height) for
// xywh (darknet's -ext_output) or (x_min, y_min, x_max, y_max) for xyxy; '#' lines are comments.
// Rows with unknown classes, NaN, zero-size boxes or boxes outside the image are rejected and
// counted (the run continues). The vehicle and gimbal are static (a replay has no odometry).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "flytrap/estimation/target_filter.hpp"
#include "flytrap/perception/box_ranging.hpp"
#include "flytrap/perception/camera.hpp"

using namespace flytrap;
using namespace flytrap::perception;

namespace {
[[noreturn]] void usage(const char* msg) {
  std::fprintf(stderr, "error: %s\nusage: flytrap-detections-replay --csv FILE [--fps 30] "
               "[--box-format xywh|xyxy] [--vehicle x,y,z] [--yaw-deg D] [--gimbal-pitch-deg D] "
               "[--gimbal-yaw-deg D] [--model cv|ca] [--method fused|trig|epnp] [--json FILE] "
               "[--quiet]\n", msg);
  std::exit(2);
}
std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(item);
  return out;
}
double to_double(const std::string& s, bool& ok) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  ok = end != s.c_str();
  while (ok && *end == ' ') ++end;
  ok = ok && *end == '\0';
  return v;
}
}  // namespace

int main(int argc, char** argv) {
  std::string csv, json_path, box_format = "xywh", model = "cv", method = "fused";
  double fps = 30, yaw_deg = 0, gpitch_deg = -10, gyaw_deg = 0;
  Eigen::Vector3d vehicle(0, 0, 3);
  bool quiet = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) usage(("missing value for " + a).c_str());
      return argv[++i];
    };
    bool ok = true;
    if (a == "--csv") csv = next();
    else if (a == "--json") json_path = next();
    else if (a == "--fps") fps = to_double(next(), ok);
    else if (a == "--box-format") box_format = next();
    else if (a == "--model") model = next();
    else if (a == "--method") method = next();
    else if (a == "--yaw-deg") yaw_deg = to_double(next(), ok);
    else if (a == "--gimbal-pitch-deg") gpitch_deg = to_double(next(), ok);
    else if (a == "--gimbal-yaw-deg") gyaw_deg = to_double(next(), ok);
    else if (a == "--quiet") quiet = true;
    else if (a == "--vehicle") {
      const auto p = split(next(), ',');
      if (p.size() != 3) usage("--vehicle needs x,y,z");
      for (int k = 0; k < 3 && ok; ++k) vehicle[k] = to_double(p[k], ok);
    } else usage(("unknown option " + a).c_str());
    if (!ok) usage(("bad number for " + a).c_str());
  }
  if (csv.empty()) usage("--csv is required");
  if (!(fps > 0)) usage("--fps must be > 0");
  if (box_format != "xywh" && box_format != "xyxy") usage("--box-format must be xywh or xyxy");
  if (model != "cv" && model != "ca") usage("--model must be cv or ca");
  std::ifstream in(csv);
  if (!in) usage(("cannot open " + csv).c_str());

  const Camera cam;  // the paper's 84 deg, 1280 x 720
  LocalizerSettings ls;
  if (method == "trig") ls.method = RangingMethod::Trigonometry;
  else if (method == "epnp") ls.method = RangingMethod::Epnp;
  else if (method != "fused") usage("--method must be fused, trig or epnp");
  TargetLocalizer loc(cam, ls);
  est::TargetFilterSettings ts;
  ts.model = model == "ca" ? est::MotionModel::ConstantAcceleration : est::MotionModel::ConstantVelocity;
  est::TargetFilter kf(ts);
  const Pose T_wc = camera_pose(vehicle, quaternion_from_euler(0.0, 0.0, deg2rad(yaw_deg)),
                                {0, deg2rad(gpitch_deg), deg2rad(gyaw_deg)});

  nlohmann::json out;
  out["csv"] = csv;
  out["estimates"] = nlohmann::json::array();
  std::map<std::string, int> reasons;
  long rows = 0, accepted = 0, rejected = 0, filter_rejected = 0;
  std::string line;
  long line_no = 0;
  if (!quiet) std::printf("frame  t[s]   class    range[m]  world x y z [m]          track x y z [m]          track v [m/s]\n");
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    ++rows;
    const auto f = split(line, ',');
    auto reject = [&](const std::string& why) {
      ++rejected;
      ++reasons[why];
      if (!quiet) std::printf("line %ld rejected: %s\n", line_no, why.c_str());
    };
    if (f.size() != 7) { reject("malformed row"); continue; }
    bool ok = true, all = true;
    double v[6];
    v[0] = to_double(f[0], ok); all &= ok;
    for (int k = 2; k < 7; ++k) { v[k - 1] = to_double(f[k], ok); all &= ok; }
    if (!all) { reject("malformed number"); continue; }
    Detection d;
    if (Result r = parse_object_class(f[1], d.cls); !r) { reject(r.message.c_str()); continue; }
    d.stamp = Stamp(v[0] / fps);
    d.confidence = v[1];
    d.box = box_format == "xywh" ? BoundingBox{v[2], v[3], v[2] + v[4], v[3] + v[5]}
                                 : BoundingBox{v[2], v[3], v[4], v[5]};
    TargetMeasurement m;
    if (Result r = loc.localize(d, T_wc, m); !r) {
      std::string why = r.message.c_str();
      reject(why.substr(0, why.find(" [")).substr(0, why.find(" (")));
      continue;
    }
    ++accepted;
    const Result fr = kf.update(m.stamp, m.position, m.covariance);
    if (!fr) ++filter_rejected;
    const est::TargetPrediction p = kf.predict(m.stamp);
    if (!quiet)
      std::printf("%5.0f %6.3f  %-8s %7.2f  %7.2f %6.2f %6.2f   %7.2f %6.2f %6.2f   %6.2f %6.2f %6.2f%s\n",
                  v[0], m.stamp.sec, std::string(to_string(m.cls)).c_str(), m.range, m.position.x(),
                  m.position.y(), m.position.z(), p.position.x(), p.position.y(), p.position.z(),
                  p.velocity.x(), p.velocity.y(), p.velocity.z(), fr ? "" : "  (gated)");
    out["estimates"].push_back({{"frame", v[0]}, {"t", m.stamp.sec}, {"class", std::string(to_string(m.cls))},
                                {"confidence", m.confidence}, {"range", m.range},
                                {"position", {m.position.x(), m.position.y(), m.position.z()}},
                                {"track_position", {p.position.x(), p.position.y(), p.position.z()}},
                                {"track_velocity", {p.velocity.x(), p.velocity.y(), p.velocity.z()}},
                                {"filter_status", std::string(to_string(fr.status))}});
  }
  out["rows"] = rows;
  out["accepted"] = accepted;
  out["rejected"] = rejected;
  out["filter_rejected"] = filter_rejected;
  out["rejected_reasons"] = reasons;
  std::printf("rows %ld: accepted %ld, rejected %ld, gated by the track filter %ld\n", rows, accepted,
              rejected, filter_rejected);
  if (kf.has_track()) {
    const auto s = kf.state();
    std::printf("final track: p = (%.2f, %.2f, %.2f) m, v = (%.2f, %.2f, %.2f) m/s\n", s[0], s[1], s[2],
                s[3], s[4], s[5]);
    out["final_track"] = {{"position", {s[0], s[1], s[2]}}, {"velocity", {s[3], s[4], s[5]}}};
  }
  if (!json_path.empty()) {
    std::ofstream o(json_path);
    if (!o) { std::fprintf(stderr, "cannot write %s\n", json_path.c_str()); return 1; }
    o << out.dump(2) << "\n";
  }
  return accepted > 0 ? 0 : 1;
}
