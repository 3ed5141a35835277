#pragma once
// CheckMode::Certified's search (swept/exact_checker.hpp): a proof that a motion's clearance stays
// above the margin for s continuous in [0, 1], or a violating configuration, or "undecided" when
// the budget runs out. Between two configurations q(a), q(b) of a piece of the path that is linear
// in joint space, a point of element i moves at most B_i = sum_j |q_j(b) - q_j(a)| * R_ij (R_ij the
// element's lever arm about joint j), so its distance on [a, b] is at least
// max(d_i(a) - t B_i, d_i(b) - (1 - t) B_i); an interval whose bound is above the margin is
// certified, the others are bisected. Private to swept_exact; it knows the checker only through
// CertifierProbe, so no FCL type is here.
#include <functional>
#include <vector>

#include <Eigen/Core>

#include "swept/exact_checker.hpp"
#include "swept/motion.hpp"

namespace swept::exact {

/// What the search needs of the checker.
struct CertifierProbe {
  /// Places the robot at q and writes every robot element's distance to the scene into `out`
  /// (one per element, in the order of the levers), returning their minimum (m).
  std::function<double(const Eigen::VectorXd& q, std::vector<double>& out)> measure;
  /// Configurations placed so far in this check (the sample budget counts them).
  std::function<int()> configurations;
};

/// Runs the search on `path`. `levers[i]` holds element i's R_ij per active joint. Fills r's free,
/// decided, clearance (the least measured distance), certificate and, for a violation,
/// critical_s and critical_step (-1 when s is not one of the options.steps discretization steps).
void certify(const Path& path, const std::vector<Eigen::VectorXd>& levers, const ExactCheckerOptions& options,
             const CertifierProbe& probe, ExactResult& r);

}  // namespace swept::exact
