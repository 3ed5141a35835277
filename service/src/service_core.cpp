#include "service_core.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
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

// A wire joint vector as the library's; checkConfiguration names the field for a wrong count, a
// value that is not finite or one outside the joint's limits.
Eigen::VectorXd toVector(const std::vector<double>& v, const RobotModel& robot, const std::string& what) {
  Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
  robot.checkConfiguration(q, what);
  return q;
}

const Eigen::VectorXd& goalOfSegment(const Segment& s) {
  return std::visit([](const auto& m) -> const Eigen::VectorXd& { return m.q1; }, s);
}

// Motion types as the wire spells them (MOTION_LINEAR is "LINEAR" in messages).
std::string wireTypeName(MotionType type) {
  if (!isMotionType(type)) return std::to_string(static_cast<int>(type));
  std::string name = toString(type);
  for (char& c : name) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return name;
}
std::string wireTypeList(bool segments_only) {
  const std::vector<MotionType> types = motionTypes(segments_only);
  std::string list;
  for (size_t i = 0; i < types.size(); ++i) {
    list += (i == 0 ? "" : i + 1 == types.size() ? " or " : ", ") + wireTypeName(types[i]);
  }
  return list;
}

std::string modelNames(const std::vector<LoadedModel>& models) {
  std::string list;
  for (const auto& m : models) list += (list.empty() ? "" : ", ") + m.config.name + " (" + toString(m.type) + ")";
  return list;
}

// The error answer for an exception out of serving `call` (std::current_exception()).
Answer refusalFor(const Call& call, std::exception_ptr error) {
  try {
    std::rethrow_exception(error);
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
  } catch (...) {
    return refusal(call, {StatusCode::Internal, "unknown exception serving this request"});
  }
}

}  // namespace

