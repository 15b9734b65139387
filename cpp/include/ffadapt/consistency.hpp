//
// ffadapt compiled core: the projection onto physically consistent parameters
// (ffadapt/dynamics/consistency.py, method "interior-point": its specification).
//

#ifndef FFADAPT_CONSISTENCY_HPP
#define FFADAPT_CONSISTENCY_HPP

#include "ffadapt/fwd.hpp"

namespace ffadapt
{
  /// \brief The result of projectConsistent (Python: consistency.Projection).
  struct Projection
  {
    VectorXd x;
    int newton_steps = 0;
    /// the duality gap sum_b <S_b, Z_b> at the end
    double gap = 0.0;
    /// the dual residual's squared G^-1-norm at the end
    double residual = 0.0;
  };

  ///
  /// \brief argmin_{J_b(y) >= 0} 1/2 (y - x)^T G (y - x): the primal-dual interior-point
  ///        method with Nesterov-Todd scaling and Mehrotra's predictor-corrector of
  ///        consistency.py, step for step (the same start, directions, step lengths and stop).
  ///
  /// \param[in] x (d,) nb blocks of ten body parameters, then unconstrained entries.
  /// \param[in] G (d, d) symmetric positive definite metric (its lower triangle is read).
  /// \param[in] nb bodies at the front of x (10 nb <= d).
  /// \param[in] tol relative duality gap and squared dual residual at which it stops.
  /// \param[in] max_steps bound on the Newton steps.
  ///
  /// Throws std::invalid_argument (Python: ConfigError) for bad sizes, a metric that is not
  /// positive definite, no convergence within max_steps, or a cone lost to round-off.
  /// The caller tests whether x is already consistent (then it is its own projection).
  ///
  Projection projectConsistent(
    const Eigen::Ref<const VectorXd> & x,
    const Eigen::Ref<const MatrixXd> & G,
    int nb,
    double tol,
    int max_steps);
} // namespace ffadapt

#endif // FFADAPT_CONSISTENCY_HPP
