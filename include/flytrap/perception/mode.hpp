#pragma once
// The Feature Extraction System's two modes (the paper's LONG_RANGE_MODE / SHORT_RANGE_MODE).
#include <cstdint>
#include <string_view>

namespace flytrap::perception {

enum class PerceptionMode : std::uint8_t {
  LongRange,   ///< LONG_RANGE_MODE: long-range detector every frame, gimbal 10 deg up
  ShortRange,  ///< SHORT_RANGE_MODE: short-range detector every frame, gimbal centres the target
};

constexpr std::string_view to_string(PerceptionMode m) noexcept {
  return m == PerceptionMode::LongRange ? "LONG_RANGE_MODE" : "SHORT_RANGE_MODE";
}

}  // namespace flytrap::perception
