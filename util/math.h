#pragma once

// Angle constants and conversions shared by every module, so that each computes them with the
// same arithmetic: DegToRad(x) is x * kPi / 180 and RadToDeg(x) is x * 180 / kPi, evaluated left
// to right in double.

namespace dpface {

constexpr double kPi = 3.14159265358979323846;
// pi rounded to float (for float code such as MediaPipe's ROI rotations).
constexpr float kPiFloat = static_cast<float>(kPi);
static_assert(kPiFloat == 3.14159265358979323846f, "pi rounded to float once, not twice");

constexpr double DegToRad(double degrees) { return degrees * kPi / 180.0; }
constexpr double RadToDeg(double radians) { return radians * 180.0 / kPi; }

}  // namespace dpface
