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
  {
  }

  void DampedLeastSquares::compute(const Eigen::Ref<const MatrixXd> & H_em)
  {
    const int m = m_;
    At_.topRows(n_) = H_em.transpose();
    At_.bottomRows<6>().setZero();
    At_.bottomRows<6>().diagonal().setConstant(damping_);
    double * a = At_.data(); // column-major, leading dimension m
    for (int k = 0; k < 6; ++k)
    {
      double * col = a + k * m;
      const double alpha = col[k];
      double xnorm2 = 0.0;
      for (int i = k + 1; i < m; ++i)
        xnorm2 += col[i] * col[i];
      if (xnorm2 == 0.0)
      {
        tau_[k] = 0.0; // H = I
        continue;
      }
      const double beta = -std::copysign(std::sqrt(alpha * alpha + xnorm2), alpha);
      tau_[k] = (beta - alpha) / beta;
      const double scale = 1.0 / (alpha - beta);
      for (int i = k + 1; i < m; ++i)
        col[i] *= scale;
      col[k] = beta;
      // apply H = I - tau v v^T (v = [1; col[k+1:]]) to the columns right of k
      for (int j = k + 1; j < 6; ++j)
      {
        double * cj = a + j * m;
        double w = cj[k];
        for (int i = k + 1; i < m; ++i)
          w += col[i] * cj[i];
        w *= tau_[k];
        cj[k] -= w;
        for (int i = k + 1; i < m; ++i)
          cj[i] -= w * col[i];
      }
    }
  }

  void DampedLeastSquares::solve(
    const Eigen::Matrix<double, 6, 2> & rhs, int k, Eigen::Matrix<double, Eigen::Dynamic, 2> & y)
  {
    const int m = m_;
    const double * a = At_.data();
    for (int c = 0; c < k; ++c)
    {
      double * z = work_.data();
      // R^T z = r (R^T lower triangular): forward substitution
      for (int i = 0; i < 6; ++i)
      {
        double s = rhs(i, c);
        for (int j = 0; j < i; ++j)
          s -= a[i * m + j] * z[j]; // R(j, i)
        z[i] = s / a[i * m + i];
      }
      for (int i = 6; i < m; ++i)
        z[i] = 0.0;
      // y = Q [z; 0] = H_0 H_1 ... H_5 [z; 0]
      for (int k = 5; k >= 0; --k)
      {
        const double * v = a + k * m;
        double w = z[k];
        for (int i = k + 1; i < m; ++i)
          w += v[i] * z[i];
        w *= tau_[k];
        z[k] -= w;
        for (int i = k + 1; i < m; ++i)
          z[i] -= w * v[i];
      }
      y.col(c) = work_.head(n_);
    }
  }

} // namespace ffadapt
