#include "service_core.hpp"

#include <cmath>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "evaluator_factory.hpp"
#include "exact_service.hpp"
#include "swept/gcc_nn.hpp"
#include "request_errors.hpp"
#include "swept/error.hpp"

namespace swept::service {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

Eigen::VectorXd toVector(const std::vector<double>& v) { return Eigen::Map<const Eigen::VectorXd>(v.data(), v.size()); }

std::string modelNames(const std::vector<LoadedModel>& models) {
  std::string list;
  for (const auto& m : models) list += (list.empty() ? "" : ", ") + m.config.name + " (" + toString(m.type) + ")";
  return list;
}

}  // namespace

double measuredMae(const std::string& training_json) {
  if (training_json.empty()) return -1;
  const auto j = nlohmann::json::parse(training_json, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object()) return -1;
  // Metres first; a record in millimetres is converted.
  for (const char* key : {"measured_mae_m", "test_mae_m", "mae_m", "val_mae_m"}) {
    if (j.contains(key) && j[key].is_number()) return j[key].get<double>();
  }
  for (const char* key : {"measured_mae_mm", "test_mae_mm", "mae_mm", "val_mae_mm"}) {
    if (j.contains(key) && j[key].is_number()) return j[key].get<double>() / 1000.0;
  }
  return -1;
}

ServiceCore::ServiceCore(DaemonConfig config)
    : config_(std::move(config)),
      scenes_(config_.limits.scenes, config_.limits.scene_memory_bytes),
      started_(Clock::now()) {
  if (config_.models.empty()) throw std::invalid_argument("sweptd config: expected at least one model, got none");
  const std::string backend = resolveBackend(config_);
  std::map<std::string, std::shared_ptr<const RobotModel>> robots;
  for (const ModelConfig& mc : config_.models) {
    auto& robot = robots[mc.robot_urdf];
    if (!robot) robot = std::make_shared<const RobotModel>(RobotModel::fromUrdfFile(mc.robot_urdf));
    Network net = Network::load(mc.file);
    const MotionType type = parseMotionType(net.info.motion_type);
    try {
      net.requireCompatible(robot->urdfHash(), net.info.motion_type);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("model '" + mc.name + "' (" + mc.file + ") does not fit robot " + mc.robot_urdf + ": " +
                                  e.what());
    }
    if (net.dof != robot->dof()) {
      throw std::invalid_argument("model '" + mc.name + "' (" + mc.file + "): expected dof " + std::to_string(robot->dof()) +
                                  " of robot '" + robot->name() + "', got " + std::to_string(net.dof));
    }
    LoadedModel lm;
    lm.config = mc;
    lm.robot = robot;
    lm.type = type;
    lm.info = net.info;
    lm.dof = net.dof;
    lm.description.name = mc.name;
    lm.description.robot = net.info.robot;
    lm.description.robot_hash = net.info.robot_hash;
    lm.description.motion_type = net.info.motion_type;
    lm.description.architecture = std::to_string(net.blocks) + " blocks x " + std::to_string(net.width) +
                                  ", input x,y,z,q0[" + std::to_string(net.dof) + "],q1[" + std::to_string(net.dof) +
                                  "]" + (net.info.fp16_weights ? ", fp16 weights" : "");
    lm.description.dof = static_cast<uint32_t>(net.dof);
    lm.description.measured_mae_m = measuredMae(net.info.training);
    lm.description.training = net.info.training;
    lm.evaluator = makeEvaluator(config_, backend, std::move(net));
    models_.push_back(std::move(lm));
  }
}

ServiceCore::~ServiceCore() = default;

Answer ServiceCore::handle(const std::string& client, const Call& call) {
  try {
    if (const auto* s = std::get_if<SceneCall>(&call)) return scene(client, *s);
    if (const auto* e = std::get_if<EvaluateCall>(&call)) return evaluate(client, *e);
    if (const auto* f = std::get_if<FindFreeCall>(&call)) return findFirstFree(client, *f);
    return info();
  } catch (const NotFoundError& e) {
    return refusal(call, {StatusCode::NotFound, e.what()});
  } catch (const LimitError& e) {
    return refusal(call, {StatusCode::ResourceExhausted, e.what()});
  } catch (const InfeasibleMotion& e) {
    return refusal(call, {StatusCode::Infeasible, e.what()});
  } catch (const std::invalid_argument& e) {
    return refusal(call, {StatusCode::InvalidArgument, e.what()});
  } catch (const std::bad_alloc&) {
    return refusal(call, {StatusCode::ResourceExhausted, "out of memory serving this request"});
  } catch (const std::exception& e) {
    return refusal(call, {StatusCode::Internal, e.what()});
  }
}

