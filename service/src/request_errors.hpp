#pragma once
// Bad input that is not merely malformed: ServiceCore answers these with their own status codes
// (NOT_FOUND, RESOURCE_EXHAUSTED) instead of INVALID_ARGUMENT. Still std::invalid_argument, as
// every bad input is.
#include <stdexcept>

namespace swept::service {

/// An unknown scene or model.
class NotFoundError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A configured limit was passed (points per scene, motions per request, segments per motion).
class LimitError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

}  // namespace swept::service
