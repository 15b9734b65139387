//
// ffadapt compiled core: the damped least-squares inverse of H_em
// (ffadapt/control/adaptive.py, AdaptiveController._dls_solve).
//

#ifndef FFADAPT_DLS_HPP
#define FFADAPT_DLS_HPP

#include "ffadapt/fwd.hpp"

namespace ffadapt
{
  ///
  /// \brief ``H_em^+ r`` with ``H_em^+ = H_em^T (H_em H_em^T + λ² I)^-1`` (λ > 0): the first n
  ///        entries of the minimum-norm solution y of ``[H_em, λ I] y = r``.
  ///
  /// As LAPACK's gels that the Python reference calls: a Householder QR of the transpose
  /// A^T = [H_em^T; λ I] = Q R (an orthogonal factorisation, no squared condition number),
  /// then y = Q [R^-T r; 0]. Written out for the 6 columns (the generic Eigen decomposition
  /// on dynamic sizes cost 3 us a solve, this ~0.35 us for the factorisation and two
  /// right-hand sides); the reflectors are LAPACK's dlarfg (beta = -sign(alpha) |x|,
  /// tau = (beta - alpha) / beta, v = x / (alpha - beta)). Reflector k is nonzero in rows
  /// k..n+k only (the damping block λ I fills in one row per column), so its loops stop
  /// there: the same numbers as full-length loops, with a third fewer operations.
  ///
  class DampedLeastSquares
  {
  public:
    /// \param[in] n columns of H_em. \param[in] damping λ > 0 [kg m] (compute() is not to be
    ///            called with λ = 0: the exact pseudo-inverse is the controller's SVD).
    DampedLeastSquares(int n, double damping);

    /// \brief Factorise [H_em, λ I] for a new H_em (6, n).
    void compute(const Eigen::Ref<const MatrixXd> & H_em);

    /// \brief y.leftCols(k) = H_em^+ rhs.leftCols(k) (k = 1 or 2) at the last compute(); both
    ///        columns are solved in one pass (rhs's second column is read even for k = 1).
    void solve(
      const Eigen::Matrix<double, 6, 2> & rhs, int k, Eigen::Matrix<double, Eigen::Dynamic, 2> & y);

  private:
    int n_, m_;
    double damping_;
    Eigen::Matrix<double, Eigen::Dynamic, 6> At_; // A^T overwritten by R and the reflectors
    Vector6d tau_;
    VectorXd work_, work2_; // (m,) the two solutions
  };

} // namespace ffadapt

#endif // FFADAPT_DLS_HPP