InfoAnswer ServiceCore::info() const {
  InfoAnswer a;
  for (const auto& m : models_) a.models.push_back(m.description);
  a.device = models_.front().evaluator->name();
  a.exact_checker = describeExact(config_.exact);
  a.scenes_cached = scenes_.count();
  a.scene_bytes = scenes_.bytes();
  a.scene_bytes_limit = scenes_.byteLimit();
  a.points_per_scene_limit = config_.limits.points_per_scene;
  a.motions_per_request_limit = config_.limits.motions_per_request;
  a.uptime_s = std::chrono::duration<double>(Clock::now() - started_).count();
  return a;
}

SceneAnswer ServiceCore::scene(const std::string& client, const SceneCall& call) {
  if (call.scene_id.empty()) throw std::invalid_argument("scene id: expected 1..64 characters, got an empty id");
  SceneAnswer a;
  a.status = call.op == SceneOp::Drop ? scenes_.drop(client, call.scene_id) : [&] {
    auto built = buildScene(call.scene, config_.limits);
    std::vector<const RobotModel*> robots;
    for (const auto& m : models_) robots.push_back(m.robot.get());
    built->exact = buildCheckers(*built, robots, config_.exact);
    if (built->exact) built->bytes += built->exact->bytes_estimate;
    a.points = static_cast<uint32_t>(built->cloud.rows());
    a.bytes = built->bytes;
    return scenes_.put(client, call.scene_id, std::move(built), call.op == SceneOp::Replace);
  }();
  if (a.status.code == StatusCode::NotFound) a.status.message += " (cached: " + scenes_.idsOf(client) + ")";
  a.scenes_cached = scenes_.countOf(client);
  return a;
}

