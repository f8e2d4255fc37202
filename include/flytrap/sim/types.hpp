#pragma once
// flytrap::sim - plain data types shared by the Challenge 1 world: vehicle commands, truth
// states, sensor samples, detections and events. Eigen only; fixed capacities (no allocation).
//
// Frames and units (see docs/simulator.md): world ENU with the origin at the arena's south-west
// corner on the ground (x along the 100 m side, y along the 40 m side, z up); body FLU; SI units,
// radians, seconds. Rotations are body->world, R = Rz(yaw) Ry(pitch) Rx(roll) (core/rotation.hpp).

#include <array>
#include <cassert>
#include <cstddef>
#include <cstdint>

#include <Eigen/Core>

namespace flytrap::sim {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Vec4 = Eigen::Vector4d;
using Mat3 = Eigen::Matrix3d;

/// A vector with inline storage and a fixed capacity: push_back beyond capacity is refused
/// (returns false) rather than allocating.
template <class T, std::size_t N>
class StaticVector {
 public:
  static constexpr std::size_t capacity() noexcept { return N; }
  [[nodiscard]] std::size_t size() const noexcept { return size_; }
  [[nodiscard]] bool empty() const noexcept { return size_ == 0; }
  void clear() noexcept { size_ = 0; }
  bool push_back(const T& v) noexcept {
    if (size_ >= N) return false;
    data_[size_++] = v;
    return true;
  }
  T& operator[](std::size_t i) noexcept { assert(i < size_); return data_[i]; }
  const T& operator[](std::size_t i) const noexcept { assert(i < size_); return data_[i]; }
  T* begin() noexcept { return data_.data(); }
  T* end() noexcept { return data_.data() + size_; }
  const T* begin() const noexcept { return data_.data(); }
  const T* end() const noexcept { return data_.data() + size_; }
  const T& back() const noexcept { assert(size_ > 0); return data_[size_ - 1]; }

 private:
  std::array<T, N> data_{};
  std::size_t size_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Commands (what the flight controller / mission sends each step)

/// The DJI-style attitude interface the NMPC drives (paper Sec. "Motion Control System"):
/// roll and pitch references [rad], yaw rate [rad/s], collective thrust [N].
struct AttitudeCommand {
  double roll = 0.0;
  double pitch = 0.0;
  double yaw_rate = 0.0;
  double thrust = 0.0;
};

/// Gimbal references: world-stabilized angles of the camera (camera frame FLU, x = optical axis).
/// Camera rotation = Rz(yaw) Ry(-elevation) Rx(roll): elevation > 0 points the camera UP (an FLU
/// pitch > 0 would point it down). yaw is the absolute ENU heading of the optical axis.
struct GimbalCommand {
  double roll = 0.0;       ///< [rad]
  double elevation = 0.0;  ///< [rad], camera up positive (the paper's "camera 10 degrees up")
  double yaw = 0.0;        ///< [rad], ENU heading of the optical axis
};

struct Command {
  AttitudeCommand attitude;
  GimbalCommand gimbal;
  bool short_range_detector = true;  ///< the FSM switches the detectors on and off
  bool long_range_detector = true;
};

// ---------------------------------------------------------------------------------------------
// Truth

struct InterceptorState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();  ///< world, last evaluated (includes gravity)
  double roll = 0.0, pitch = 0.0, yaw = 0.0;               ///< [rad]
  double roll_rate = 0.0, pitch_rate = 0.0, yaw_rate = 0.0;  ///< Euler-angle rates [rad/s]
  Vec3 body_rates = Vec3::Zero();  ///< body angular velocity (FLU) [rad/s]
  double thrust = 0.0;             ///< actual thrust after the motor lag [N]
  double mass = 0.0;               ///< [kg] (grows by the ball's mass when it is caught)
  bool on_ground = true;
  Mat3 rotation = Mat3::Identity();  ///< body -> world
};

/// The target UAV's exact kinematic state (analytic path: exact derivatives).
struct TargetState {
  double t = 0.0;
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  double speed = 0.0;
  double arc_length = 0.0;  ///< distance flown along the nominal path since t = 0 [m]
};

struct BallState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 attach_point = Vec3::Zero();  ///< tether attachment under the target (while attached)
  bool attached = true;              ///< hanging on the tether
  bool captured = false;             ///< inside the gripper (moves with the interceptor)
};

struct Balloon {
  Vec3 pole_base = Vec3::Zero();  ///< on the ground
  double pole_height = 0.0;       ///< [m]
  Vec3 center = Vec3::Zero();     ///< balloon centre = pole top + radius
  double radius = 0.0;
  bool popped = false;
  double popped_time = -1.0;
};

inline constexpr std::size_t kMaxBalloons = 16;

// ---------------------------------------------------------------------------------------------
// Sensors. `stamp` is the time of the measurement (truth sampled then); a sample appears in the
// step output at stamp + delay (its arrival), which is also stored.

struct ImuSample {
  double stamp = 0.0;
  double arrival = 0.0;
  Vec3 accel = Vec3::Zero();  ///< specific force, body FLU [m/s^2] (reads +g up at rest)
  Vec3 gyro = Vec3::Zero();   ///< body rates [rad/s]
};

