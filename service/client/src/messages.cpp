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
  auto segmentOf = [](const Segment& segment) {
    SegmentSpec spec;
    const bool linear = std::holds_alternative<LinearMotion>(segment);
    spec.type = linear ? MotionType::Linear : MotionType::Spline;
    const Eigen::VectorXd& q0 = linear ? std::get<LinearMotion>(segment).q0 : std::get<SplineMotion>(segment).q0;
    const Eigen::VectorXd& q1 = linear ? std::get<LinearMotion>(segment).q1 : std::get<SplineMotion>(segment).q1;
    spec.q0.assign(q0.data(), q0.data() + q0.size());
    spec.q1.assign(q1.data(), q1.data() + q1.size());
    return spec;
  };
  MotionSpec spec;
  spec.type = typeOf(motion);
  if (const auto* c = std::get_if<CompositeMotion>(&motion)) {
    for (const auto& s : c->segments) spec.segments.push_back(segmentOf(s));
  } else if (const auto* l = std::get_if<LinearMotion>(&motion)) {
    spec.segments.push_back(segmentOf(Segment{*l}));
  } else {
    spec.segments.push_back(segmentOf(Segment{std::get<SplineMotion>(motion)}));
  }
  return spec;
}

const Status& statusOf(const Answer& answer) {
  return std::visit([](const auto& a) -> const Status& { return a.status; }, answer);
}
Status& statusOf(Answer& answer) {
  return std::visit([](auto& a) -> Status& { return a.status; }, answer);
}

Answer refusal(const Call& call, Status status) {
  switch (call.index()) {
    case 0: return withStatus<SceneAnswer>(std::move(status));
    case 1: return withStatus<EvaluateAnswer>(std::move(status));
    case 2: return withStatus<FindFreeAnswer>(std::move(status));
    default: return withStatus<InfoAnswer>(std::move(status));
  }
}

const char* kindName(const Call& call) {
  static const char* names[] = {"scene", "evaluate", "find_first_free", "info"};
  return names[call.index()];
}

}  // namespace swept::service