std::vector<std::vector<int>> ServiceCore::resolveMotions(const std::vector<MotionSpec>& motions,
                                                          const std::string& model_name) const {
  if (motions.empty()) throw std::invalid_argument("motions: expected at least 1 motion, got none");
  if (motions.size() > config_.limits.motions_per_request) {
    throw LimitError("motions: expected at most " + std::to_string(config_.limits.motions_per_request) +
                     " per request (limits.motions_per_request), got " + std::to_string(motions.size()));
  }
  int named = -1;
  if (!model_name.empty()) {
    for (size_t i = 0; i < models_.size(); ++i) {
      if (models_[i].config.name == model_name) named = static_cast<int>(i);
    }
    if (named < 0) throw NotFoundError("model '" + model_name + "' is not loaded (loaded: " + modelNames(models_) + ")");
  }
  auto modelFor = [&](MotionType type, const std::string& what) {
    if (named >= 0) {
      if (models_[named].type != type) {
        throw std::invalid_argument(what + ": model '" + model_name + "' evaluates " + toString(models_[named].type) +
                                    " segments, got a " + toString(type) + " segment");
      }
      return named;
    }
    for (size_t i = 0; i < models_.size(); ++i) {
      if (models_[i].type == type) return static_cast<int>(i);
    }
    throw NotFoundError(what + ": no " + std::string(toString(type)) + " model is loaded (loaded: " + modelNames(models_) + ")");
  };

  std::vector<std::vector<int>> segment_models(motions.size());
  for (size_t m = 0; m < motions.size(); ++m) {
    const MotionSpec& spec = motions[m];
    const std::string what = "motion " + std::to_string(m);
    const int type = static_cast<int>(spec.type);
    if (type < 0 || type > 2) {
      throw std::invalid_argument(what + " type: expected LINEAR, SPLINE or COMPOSITE, got " + std::to_string(type));
    }
    const bool composite = spec.type == MotionType::Composite;
    if (spec.segments.empty()) throw std::invalid_argument(what + ": expected at least one segment, got none");
    if (!composite && spec.segments.size() != 1) {
      throw std::invalid_argument(what + ": a " + std::string(toString(spec.type)) +
                                  " motion has exactly one segment, got " + std::to_string(spec.segments.size()));
    }
    if (spec.segments.size() > config_.limits.segments_per_motion) {
      throw LimitError(what + ": expected at most " + std::to_string(config_.limits.segments_per_motion) +
                       " segments (limits.segments_per_motion), got " + std::to_string(spec.segments.size()));
    }
    // Validate joint values through Path::make's own checks (count, finite, limits, via points
    // chaining), on a linear stand-in with one step so that no spline IK runs here.
    CompositeMotion stand_in;
    const RobotModel* robot = nullptr;
    for (size_t s = 0; s < spec.segments.size(); ++s) {
      const SegmentSpec& seg = spec.segments[s];
      const std::string swhat = what + " segment " + std::to_string(s);
      const int stype = static_cast<int>(seg.type);
      if (stype != 0 && stype != 1) {
        throw std::invalid_argument(swhat + " type: expected LINEAR or SPLINE, got " +
                                    (stype == 2 ? std::string("COMPOSITE") : std::to_string(stype)));
      }
      if (!composite && seg.type != spec.type) {
        throw std::invalid_argument(swhat + " type: a " + std::string(toString(spec.type)) + " motion's segment is " +
                                    toString(spec.type) + ", got " + toString(seg.type));
      }
      const int model = modelFor(seg.type, swhat);
      if (robot && robot != models_[model].robot.get()) {
        throw std::invalid_argument(swhat + ": every segment of a motion must use models of one robot; got '" +
                                    robot->name() + "' and '" + models_[model].robot->name() + "'");
      }
      robot = models_[model].robot.get();
      segment_models[m].push_back(model);
      stand_in.segments.push_back(LinearMotion{toVector(seg.q0), toVector(seg.q1)});
    }
    PathOptions one_step;
    one_step.linear_steps = 1;
    try {
      if (composite) {
        Path::make(*robot, stand_in, one_step);
      } else {
        Path::make(*robot, std::get<LinearMotion>(stand_in.segments.front()), one_step);
      }
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(what + ": " + e.what());
    }
  }
  return segment_models;
}

EvaluateAnswer ServiceCore::evaluate(const std::string& client, const EvaluateCall& call) {
  const auto t0 = Clock::now();
  const auto scene = scenes_.find(client, call.scene_id);
  if (!scene) {
    throw NotFoundError("scene '" + call.scene_id + "' is not cached for this client (cached: " + scenes_.idsOf(client) + ")");
  }
  const auto segment_models = resolveMotions(call.motions, call.model);

  EvaluateAnswer a;
  a.motions.assign(call.motions.size(), MotionClearanceAnswer{std::numeric_limits<float>::infinity(), 0, {0, 0, 0}, 0});
  for (size_t model = 0; model < models_.size(); ++model) {
    struct Row {
      uint32_t motion, segment;
    };
    std::vector<Row> rows;
    for (size_t m = 0; m < call.motions.size(); ++m) {
      for (size_t s = 0; s < segment_models[m].size(); ++s) {
        if (segment_models[m][s] == static_cast<int>(model)) rows.push_back({uint32_t(m), uint32_t(s)});
      }
    }
    if (rows.empty()) continue;
    const int dof = models_[model].dof;
    MotionBatch batch(static_cast<Eigen::Index>(rows.size()), 2 * dof);
    for (size_t r = 0; r < rows.size(); ++r) {
      const SegmentSpec& seg = call.motions[rows[r].motion].segments[rows[r].segment];
      for (int j = 0; j < dof; ++j) {
        batch(r, j) = static_cast<float>(seg.q0[j]);
        batch(r, dof + j) = static_cast<float>(seg.q1[j]);
      }
    }
    const EvaluateResult result = models_[model].evaluator->evaluate(scene->cloud, batch);
    SWEPT_ASSERT(result.motions.size() == rows.size());
    for (size_t r = 0; r < rows.size(); ++r) {
      const MotionClearance& c = result.motions[r];
      auto& out = a.motions[rows[r].motion];
      if (c.distance < out.clearance) {
        SWEPT_ASSERT(c.point >= 0 && c.point < scene->cloud.rows());
        out.clearance = c.distance;
        out.point_index = static_cast<uint32_t>(c.point);
        out.point = {scene->cloud(c.point, 0), scene->cloud(c.point, 1), scene->cloud(c.point, 2)};
        out.segment_index = rows[r].segment;
      }
    }
  }
  a.timings.compute_ms = msSince(t0);
  return a;
}

