// The DDS-free parts of swept_client/messages.hpp, linked by the client library and by sweptd's
// core (swept_service_core) alike.
#include "swept_client/messages.hpp"

namespace swept::service {

const char* toString(StatusCode code) {
  switch (code) {
    case StatusCode::Ok: return "ok";
    case StatusCode::InvalidArgument: return "invalid_argument";
    case StatusCode::NotFound: return "not_found";
    case StatusCode::AlreadyExists: return "already_exists";
    case StatusCode::ResourceExhausted: return "resource_exhausted";
    case StatusCode::DeadlineExceeded: return "deadline_exceeded";
    case StatusCode::ShuttingDown: return "shutting_down";
    case StatusCode::Infeasible: return "infeasible";
    case StatusCode::Internal: return "internal";
    case StatusCode::NoReply: return "no_reply";
  }
  return "unknown";
}

MotionSpec MotionSpec::from(const Motion& motion) {
  MotionSpec spec;
  spec.type = typeOf(motion);
  forEachSegment(motion, [&](const auto& segment) {
    SegmentSpec seg;
    seg.type = MotionTraits<std::decay_t<decltype(segment)>>::type;
    seg.q0.assign(segment.q0.data(), segment.q0.data() + segment.q0.size());
    seg.q1.assign(segment.q1.data(), segment.q1.data() + segment.q1.size());
    spec.segments.push_back(std::move(seg));
  });
  return spec;
}

const Status& statusOf(const Answer& answer) {
  return std::visit([](const auto& a) -> const Status& { return a.status; }, answer);
}
Status& statusOf(Answer& answer) {
  return std::visit([](auto& a) -> Status& { return a.status; }, answer);
}

Answer refusal(const Call& call, Status status) {
  return std::visit(
      [&](const auto& c) -> Answer { return withStatus<typename CallTraits<std::decay_t<decltype(c)>>::Answer>(std::move(status)); },
      call);
}

const char* kindName(const Call& call) {
  return std::visit([](const auto& c) { return CallTraits<std::decay_t<decltype(c)>>::name; }, call);
}

bool answers(const Answer& answer, const Call& call) {
  return std::visit(
      [&](const auto& c) { return std::holds_alternative<typename CallTraits<std::decay_t<decltype(c)>>::Answer>(answer); },
      call);
}

}  // namespace swept::service
