#pragma once
// Error types. Bad user input throws std::invalid_argument (or a subclass) whose message says what
// was expected and what came; broken internal invariants abort with file and line (SWEPT_ASSERT).
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace swept {

/// A robot description (URDF or mesh) that cannot be used: the message names the file and element.
class RobotDescriptionError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A motion that cannot be followed (spline through an unreachable pose, a joint limit, a
/// singularity, or a jump between IK branches). Carries the reason and the path parameter s where
/// it failed.
class InfeasibleMotion : public std::runtime_error {
 public:
  InfeasibleMotion(const std::string& reason, double s)
      : std::runtime_error("infeasible motion at s=" + std::to_string(s) + ": " + reason), reason_(reason), s_(s) {}
  const std::string& reason() const { return reason_; }
  double s() const { return s_; }

 private:
  std::string reason_;
  double s_;
};

/// A number as an error message writes it (1e-07, 0.001, 1.2e+14, nan), not std::to_string's fixed
/// six decimals, which print 1e-7 as 0.000000 and 1e300 as 301 digits.
inline std::string numberText(double v) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%g", v);
  return buffer;
}

[[noreturn]] inline void assertionFailed(const char* expr, const char* file, int line) {
  std::fprintf(stderr, "swept: internal invariant broken: %s at %s:%d\n", expr, file, line);
  std::abort();
}

}  // namespace swept

#define SWEPT_ASSERT(expr) ((expr) ? (void)0 : ::swept::assertionFailed(#expr, __FILE__, __LINE__))
