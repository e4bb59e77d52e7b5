// Prioritised levels on null-space projectors (mirrors levels.py): Cholesky on the small Gram
// matrix when it is well conditioned, the SVD otherwise, and all levels in one factorisation
// when that is exact (`stacked_levels`).
#pragma once
#include <optional>
#include <utility>
#include <vector>

#include "linalg.hpp"

namespace robotd {

struct StrictResult {
  VectorXd a;
  MatrixXd null;
  int rank;
};

struct BestEffortResult {
  VectorXd a;
  std::optional<MatrixXd> null;  // none when not asked for
  double k;                      // SR damping
  double w;                      // manipulability
};

struct StackedResult {
  VectorXd a;
  double k;
  double w;
  VectorXd y;  // duals of the rows
};

// A strict block of `stacked_levels`: its row count and damping eps.
struct StrictBlock {
  Eigen::Index size;
  double eps;
};

StrictResult strict_level(const VectorXd& a, const MatrixXd* null, const MatrixXd& jac,
                          const VectorXd& rhs, const VectorXd& scale, double eps = DAMP_EPS);

BestEffortResult best_effort_level(const VectorXd& a, const MatrixXd& null, const MatrixXd& jac,
                                   const VectorXd& rhs, const VectorXd& scale, double k0,
                                   double w0, bool need_null);

std::optional<StackedResult> stacked_levels(const VectorXd& offset, const MatrixXd& jac,
                                            const VectorXd& rhs, const VectorXd& scale,
                                            const std::vector<StrictBlock>& strict,
                                            Eigen::Index m_low, Eigen::Index m_post, double k0,
                                            double w0);

}  // namespace robotd