struct RtkSample {
  double stamp = 0.0;
  double arrival = 0.0;
  Vec3 position = Vec3::Zero();  ///< world ENU of the antenna = CoM [m]
  double sigma = 0.0;            ///< configured 1-sigma noise per axis [m]
};

struct VioSample {
  double stamp = 0.0;
  double arrival = 0.0;
  Vec3 velocity = Vec3::Zero();  ///< world ENU velocity [m/s]
  double sigma = 0.0;
};

struct SonarSample {
  double stamp = 0.0;
  double arrival = 0.0;
  double range = 0.0;  ///< along body -z to the ground [m]
  bool valid = false;  ///< false when out of the sonar's range (range then holds max_range)
};

// ---------------------------------------------------------------------------------------------
// Camera detections (sim-side structs: flytrap::perception defines its own consumer types).

enum class ObjectClass : std::uint8_t { Uav = 0, Ball = 1, Balloon = 2 };
enum class DetectorKind : std::uint8_t { LongRange = 0, ShortRange = 1 };

/// One detection. Short-range: `box` = [x_min, y_min, x_max, y_max] in pixels (u right, v down,
/// origin at the top-left corner), `point` = box centre. Long-range: `point` only (box = the
/// degenerate [u, v, u, v]). `truth_id` is for evaluation and logging only: -1 false positive,
/// 0 target UAV, 1 ball, 2 + k balloon k.
struct Detection {
  ObjectClass object_class = ObjectClass::Uav;
  double confidence = 0.0;
  Vec4 box = Vec4::Zero();
  Vec2 point = Vec2::Zero();
  int truth_id = -1;
};

inline constexpr std::size_t kMaxDetectionsPerFrame = 12;

/// All detections of one processed camera frame.
struct DetectionFrame {
  DetectorKind kind = DetectorKind::ShortRange;
  double stamp = 0.0;    ///< image capture time
  double arrival = 0.0;  ///< stamp + detector latency
  /// Camera attitude at capture (camera FLU -> world) as the gimbal encoders + IMU report it,
  /// and the camera's world position at capture (truth; the mission should use its estimate).
  Mat3 camera_rotation = Mat3::Identity();
  Vec3 camera_position = Vec3::Zero();
  StaticVector<Detection, kMaxDetectionsPerFrame> detections;
};

// ---------------------------------------------------------------------------------------------
// Events of one step, and cumulative statistics.

struct Events {
  bool target_collision = false;    ///< interceptor hull overlaps the target body cylinder
  bool tether_contact = false;      ///< the tether crosses the hull outside the gripper opening
  bool geofence_violation = false;  ///< the interceptor is outside the geofence now
  bool geofence_entry = false;      ///< ... and was inside at the previous step (a new violation)
  bool ball_captured = false;       ///< the ball entered the cage slowly enough this step
  bool capture_rejected = false;    ///< it entered too fast and bounced out
  bool successful_catch = false;    ///< the upward laser reports the ball (paper's SUCCESSFUL_CATCH)
  bool pole_collision = false;      ///< the hull hit a balloon pole
  bool ground_contact = false;      ///< touched the ground this step
  bool hard_landing = false;        ///< touched down faster than the crash limit
  StaticVector<int, kMaxBalloons> balloons_popped;  ///< indices popped this step
};

struct WorldStats {
  int target_collisions = 0;    ///< counted on entry (rising edge)
  int tether_contacts = 0;
  int geofence_violations = 0;  ///< number of exits from the geofence
  double time_outside_geofence = 0.0;
  int capture_rejections = 0;
  int balloons_popped = 0;
  int hard_landings = 0;
  int pole_collisions = 0;
  double catch_time = -1.0;          ///< time of the laser report (-1: not caught)
  double capture_relative_speed = -1.0;  ///< ball vs interceptor speed when it entered the cage [m/s]
  double min_target_clearance = 1e9; ///< min gap between hull and target body [m] (<0: overlap)
  double min_ball_distance = 1e9;    ///< min distance ball centre - cage centre [m]
  double peak_speed = 0.0;           ///< of the interceptor [m/s]
};

inline constexpr std::size_t kMaxTicksPerStep = 40;  ///< step(dt) accepts dt <= 40 physics ticks

/// Everything the sensors delivered (arrival time in (t_begin, t_end]) during one step.
struct StepOutput {
  double t_begin = 0.0;
  double t_end = 0.0;
  StaticVector<ImuSample, kMaxTicksPerStep + 2> imu;
  StaticVector<RtkSample, 4> rtk;
  StaticVector<VioSample, 8> vio;
  StaticVector<SonarSample, 8> sonar;
  StaticVector<DetectionFrame, 8> frames;  ///< both detectors over up to 40 ticks: <= 6
  Events events;
  void clear() noexcept {
    imu.clear(); rtk.clear(); vio.clear(); sonar.clear(); frames.clear();
    events = Events{};
  }
};

}  // namespace flytrap::sim