ServiceCore::ServiceCore(DaemonConfig config)
    : config_(std::move(config)),
      scenes_(config_.limits.scenes, config_.limits.scene_memory_bytes),
      started_(Clock::now()) {
  if (config_.models.empty()) throw std::invalid_argument("sweptd config: expected at least one model, got none");
  if (const auto& slack = config_.cull.first_loop_slack_m; slack && !(*slack >= 0 && *slack <= 1)) {
    throw std::invalid_argument("sweptd config cull.first_loop_slack_m: expected a value in [0, 1] m, got " +
                                numberText(*slack));
  }
  if (config_.cull.lookahead < 1 || config_.cull.lookahead > 64) {
    throw std::invalid_argument("sweptd config cull.lookahead: expected 1..64 motions per settled call, got " +
                                std::to_string(config_.cull.lookahead));
  }
  if (config_.workers < 1 || config_.workers > 256) {
    throw std::invalid_argument("sweptd config workers: expected 1..256, got " + std::to_string(config_.workers));
  }
  const std::string backend = resolveBackend(config_);
  // The Vulkan engine owns one device queue: one evaluator set, requests take turns on it.
  const int sets = backend == "vulkan" ? 1 : config_.workers;
  // Its requests are batched instead (handleBatch): the device queue's one submission serves several.
  batch_limit_ = backend == "vulkan" ? static_cast<int>(config_.limits.batch_requests) : 1;
  evaluators_.resize(sets);
  std::map<std::string, std::shared_ptr<const RobotModel>> robots;
  // One bound per robot when culling, and one per robot and bound-input setting for the networks
  // that take the bound as an input.
  std::map<std::string, std::shared_ptr<const SweptBound>> bounds;
  for (const ModelConfig& mc : config_.models) {
    auto& robot = robots[mc.robot_urdf];
    if (!robot) robot = std::make_shared<const RobotModel>(RobotModel::fromUrdfFile(mc.robot_urdf));
    Network net = Network::load(mc.file);
    auto& bound = bounds[mc.robot_urdf + (net.bound_input ? " " + net.bound_input->json() : std::string())];
    if (net.bound_input && !bound) {
      bound = std::make_shared<const SweptBound>(SweptBound::forNetwork(*robot, *net.bound_input));
    } else if (config_.cull.enabled && !bound) {
      bound = std::make_shared<const SweptBound>(*robot, SphereModel::build(*robot));
    }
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
                                  ", input x,y,z," + (net.bound_input ? "b," : "") + "q0[" + std::to_string(net.dof) + "],q1[" + std::to_string(net.dof) +
                                  "]" + (net.info.fp16_weights ? ", fp16 weights" : "");
    lm.description.dof = static_cast<uint32_t>(net.dof);
    lm.description.measured_mae_m = measuredMae(net.info.training);
    lm.description.training = net.info.training;
    lm.bound = bound;
    lm.bound_input = net.bound_input.has_value();
    const double p99 = measuredP99(net.info.training);
    lm.cull_allowance_m = p99 > 0 ? p99 : config_.cull.allowance_m;
    lm.allowance_source = p99 > 0 ? "test_p99 of the training record" : "cull.allowance_m, the file records no p99";
    const double recorded_slack = recordedFirstLoopSlack(net.info.training);
    if (config_.cull.first_loop_slack_m) {
      lm.first_loop_slack_m = *config_.cull.first_loop_slack_m;
      lm.slack_source = "cull.first_loop_slack_m";
    } else if (recorded_slack >= 0) {
      lm.first_loop_slack_m = recorded_slack;
      lm.slack_source = "first_loop_slack of the training record";
    } else {
      lm.first_loop_slack_m = CullConfig::kDefaultFirstLoopSlackM;
      lm.slack_source = "the default, the file records none";
    }
    for (int w = 0; w < sets; ++w) {
      evaluators_[w].push_back(makeEvaluator(config_, backend, w + 1 < sets ? net : std::move(net)));
    }
    models_.push_back(std::move(lm));
  }
  // Collision witnesses only where FindFirstFree settles (cull.witness): one per robot. A robot whose
  // geometry holds no inner sphere runs without them (the device line says so) rather than failing.
  std::string witness_note;
  if (config_.cull.witness && settlesFindFree()) {
    std::map<std::string, std::shared_ptr<const CollisionWitness>> witnesses;
    for (auto& lm : models_) {
      const std::string& urdf = lm.config.robot_urdf;
      if (witnesses.count(urdf) == 0) {
        try {
          witnesses[urdf] = std::make_shared<const CollisionWitness>(CollisionWitness::build(*lm.robot));
        } catch (const std::invalid_argument& e) {
          witnesses[urdf] = nullptr;
          witness_note += "; collision witnesses off for robot '" + lm.robot->name() + "': " + e.what();
        }
      }
      lm.witness = witnesses[urdf];
      witnesses_on_ |= lm.witness != nullptr;
    }
    if (witnesses_on_) witness_note = "; collision witnesses on (cull.witness)" + witness_note;
  }
  device_ = evaluators_.front().front()->name();
  if (sets > 1) device_ += ", " + std::to_string(sets) + " workers";
  if (batch_limit_ > 1) {
    device_ += ", requests batched (up to " + std::to_string(batch_limit_) + " per submission, limits.batch_requests)";
  }
  // Info has no culling field (the IDL stays as it is): the device line says it.
  if (config_.cull.enabled) {
    std::ostringstream cull;
    cull.precision(4);
    cull << "; culling on (Evaluate cap cull.cap_m " << config_.cull.cap_m * 1e3
         << " mm + allowance, FindFirstFree cap margin + allowance; allowance:";
    for (const auto& m : models_) cull << " " << m.config.name << " " << m.cull_allowance_m * 1e3 << " mm (" << m.allowance_source << ")";
    cull << ")";
    device_ += cull.str();
  } else {
    device_ += "; culling off (cull.enabled false: every point evaluated)";
  }
  // FindFirstFree's first loop uses the slack with culling or without (algorithm1Lazy, or the batch path).
  std::ostringstream slack;
  slack.precision(4);
  slack << "; FindFirstFree's first-loop slack:";
  for (const auto& m : models_) slack << " " << m.config.name << " " << m.first_loop_slack_m * 1e3 << " mm (" << m.slack_source << ")";
  device_ += slack.str();
  device_ += witness_note;
  for (auto& set : evaluators_) idle_.push_back(&set);
}

ServiceCore::~ServiceCore() = default;

// One evaluator set, borrowed from the pool for the network part of a request.
class ServiceCore::EvaluatorLease {
 public:
  explicit EvaluatorLease(ServiceCore& core) : core_(core) {
    std::unique_lock lock(core_.pool_mutex_);
    core_.pool_cv_.wait(lock, [&] { return !core_.idle_.empty(); });
    set_ = core_.idle_.back();
    core_.idle_.pop_back();
  }
  ~EvaluatorLease() {
    {
      std::lock_guard lock(core_.pool_mutex_);
      core_.idle_.push_back(set_);
    }
    core_.pool_cv_.notify_one();
  }
  EvaluatorLease(const EvaluatorLease&) = delete;
  EvaluatorLease& operator=(const EvaluatorLease&) = delete;
  ClearanceEvaluator& model(int index) const { return *(*set_)[index]; }

 private:
  ServiceCore& core_;
  EvaluatorSet* set_;
};

