//
// ffadapt compiled core: the damped least-squares inverse.
//

#include "ffadapt/dls.hpp"

#include <cmath>

namespace ffadapt
{
  DampedLeastSquares::DampedLeastSquares(int n, double damping)
  : n_(n)
  , m_(n + 6)
  , damping_(damping)
  , At_(Eigen::Matrix<double, Eigen::Dynamic, 6>::Zero(n + 6, 6))
  , tau_(Vector6d::Zero())
  , work_(VectorXd::Zero(n + 6))
  , work2_(VectorXd::Zero(n + 6))
  {
  }

  void DampedLeastSquares::compute(const Eigen::Ref<const MatrixXd> & H_em)
  {
    const int m = m_;
    At_.topRows(n_) = H_em.transpose();
    At_.bottomRows<6>().setZero();
    At_.bottomRows<6>().diagonal().setConstant(damping_);
    double * a = At_.data(); // column-major, leading dimension m
    // Column k of A^T is H_em^T's (rows 0..n-1) and λ at row n+k; reflector k' < k fills
    // rows n..n+k' of it only. So reflector k lives in rows k..n+k, and every loop over a
    // reflector stops at row n+k: the entries below are exact zeros (same result as LAPACK's
    // full-length loops, with a third fewer operations).
    for (int k = 0; k < 6; ++k)
    {
      double * col = a + k * m;
      const int end = n_ + k + 1;
      const double alpha = col[k];
      double xnorm2 = 0.0;
      for (int i = k + 1; i < end; ++i)
        xnorm2 += col[i] * col[i];
      if (xnorm2 == 0.0)
      {
        tau_[k] = 0.0; // H = I
        continue;
      }
      const double beta = -std::copysign(std::sqrt(alpha * alpha + xnorm2), alpha);
      tau_[k] = (beta - alpha) / beta;
      const double scale = 1.0 / (alpha - beta);
      for (int i = k + 1; i < end; ++i)
        col[i] *= scale;
      col[k] = beta;
      // apply H = I - tau v v^T (v = [1; col[k+1:end]]) to the columns right of k
      for (int j = k + 1; j < 6; ++j)
      {
        double * cj = a + j * m;
        double w = cj[k];
        for (int i = k + 1; i < end; ++i)
          w += col[i] * cj[i];
        w *= tau_[k];
        cj[k] -= w;
        for (int i = k + 1; i < end; ++i)
          cj[i] -= w * col[i];
      }
    }
  }

  void DampedLeastSquares::solve(
    const Eigen::Matrix<double, 6, 2> & rhs, int k, Eigen::Matrix<double, Eigen::Dynamic, 2> & y)
  {
    const int m = m_;
    const double * a = At_.data();
    // both right-hand sides in one pass over the factor: z = [R^-T r; 0], y = Q z
    double * z0 = work_.data();
    double * z1 = work2_.data();
    for (int i = 0; i < 6; ++i) // R^T z = r (R^T lower triangular): forward substitution
    {
      double s0 = rhs(i, 0), s1 = rhs(i, 1);
      for (int j = 0; j < i; ++j)
      {
        s0 -= a[i * m + j] * z0[j]; // R(j, i)
        s1 -= a[i * m + j] * z1[j];
      }
      z0[i] = s0 / a[i * m + i];
      z1[i] = s1 / a[i * m + i];
    }
    for (int i = 6; i < m; ++i)
      z0[i] = z1[i] = 0.0;
    for (int r = 5; r >= 0; --r) // y = Q [z; 0] = H_0 H_1 ... H_5 [z; 0]
    {
      const double * v = a + r * m;
      const int end = n_ + r + 1; // reflector r lives in rows r..n+r (compute())
      double w0 = z0[r], w1 = z1[r];
      for (int i = r + 1; i < end; ++i)
      {
        w0 += v[i] * z0[i];
        w1 += v[i] * z1[i];
      }
      w0 *= tau_[r];
      w1 *= tau_[r];
      z0[r] -= w0;
      z1[r] -= w1;
      for (int i = r + 1; i < end; ++i)
      {
        z0[i] -= w0 * v[i];
        z1[i] -= w1 * v[i];
      }
    }
    y.col(0) = work_.head(n_);
    if (k > 1)
      y.col(1) = work2_.head(n_);
  }

} // namespace ffadapt