FindFreeAnswer ServiceCore::findFirstFree(const std::string& client, const FindFreeCall& call) {
  const auto t0 = Clock::now();
  const auto scene = scenes_.find(client, call.scene_id);
  if (!scene) {
    throw NotFoundError("scene '" + call.scene_id + "' is not cached for this client (cached: " + scenes_.idsOf(client) + ")");
  }
  if (!std::isfinite(call.margin) || call.margin < 0) {
    throw std::invalid_argument("margin: expected a finite value >= 0 m, got " + std::to_string(call.margin));
  }
  const auto segment_models = resolveMotions(call.motions, call.model);
  const RobotModel* robot = models_[segment_models[0][0]].robot.get();
  std::vector<Motion> motions;
  std::vector<ClearanceEvaluator*> row_evaluator;  // networkRows order: motion by motion, segment by segment
  for (size_t m = 0; m < call.motions.size(); ++m) {
    const MotionSpec& spec = call.motions[m];
    if (models_[segment_models[m][0]].robot.get() != robot) {
      throw std::invalid_argument("motion " + std::to_string(m) + ": every motion of a FindFirstFree request must be for one robot; got '" +
                                  robot->name() + "' and '" + models_[segment_models[m][0]].robot->name() + "'");
    }
    std::vector<Segment> segments;
    for (size_t s = 0; s < spec.segments.size(); ++s) {
      const SegmentSpec& seg = spec.segments[s];
      if (seg.type == MotionType::Linear) {
        segments.push_back(LinearMotion{toVector(seg.q0), toVector(seg.q1)});
      } else {
        segments.push_back(SplineMotion{toVector(seg.q0), toVector(seg.q1)});
      }
      row_evaluator.push_back(models_[segment_models[m][s]].evaluator.get());
    }
    if (spec.type == MotionType::Composite) {
      motions.push_back(CompositeMotion{std::move(segments)});
    } else if (spec.type == MotionType::Linear) {
      motions.push_back(std::get<LinearMotion>(segments.front()));
    } else {
      motions.push_back(std::get<SplineMotion>(segments.front()));
    }
  }
  ExactChecker* checker = scene->exact ? scene->exact->forRobot(robot) : nullptr;
  if (!checker) {
    throw std::invalid_argument("scene '" + call.scene_id +
                                "': FindFirstFree needs geometry for the exact checker; upload boxes, meshes or "
                                "cloud_for_exact with it");
  }
  SegmentRouter router(std::move(row_evaluator));
  GccOptions options;
  options.margin = call.margin;
  options.mode = parseCheckMode(config_.exact.mode);
  options.network = NetworkCallMode::Batch;
  GccNn gcc(*checker, router, options);
  const GccOutcome outcome = gcc.run(motions, scene->cloud);
  FindFreeAnswer a;
  a.found = outcome.motion.has_value();
  if (a.found) {
    a.motion_index = static_cast<uint32_t>(*outcome.motion);
    // Decision mode proves "> margin" without measuring a clearance: NaN says so.
    a.exact_clearance = outcome.clearance.value_or(std::numeric_limits<double>::quiet_NaN());
    a.predicted_clearance = gcc.predictions()[*outcome.motion];
  }
  a.exact_checks = static_cast<uint32_t>(outcome.exact_checks);
  a.motions_evaluated = static_cast<uint32_t>(outcome.network_checks);
  a.network_ms = outcome.network_seconds * 1e3;
  a.exact_ms = outcome.exact_seconds * 1e3;
  a.timings.compute_ms = msSince(t0);
  return a;
}

}  // namespace swept::service