// A request's network part: its rows grouped by model (the one place that groups them), each
// model's bounds and cap, then the predictions per row (networkRows order) or the error.
struct ServiceCore::NetworkJob {
  const PointCloud* cloud = nullptr;
  const CloudIndex* index = nullptr;  // the cloud's, when culling
  int64_t pairs = 0;  // points x rows, for limits.batch_pairs
  struct PerModel {
    int model = 0;
    std::vector<Eigen::Index> rows;  // of the request, networkRows order
    MotionBatch batch;
    std::vector<SweptBoundMotion> bounds;  // when culling
    float cap = std::numeric_limits<float>::infinity();
  };
  std::vector<PerModel> parts;
  std::vector<MotionClearance> predictions;
  std::exception_ptr error;
  float settle_below = -std::numeric_limits<float>::infinity();  // EvaluateOptions::settle_below
};

// An Evaluate or FindFirstFree between prepare() and finish().
struct ServiceCore::Pending {
  const std::string* client = nullptr;
  const Call* call = nullptr;
  Clock::time_point t0;
  std::shared_ptr<const ServiceScene> scene;
  ResolvedMotions resolved;
  const SceneCheckers::Checker* checker = nullptr;  // FindFirstFree
  bool settle = false;  // FindFirstFree: the network motion by motion in finish(), not in job
  NetworkJob job;
};

Answer ServiceCore::handle(const std::string& client, const Call& call) {
  try {
    // One lambda per request kind: a new kind of Call fails to compile here until it is served.
    // Evaluate and FindFirstFree take the batch path with a batch of one (handleBatch).
    const auto network = [&]() -> Answer {
      Pending p;
      p.client = &client;
      p.call = &call;
      prepare(p);
      runJobs({&p.job});
      return finish(p);
    };
    return std::visit(Overloaded{[&](const SceneCall& s) -> Answer { return scene(client, s); },
                                 [&](const EvaluateCall&) -> Answer { return network(); },
                                 [&](const FindFreeCall&) -> Answer { return network(); },
                                 [&](const InfoCall&) -> Answer { return info(); }},
                      call);
  } catch (...) {
    return refusalFor(call, std::current_exception());
  }
}

