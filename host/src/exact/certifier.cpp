#include "certifier.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace swept::exact {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Verdict { Clear, Violation, Undecided };

struct Certifier {
  const Path& path;
  const std::vector<Eigen::VectorXd>& levers;
  const ExactCheckerOptions& options;
  const CertifierProbe& probe;
  ExactResult& r;
  std::vector<std::vector<double>> pool;  // per-element distances, one buffer per depth
  std::vector<Eigen::VectorXd> qpool;
  double measured_min = kInf;

  // Measures all elements at s into pool[slot]; returns the minimum.
  double measure(double s, int slot) {
    path.at(s, qpool[slot]);
    const double m = probe.measure(qpool[slot], pool[slot]);
    measured_min = std::min(measured_min, m);
    if (m <= r.margin) {
      r.critical_s = s;
      const double k = s * options.steps;
      r.critical_step = std::abs(k - std::round(k)) < 1e-9 ? static_cast<int>(std::round(k)) : -1;
    }
    return m;
  }

  // Lower bound of the clearance on [a, b] from element distances at both ends (slots sa, sb).
  double lowerBound(int sa, int sb) const {
    double lower = kInf;
    const Eigen::VectorXd& qa = qpool[sa];
    const Eigen::VectorXd& qb = qpool[sb];
    for (size_t i = 0; i < levers.size(); ++i) {
      const double B = ((qb - qa).cwiseAbs().array() * levers[i].array()).sum();
      const double da = pool[sa][i], db = pool[sb][i];
      double l;
      // Element distance along the interval is >= max(da - t B, db - (1 - t) B) for t in [0, 1].
      if (B <= 0) l = std::min(da, db);
      else if (db - da > B) l = db - B;
      else if (da - db > B) l = da - B;
      else l = (da + db - B) / 2;
      lower = std::min(lower, l);
    }
    return lower;
  }

  // Slots: depth d uses slot d + 2 for its midpoint; slots 0 and 1 hold the interval's ends at
  // the top level. `sa`, `sb` are the slots holding a and b.
  Verdict interval(double a, double b, int sa, int sb, int depth) {
    const double lower = lowerBound(sa, sb);
    if (lower > r.margin) {
      r.certificate.intervals.push_back({a, b, lower});
      r.certificate.min_lower_bound = std::min(r.certificate.min_lower_bound, lower);
      return Verdict::Clear;
    }
    if (depth >= options.certified_max_depth || probe.configurations() >= options.certified_max_samples)
      return Verdict::Undecided;
    const double m = (a + b) / 2;
    const int sm = depth + 2;
    ++r.certificate.bisections;
    if (measure(m, sm) <= r.margin) return Verdict::Violation;
    const Verdict left = interval(a, m, sa, sm, depth + 1);
    if (left != Verdict::Clear) return left;
    return interval(m, b, sm, sb, depth + 1);
  }
};

}  // namespace

void certify(const Path& path, const std::vector<Eigen::VectorXd>& levers, const ExactCheckerOptions& options,
             const CertifierProbe& probe, ExactResult& r) {
  // Samples: the discretization and the path's own knots, so q(s) is linear between neighbours.
  std::vector<double> samples;
  samples.reserve(options.steps + 1 + path.knotS().size());
  for (int k = 0; k <= options.steps; ++k) samples.push_back(static_cast<double>(k) / options.steps);
  samples.insert(samples.end(), path.knotS().begin(), path.knotS().end());
  std::sort(samples.begin(), samples.end());
  samples.erase(std::unique(samples.begin(), samples.end(), [](double x, double y) { return std::abs(x - y) < 1e-12; }),
                samples.end());

  Certifier c{path, levers, options, probe, r, {}, {}};
  const int slots = options.certified_max_depth + 3;
  c.pool.assign(slots, std::vector<double>(levers.size()));
  c.qpool.assign(slots, Eigen::VectorXd(path.dof()));
  r.certificate.min_lower_bound = kInf;
  r.free = false;
  int sa = 0, sb = 1;
  if (c.measure(samples[0], sa) <= r.margin) {
    r.clearance = c.measured_min;
    return;
  }
  for (size_t i = 1; i < samples.size(); ++i) {
    if (c.measure(samples[i], sb) <= r.margin) {
      r.clearance = c.measured_min;
      return;
    }
    const Verdict v = c.interval(samples[i - 1], samples[i], sa, sb, 0);
    if (v != Verdict::Clear) {
      r.decided = v == Verdict::Violation;
      r.clearance = c.measured_min;
      return;
    }
    std::swap(sa, sb);
  }
  r.clearance = c.measured_min;
  r.free = true;
}

}  // namespace swept::exact