InfoAnswer ServiceCore::info() const {
  InfoAnswer a;
  for (const auto& m : models_) a.models.push_back(m.description);
  a.device = device_;
  if (batch_limit_ > 1) {  // the IDL has no field for it: the device line says it
    const BatchCounters b = batchCounters();
    a.device += "; batching: " + std::to_string(b.requests) + " requests in " + std::to_string(b.batches) +
                " network runs (largest " + std::to_string(b.largest) + ")";
  }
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
    // The witness grid only where FindFirstFree searches witnesses (cull.witness with settling).
    auto built = buildScene(call.scene, config_.limits, witnesses_on_ ? CollisionWitnessOptions{}.grid_cell : 0.0);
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

std::shared_ptr<const ServiceScene> ServiceCore::sceneOf(const std::string& client, const std::string& id) const {
  auto scene = scenes_.find(client, id);
  if (!scene) throw NotFoundError("scene '" + id + "' is not cached for this client (cached: " + scenes_.idsOf(client) + ")");
  return scene;
}

ResolvedMotions ServiceCore::resolve(const std::vector<MotionSpec>& motions, const std::string& model_name) const {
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

  ResolvedMotions out;
  out.motions.reserve(motions.size());
  for (size_t m = 0; m < motions.size(); ++m) {
    const MotionSpec& spec = motions[m];
    const std::string what = "motion " + std::to_string(m);
    if (!isMotionType(spec.type)) {
      throw std::invalid_argument(what + " type: expected " + wireTypeList(false) + ", got " + wireTypeName(spec.type));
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
    std::vector<Segment> segments;
    segments.reserve(spec.segments.size());
    for (size_t s = 0; s < spec.segments.size(); ++s) {
      const SegmentSpec& seg = spec.segments[s];
      const std::string swhat = what + " segment " + std::to_string(s);
      if (!isSegmentType(seg.type)) {
        throw std::invalid_argument(swhat + " type: expected " + wireTypeList(true) + ", got " + wireTypeName(seg.type));
      }
      if (!composite && seg.type != spec.type) {
        throw std::invalid_argument(swhat + " type: a " + std::string(toString(spec.type)) + " motion's segment is " +
                                    toString(spec.type) + ", got " + toString(seg.type));
      }
      const int model = modelFor(seg.type, swhat);
      const RobotModel& robot = *models_[model].robot;
      if (out.robot && out.robot != &robot) {
        throw std::invalid_argument(swhat + ": every segment of a request must use models of one robot; got '" +
                                    out.robot->name() + "' and '" + robot.name() + "'");
      }
      out.robot = &robot;
      // "motion 3: q0[2] ..." for a linear or spline motion, "motion 3: segment 1 q0[2] ..." in a composite.
      const std::string field = what + ": " + (composite ? "segment " + std::to_string(s) + " " : "");
      Eigen::VectorXd q0 = toVector(seg.q0, robot, field + "q0"), q1 = toVector(seg.q1, robot, field + "q1");
      if (s > 0 && (q0 - goalOfSegment(segments.back())).cwiseAbs().maxCoeff() > 1e-9) {
        throw std::invalid_argument(field + "q0: a composite's segments must chain: expected segment " + std::to_string(s - 1) +
                                    "'s q1");
      }
      segments.push_back(makeSegment(seg.type, std::move(q0), std::move(q1)));
      out.row_motion.push_back(static_cast<int>(m));
      out.row_segment.push_back(static_cast<int>(s));
      out.row_model.push_back(model);
    }
    if (composite) out.motions.push_back(CompositeMotion{std::move(segments)});
    else out.motions.push_back(toMotion(std::move(segments.front())));
  }
  return out;
}

float ServiceCore::evaluateCap(int index) const {
  return static_cast<float>(config_.cull.cap_m + models_.at(index).cull_allowance_m);
}

CullCounters ServiceCore::cullCounters() const {
  return {offered_pairs_.load(), network_pairs_.load(), culled_rows_.load()};
}

ServiceCore::NetworkJob ServiceCore::planRows(const ResolvedMotions& resolved, const ServiceScene& scene,
                                              const std::function<float(int)>& cap_of_model, bool settle,
                                              const std::vector<const Path*>* row_paths) const {
  const PointCloud& cloud = scene.cloud;
  std::vector<int> row_motion;
  const MotionBatch rows = networkRows(resolved.motions, row_motion);  // the rows GccNn gives a network
  SWEPT_ASSERT(row_motion == resolved.row_motion);
  // One robot per request (resolve()), so each model's bound prepares its rows, in networkRows
  // order (the same bound for every model when culling alone asks for it). It runs before the
  // lease: the bound needs no evaluator.
  // Models that share a bound (every model of the robot when culling alone asks for one) share
  // one preparation of the rows.
  std::vector<SweptBoundMotion> bounds;
  std::vector<char> prepared(models_.size(), 0);
  for (const int model : resolved.row_model) {
    const LoadedModel& lm = models_[model];
    if (prepared[model] || !(config_.cull.enabled || lm.bound_input)) continue;
    SWEPT_ASSERT(lm.bound);
    // Culling: refined where a point is within the largest cap of the models sharing this bound
    // (a bound-input network without culling needs the bound everywhere).
    float reach = -std::numeric_limits<float>::infinity();
    for (size_t m = 0; m < models_.size(); ++m)
      if (models_[m].bound == lm.bound) reach = std::max(reach, cap_of_model(static_cast<int>(m)));
    const bool near = config_.cull.enabled && std::isfinite(reach);
    const CloudIndex* index = near ? &scene.index : nullptr;
    const float within = near ? reach : std::numeric_limits<float>::infinity();
    const auto refinement = settle ? SweptBound::Refinement::OnDemand : SweptBound::Refinement::Eager;
    std::vector<SweptBoundMotion> all;
    if (row_paths) {  // the caller's paths, as prepareRows would make them
      SWEPT_ASSERT(row_paths->size() == static_cast<size_t>(rows.rows()));
      for (const Path* path : *row_paths)
        all.push_back(path ? lm.bound->prepare(*path, index, within, refinement) : SweptBoundMotion{});
    } else {
      all = lm.bound->prepareRows(resolved.motions, {}, index, within, refinement);
    }
    SWEPT_ASSERT(all.size() == static_cast<size_t>(rows.rows()));
    if (bounds.empty()) bounds.resize(all.size());
    for (size_t m = 0; m < models_.size(); ++m) {
      if (models_[m].bound != lm.bound) continue;
      for (size_t r = 0; r < all.size(); ++r)
        if (resolved.row_model[r] == static_cast<int>(m)) bounds[r] = std::move(all[r]);  // a row has one model
      prepared[m] = 1;
    }
  }
  NetworkJob job;
  job.cloud = &cloud;
  if (config_.cull.enabled) job.index = &scene.index;
  job.pairs = static_cast<int64_t>(rows.rows()) * cloud.rows();
  job.predictions.resize(static_cast<size_t>(rows.rows()));
  for (size_t model = 0; model < models_.size(); ++model) {
    NetworkJob::PerModel part;
    part.model = static_cast<int>(model);
    for (size_t r = 0; r < resolved.row_model.size(); ++r) {
      if (resolved.row_model[r] == static_cast<int>(model)) part.rows.push_back(static_cast<Eigen::Index>(r));
    }
    if (part.rows.empty()) continue;
    part.batch = rows(part.rows, Eigen::all);
    if (prepared[model]) {  // culling, or a network that takes the bound (then cap +infinity unculled)
      part.bounds.reserve(part.rows.size());
      for (const Eigen::Index r : part.rows) part.bounds.push_back(std::move(bounds[r]));
      part.cap = config_.cull.enabled ? cap_of_model(static_cast<int>(model)) : std::numeric_limits<float>::infinity();
    }
    job.parts.push_back(std::move(part));
  }
  return job;
}

void ServiceCore::runJobs(const std::vector<NetworkJob*>& jobs) {
  if (jobs.empty()) return;
  const EvaluatorLease lease(*this);
  for (size_t model = 0; model < models_.size(); ++model) {
    std::vector<std::pair<NetworkJob*, const NetworkJob::PerModel*>> mine;
    std::vector<EvaluateGroup> groups;
    for (NetworkJob* job : jobs) {
      for (const auto& part : job->parts) {
        if (part.model != static_cast<int>(model) || job->error) continue;
        EvaluateGroup g{job->cloud, &part.batch, {}};
        if (!part.bounds.empty()) {
          g.options.bounds = &part.bounds;
          g.options.cap = part.cap;
          g.options.cloud_index = job->index;
          g.options.settle_below = job->settle_below;
        }
        mine.emplace_back(job, &part);
        groups.push_back(g);
      }
    }
    if (groups.empty()) continue;
    ClearanceEvaluator& evaluator = lease.model(static_cast<int>(model));
    std::vector<GroupOutcome> outcomes;
    // Alone, a request takes evaluate() as it always did; a batch one evaluateGroups() call. Should
    // the batch's submission fail as a whole (a device fault: VkEngine recreates the device on the
    // next call), each request is run again alone, so that only one that fails alone fails.
    const auto alone = [&] {
      outcomes.assign(groups.size(), {});
      for (size_t g = 0; g < groups.size(); ++g) {
        try {
          outcomes[g].result = evaluator.evaluate(*groups[g].points, *groups[g].motions, groups[g].options);
        } catch (...) {
          outcomes[g].error = std::current_exception();
        }
      }
    };
    if (groups.size() == 1) {
      alone();
    } else {
      try {
        outcomes = evaluator.evaluateGroups(groups);
      } catch (...) {
        alone();
      }
    }
    SWEPT_ASSERT(outcomes.size() == groups.size());
    for (size_t g = 0; g < groups.size(); ++g) {
      auto [job, part] = mine[g];
      if (outcomes[g].error) {
        job->error = outcomes[g].error;
        continue;
      }
      const EvaluateResult& result = outcomes[g].result;
      if (result.motions.size() != part->rows.size()) {
        job->error = std::make_exception_ptr(std::runtime_error(
            "evaluator of model '" + models_[model].config.name + "' answered " + std::to_string(result.motions.size()) +
            " rows for " + std::to_string(part->rows.size())));
        continue;
      }
      offered_pairs_ += static_cast<int64_t>(part->rows.size()) * job->cloud->rows();
      network_pairs_ += result.network_pairs;
      for (size_t i = 0; i < part->rows.size(); ++i) {
        job->predictions[part->rows[i]] = result.motions[i];
        if (config_.cull.enabled && result.motions[i].point < 0 && std::isfinite(result.motions[i].distance)) ++culled_rows_;
      }
    }
  }
}

void ServiceCore::prepare(Pending& p) const {
  p.t0 = Clock::now();
  if (const auto* call = std::get_if<EvaluateCall>(p.call)) {
    p.scene = sceneOf(*p.client, call->scene_id);
    p.resolved = resolve(call->motions, call->model);
    // No margin in an Evaluate: the cap is cull.cap_m + the model's allowance (service/README.md,
    // "Culling"); a clearance at the cap with point_index kCulledPoint is "at least the cap".
    p.job = planRows(p.resolved, *p.scene, [this](int model) { return evaluateCap(model); });
    return;
  }
  const auto& call = std::get<FindFreeCall>(*p.call);
  p.scene = sceneOf(*p.client, call.scene_id);
  if (!std::isfinite(call.margin) || call.margin < 0) {
    throw std::invalid_argument("margin: expected a finite value >= 0 m, got " + std::to_string(call.margin));
  }
  p.resolved = resolve(call.motions, call.model);
  p.checker = p.scene->exact ? p.scene->exact->forRobot(p.resolved.robot) : nullptr;
  if (!p.checker) {
    throw std::invalid_argument("scene '" + call.scene_id +
                                "': FindFirstFree needs geometry for the exact checker; upload boxes, meshes or "
                                "cloud_for_exact with it");
  }
  // Settling: no network work here; finish() predicts each motion as Algorithm 1 reaches it.
  p.settle = settlesFindFree();
  if (p.settle) return;
  // The predictions of the Evaluate path; a motion's is the minimum over its rows.
  // Culled at cap = margin + the model's allowance, as GccNn culls (gcc_nn.hpp): a prediction is
  // min(cap, the network over the points the bound keeps), and only the exact checker says free.
  p.job = planRows(p.resolved, *p.scene,
                   [&](int model) { return static_cast<float>(call.margin + models_[model].cull_allowance_m); });
}

bool ServiceCore::settlesFindFree() const {
  if (!config_.cull.enabled || !config_.cull.settle || evaluators_.empty()) return false;
  for (const auto& e : evaluators_.front())
    if (!e->settles()) return false;
  return true;
}

Answer ServiceCore::finish(Pending& p) {
  if (p.job.error) std::rethrow_exception(p.job.error);
  const std::vector<MotionClearance>& rows = p.job.predictions;
  const ResolvedMotions& resolved = p.resolved;
  const ServiceScene& scene = *p.scene;
  if (const auto* call = std::get_if<EvaluateCall>(p.call)) {
    EvaluateAnswer a;
    a.motions.assign(call->motions.size(), MotionClearanceAnswer{std::numeric_limits<float>::infinity(), 0, {0, 0, 0}, 0});
    for (size_t r = 0; r < rows.size(); ++r) {
      const MotionClearance& c = rows[r];
      auto& out = a.motions[resolved.row_motion[r]];
      if (c.distance < out.clearance) {
        out.clearance = c.distance;
        out.segment_index = static_cast<uint32_t>(resolved.row_segment[r]);
        // No point: every point of this row culled (the clearance is the cap, a lower bound), or,
        // for a network that takes the bound, a row whose path cannot be made (an infeasible
        // spline: no bound, so no input; the clearance is -infinity, predicted in collision).
        if (c.point < 0) {
          SWEPT_ASSERT(config_.cull.enabled || !std::isfinite(c.distance));
          const float nan = std::numeric_limits<float>::quiet_NaN();
          out.point_index = kCulledPoint;
          out.point = {nan, nan, nan};
          continue;
        }
        SWEPT_ASSERT(c.point < scene.cloud.rows());
        out.point_index = static_cast<uint32_t>(c.point);
        out.point = {scene.cloud(c.point, 0), scene.cloud(c.point, 1), scene.cloud(c.point, 2)};
      }
    }
    a.timings.compute_ms = msSince(p.t0);
    return a;
  }
  const auto& call = std::get<FindFreeCall>(*p.call);
  double network_ms = msSince(p.t0);  // in a batch: until the batch's network work ended
  std::vector<float> predicted(resolved.motions.size(), std::numeric_limits<float>::infinity());
  for (size_t r = 0; r < rows.size(); ++r) {
    float& pr = predicted[resolved.row_motion[r]];
    pr = std::min(pr, rows[r].distance);
  }
  // Settling: motion i's rows alone, planned (bounds) and evaluated as the loops ask for them,
  // settled in the first loop at the largest float at or below its threshold, margin -
  // the model's first-loop slack (GccNn's settle); witnesses at the largest float at or below the
  // margin. A request whose rows run on several models (composite motions) takes the largest of
  // their slacks. The slack orders the exact checks: it can change which free motion is found, never
  // whether one the exact checker refuses is reported free.
  size_t rows_evaluated = rows.size();
  double slack = 0;
  for (const int model : resolved.row_model) slack = std::max(slack, models_[model].first_loop_slack_m);
  const auto floatAtOrBelow = [](double v) {
    float f = static_cast<float>(v);
    return static_cast<double>(f) > v ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
  };
  const float settle_at = floatAtOrBelow(call.margin - slack), witness_at = floatAtOrBelow(call.margin);
  // Look-ahead (cull.lookahead): a settled call predicts motion i (the first loop asks in order)
  // and the next motions not predicted yet with it; a motion so predicted is not asked again.
  const int n_motions = static_cast<int>(resolved.motions.size());
  std::vector<char> predicted_ahead(resolved.motions.size(), 0);
  // Collision witnesses (cull.witness): the robot's, on the scene's grid, at the settled margin.
  const CollisionWitness* witness = nullptr;
  if (p.settle && scene.witness_grid)
    for (const auto& m : models_)
      if (m.robot.get() == resolved.robot && m.witness) witness = m.witness.get();
  std::optional<CollisionWitness::Query> witness_query;
  std::optional<CollisionWitness::Workspace> witness_ws;
  std::vector<float> witness_value(resolved.motions.size(), std::numeric_limits<float>::quiet_NaN());
  if (witness) {
    witness_query = witness->query(witness_at);
    witness_ws.emplace(witness->model());
  }
  // Each row's path, made once when the witness or the bound first needs it (a spline's is IK at
  // every step), as GccNn shares them; null for an infeasible one (no witness, an empty bound).
  std::vector<std::optional<std::optional<Path>>> paths(resolved.row_motion.size());
  const auto pathOf = [&](size_t r) -> const Path* {
    auto& path = paths[r];
    if (!path) {
      const Segment segment = segmentsOf(resolved.motions[resolved.row_motion[r]])[resolved.row_segment[r]];
      path = std::visit([&](const auto& s) { return Path::tryMake(*resolved.robot, Motion(s)); }, segment);
    }
    return *path ? &**path : nullptr;
  };
  const auto witnessOf = [&](int i) {
    if (!witness) return std::numeric_limits<float>::infinity();
    if (std::isnan(witness_value[i])) {
      float w = std::numeric_limits<float>::infinity();
      const std::vector<Segment> segments = segmentsOf(resolved.motions[i]);
      for (size_t r = 0; r < resolved.row_motion.size() && !(w <= witness_query->threshold); ++r) {
        if (resolved.row_motion[r] != i) continue;
        const Segment& segment = segments[resolved.row_segment[r]];
        // A linear segment is searched without its path; another on the one its bound shares.
        const Path* path = std::holds_alternative<LinearMotion>(segment) ? nullptr : pathOf(r);
        w = std::min(w, witness->find(segment, path, *scene.witness_grid, *witness_query, *witness_ws));
      }
      witness_value[i] = w;
    }
    return witness_value[i];
  };
  // A motion with a witness at or below the margin is settled by it: no network call.
  const auto settledByWitness = [&](int i) {
    if (!(witnessOf(i) <= witness_at)) return false;
    predicted[i] = witness_value[i];
    predicted_ahead[i] = 1;
    return true;
  };
  const auto predictMotion = [&](int i, bool settle) {
    if (settle && predicted_ahead[i]) return predicted[i];
    const auto t = Clock::now();
    if (settle && settledByWitness(i)) {
      network_ms += std::chrono::duration<double, std::milli>(Clock::now() - t).count();
      return predicted[i];
    }
    std::vector<int> which{i};
    if (settle)
      for (int j = i + 1; j < n_motions && static_cast<int>(which.size()) < config_.cull.lookahead; ++j)
        if (!predicted_ahead[j] && !settledByWitness(j)) which.push_back(j);
    ResolvedMotions part;
    part.robot = resolved.robot;
    std::vector<const Path*> part_paths;
    for (size_t w = 0; w < which.size(); ++w) {
      part.motions.push_back(resolved.motions[which[w]]);
      for (size_t r = 0; r < resolved.row_motion.size(); ++r) {
        if (resolved.row_motion[r] != which[w]) continue;
        part.row_motion.push_back(static_cast<int>(w));
        part.row_segment.push_back(resolved.row_segment[r]);
        part.row_model.push_back(resolved.row_model[r]);
        part_paths.push_back(pathOf(r));
      }
    }
    NetworkJob job = planRows(
        part, scene, [&](int model) { return static_cast<float>(call.margin + models_[model].cull_allowance_m); }, settle,
        &part_paths);
    if (settle) job.settle_below = settle_at;
    runJobs({&job});
    if (job.error) std::rethrow_exception(job.error);
    for (const int j : which) predicted[j] = std::numeric_limits<float>::infinity();
    for (size_t r = 0; r < job.predictions.size(); ++r) {
      float& pr = predicted[which[part.row_motion[r]]];
      pr = std::min(pr, job.predictions[r].distance);
    }
    for (const int j : which) predicted[j] = std::min(predicted[j], witnessOf(j));
    if (settle) {
      rows_evaluated += job.predictions.size();
      for (const int j : which) predicted_ahead[j] = 1;
    }
    network_ms += std::chrono::duration<double, std::milli>(Clock::now() - t).count();
    return predicted[i];
  };
  std::vector<int> order(resolved.motions.size());
  std::iota(order.begin(), order.end(), 0);
  const CheckMode mode = parseCheckMode(config_.exact.mode);
  std::optional<double> clearance;
  double exact_seconds = 0;
  const SceneCheckers::Checker* checker = p.checker;
  const auto exact_free = [&](int i) {
    const auto t = Clock::now();
    bool free = false;
    try {
      std::lock_guard lock(checker->mutex);  // ExactChecker is not thread-safe
      const ExactResult r = checker->checker->check(resolved.motions[i], mode, call.margin);
      free = r.free;
      if (free) clearance = mode == CheckMode::Certified ? std::optional(r.certificate.min_lower_bound) : r.clearance;
    } catch (const InfeasibleMotion&) {
      free = false;  // a motion the arm cannot follow is never the answer
    }
    exact_seconds += std::chrono::duration<double>(Clock::now() - t).count();
    return free;
  };
  const GccOutcome outcome =
      p.settle ? algorithm1Lazy(order, predicted.size(), [&](int i) { return predictMotion(i, true); }, call.margin,
                                exact_free, [&](int i) { return predictMotion(i, false); },
                                witness ? std::function<bool(int)>([&](int i) { return witnessOf(i) <= witness_at; })
                                        : std::function<bool(int)>(),
                                slack)
               : algorithm1Lazy(order, predicted.size(), [&](int i) { return predicted[i]; }, call.margin, exact_free, {},
                                {}, slack);
  FindFreeAnswer a;
  a.found = outcome.motion.has_value();
  if (a.found) {
    a.motion_index = static_cast<uint32_t>(*outcome.motion);
    // Decision mode proves "> margin" without measuring a clearance: NaN says so.
    a.exact_clearance = clearance.value_or(std::numeric_limits<double>::quiet_NaN());
    a.predicted_clearance = predicted[*outcome.motion];
  }
  a.exact_checks = static_cast<uint32_t>(outcome.exact_checks);
  a.motions_evaluated = static_cast<uint32_t>(rows_evaluated);
  a.network_ms = network_ms;
  a.exact_ms = exact_seconds * 1e3;
  a.timings.compute_ms = msSince(p.t0);
  return a;
}

BatchCounters ServiceCore::batchCounters() const {
  std::lock_guard lock(batch_mutex_);
  return batch_counters_;
}

std::vector<Answer> ServiceCore::handleBatch(const std::vector<BatchItem>& items) {
  std::vector<Answer> answers(items.size());
  std::vector<std::unique_ptr<Pending>> pending(items.size());
  std::vector<size_t> open;  // prepared, waiting for the network
  int64_t open_pairs = 0;
  const auto flush = [&] {
    std::vector<NetworkJob*> jobs;
    for (const size_t i : open) jobs.push_back(&pending[i]->job);
    if (!jobs.empty()) {
      std::lock_guard lock(batch_mutex_);
      ++batch_counters_.batches;
      batch_counters_.requests += static_cast<int64_t>(jobs.size());
      batch_counters_.largest = std::max(batch_counters_.largest, static_cast<int64_t>(jobs.size()));
    }
    try {
      runJobs(jobs);
    } catch (...) {  // runJobs stores each job's failure; this is one of the lease or the pool
      for (NetworkJob* job : jobs) job->error = std::current_exception();
    }
    for (const size_t i : open) {
      try {
        answers[i] = finish(*pending[i]);
      } catch (...) {
        answers[i] = refusalFor(*items[i].call, std::current_exception());
      }
      pending[i].reset();
    }
    open.clear();
    open_pairs = 0;
  };
  for (size_t i = 0; i < items.size(); ++i) {
    const Call& call = *items[i].call;
    if (!std::holds_alternative<EvaluateCall>(call) && !std::holds_alternative<FindFreeCall>(call)) {
      answers[i] = handle(*items[i].client, call);  // Scene and Info: no network work; in order
      continue;
    }
    auto p = std::make_unique<Pending>();
    p->client = items[i].client;
    p->call = &call;
    try {
      prepare(*p);
    } catch (...) {
      answers[i] = refusalFor(call, std::current_exception());
      continue;
    }
    if (!open.empty() && open_pairs + p->job.pairs > static_cast<int64_t>(config_.limits.batch_pairs)) flush();
    open_pairs += p->job.pairs;
    pending[i] = std::move(p);
    open.push_back(i);
  }
  flush();
  return answers;
}

}  // namespace swept::service
