//
// ffadapt compiled core: the interior-point projection (ffadapt/dynamics/consistency.py).
//

#include "ffadapt/consistency.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/SVD>

#include <cmath>
#include <limits>
#include <vector>

namespace ffadapt
{
  namespace
  {
    typedef Eigen::Matrix4d Matrix4d;
    typedef Eigen::Vector4d Vector4d;

    /// J(pi) of (P1): [[1/2 tr(I) 1 - I, h], [h^T, m]], pi = (m, h, Ixx, Ixy, Iyy, Ixz, Iyz, Izz)
    Matrix4d pseudoInertia(const Eigen::Ref<const VectorXd> & pi)
    {
      Matrix3d I;
      I << pi[4], pi[5], pi[7], pi[5], pi[6], pi[8], pi[7], pi[8], pi[9];
      Matrix4d J;
      J.topLeftCorner<3, 3>() = 0.5 * I.trace() * Matrix3d::Identity() - I;
      J.topRightCorner<3, 1>() = pi.segment<3>(1);
      J.bottomLeftCorner<1, 3>() = pi.segment<3>(1).transpose();
      J(3, 3) = pi[0];
      return J;
    }

    /// the inverse of pseudoInertia for a symmetric J (its symmetric part otherwise)
    Vector10d fromPseudoInertia(const Matrix4d & J)
    {
      const Matrix3d S = 0.5 * (J.topLeftCorner<3, 3>() + J.topLeftCorner<3, 3>().transpose());
      const Matrix3d I = S.trace() * Matrix3d::Identity() - S;
      Vector10d pi;
      pi[0] = J(3, 3);
      for (int k = 0; k < 3; ++k)
        pi[1 + k] = 0.5 * (J(k, 3) + J(3, k));
      pi[4] = I(0, 0);
      pi[5] = I(0, 1);
      pi[6] = I(1, 1);
      pi[7] = I(0, 2);
      pi[8] = I(1, 2);
      pi[9] = I(2, 2);
      return pi;
    }

    /// A^*(Z) = (<E_i, Z>)_i for a symmetric Z
    Vector10d adjoint(const Matrix4d & Z)
    {
      const double half_trace = 0.5 * Z.topLeftCorner<3, 3>().trace();
      Vector10d out;
      out[0] = Z(3, 3);
      for (int k = 0; k < 3; ++k)
        out[1 + k] = Z(k, 3) + Z(3, k);
      out[4] = half_trace - Z(0, 0);
      out[5] = -(Z(0, 1) + Z(1, 0));
      out[6] = half_trace - Z(1, 1);
      out[7] = -(Z(0, 2) + Z(2, 0));
      out[8] = -(Z(1, 2) + Z(2, 1));
      out[9] = half_trace - Z(2, 2);
      return out;
    }

    /// the symmetric Z of least Frobenius norm with A^*(Z) = g (the Python start's pinv(E) g)
    Matrix4d adjointInverse(const Vector10d & g)
    {
      // A^* is a bijection of the symmetric matrices: Z33 = g0, Z_k3 = g_k / 2, and the 3x3
      // block from 1/2 tr - Z_ii = g_ii, -2 Z_ij = g_ij
      const double sum = g[4] + g[6] + g[9];
      Matrix4d Z;
      Z(3, 3) = g[0];
      for (int k = 0; k < 3; ++k)
        Z(k, 3) = Z(3, k) = 0.5 * g[1 + k];
      Z(0, 0) = sum - g[4];
      Z(1, 1) = sum - g[6];
      Z(2, 2) = sum - g[9];
      Z(0, 1) = Z(1, 0) = -0.5 * g[5];
      Z(0, 2) = Z(2, 0) = -0.5 * g[7];
      Z(1, 2) = Z(2, 1) = -0.5 * g[8];
      return Z;
    }

    Matrix4d sym(const Matrix4d & M)
    {
      return 0.5 * (M + M.transpose());
    }

    /// largest alpha with diag(lam) + alpha D >= 0 (inf if D does not bind)
    double longestStep(const Vector4d & lam, const Matrix4d & D)
    {
      const Vector4d r = lam.cwiseSqrt().cwiseInverse();
      const Matrix4d M = sym(r.asDiagonal() * D * r.asDiagonal());
      const double w =
        Eigen::SelfAdjointEigenSolver<Matrix4d>(M, Eigen::EigenvaluesOnly).eigenvalues()[0];
      return w < 0.0 ? -1.0 / w : std::numeric_limits<double>::infinity();
    }

    Matrix4d cholesky(const Matrix4d & M)
    {
      Eigen::LLT<Matrix4d> llt(M);
      if (llt.info() != Eigen::Success)
        throw std::invalid_argument("projection: a cone lost positive definiteness to round-off");
      return llt.matrixL();
    }

    /// the eigenvalues' range of a symmetric J: (smallest, largest magnitude)
    std::pair<double, double> range(const Matrix4d & J)
    {
      const Vector4d w =
        Eigen::SelfAdjointEigenSolver<Matrix4d>(J, Eigen::EigenvaluesOnly).eigenvalues();
      return {w[0], std::max(w.cwiseAbs().maxCoeff(), 1e-300)};
    }
  } // namespace

  Projection projectConsistent(
    const Eigen::Ref<const VectorXd> & x0,
    const Eigen::Ref<const MatrixXd> & G_in,
    int nb,
    double tol,
    int max_steps)
  {
    const Eigen::Index d = x0.size();
    if (nb < 1 || 10 * nb > d)
      throw std::invalid_argument(
        "n_bodies: " + std::to_string(nb) + " bodies do not fit a vector of " + std::to_string(d));
    if (G_in.rows() != d || G_in.cols() != d)
      throw std::invalid_argument("metric: shape does not match x");
    const MatrixXd G = G_in.selfadjointView<Eigen::Lower>();
    Eigen::LLT<MatrixXd> cG(G);
    if (cG.info() != Eigen::Success)
      throw std::invalid_argument("metric: not positive definite");
    const int n = 4 * nb;
    const Matrix4d eye = Matrix4d::Identity();

    // start (consistency.py): y shifted into the cone; Z the dual estimate of G (y - x0)
    VectorXd y = x0;
    for (int b = 0; b < nb; ++b)
    {
      const Matrix4d J = pseudoInertia(x0.segment<10>(10 * b));
      const auto [lo, size] = range(J);
      y.segment<10>(10 * b) = fromPseudoInertia(J + (std::max(0.0, -lo) + 1e-3 * size) * eye);
    }
    const VectorXd g = G * (y - x0);
    std::vector<Matrix4d> S(nb), Z(nb);
    for (int b = 0; b < nb; ++b)
    {
      const Matrix4d Zb = sym(adjointInverse(g.segment<10>(10 * b)));
      const auto [lo, size] = range(Zb);
      Z[b] = Zb + (std::max(0.0, -lo) + 1e-3 * size) * eye;
      S[b] = pseudoInertia(y.segment<10>(10 * b));
    }
    const VectorXd r = y - x0;
    const double scale = 0.5 * x0.dot(G * x0) + 0.5 * r.dot(G * r) + 1e-300;

    std::vector<Matrix4d> Rinv(nb), Winv(nb), L2(nb), dSa(nb), dZa(nb), dSs(nb), dZs(nb);
    std::vector<Vector4d> lam(nb);
    MatrixXd H(d, d);
    VectorXd rd(d), rhs(d), dy(d);
    int steps = 0;
    while (true)
    {
      rd = G * (y - x0);
      double gap = 0.0;
      for (int b = 0; b < nb; ++b)
      {
        rd.segment<10>(10 * b) -= adjoint(Z[b]);
        gap += S[b].cwiseProduct(Z[b]).sum();
      }
      const double res = rd.dot(cG.solve(rd));
      if (gap <= tol * scale && res <= tol * scale)
        return Projection{y, steps, gap, res};
      if (++steps > max_steps)
        throw std::invalid_argument(
          "max_newton_steps: " + std::to_string(max_steps) + " steps did not converge");
      const double mu = gap / n;
      // Nesterov-Todd scaling: L_Z^T L_S = U diag(lam) V^T, R^-1 = lam^1/2 V^T L_S^-1
      H = G;
      for (int b = 0; b < nb; ++b)
      {
        const Matrix4d Ls = cholesky(S[b]);
        const Matrix4d Lz = cholesky(Z[b]);
        Eigen::JacobiSVD<Matrix4d> svd(
          Lz.transpose() * Ls, Eigen::ComputeFullU | Eigen::ComputeFullV);
        lam[b] = svd.singularValues();
        Rinv[b] = lam[b].cwiseSqrt().asDiagonal() * svd.matrixV().transpose() * Ls.inverse();
        Winv[b] = sym(Rinv[b].transpose() * Rinv[b]);
        // H_b[i][j] = <E_i, W^-1 E_j W^-1>
        Vector10d e = Vector10d::Zero();
        for (int j = 0; j < 10; ++j)
        {
          e.setZero();
          e[j] = 1.0;
          const Matrix4d Ej = pseudoInertia(e);
          H.block<10, 1>(10 * b, 10 * b + j) += adjoint(Winv[b] * Ej * Winv[b]);
        }
        L2[b] = (lam[b].array() * lam[b].array()).matrix().asDiagonal();
      }
      Eigen::LLT<MatrixXd> cH(H);
      if (cH.info() != Eigen::Success)
        throw std::invalid_argument("projection: the Newton system lost positive definiteness");

      // one direction for the complementarity right-hand sides M_b: Lambda o X = M
      auto direction = [&](const std::vector<Matrix4d> & M) {
        rhs = -rd;
        std::vector<Matrix4d> X(nb);
        for (int b = 0; b < nb; ++b)
        {
          for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j)
              X[b](i, j) = 2.0 * M[b](i, j) / (lam[b][i] + lam[b][j]);
          rhs.segment<10>(10 * b) += adjoint(Rinv[b].transpose() * X[b] * Rinv[b]);
        }
        dy = cH.solve(rhs);
        for (int b = 0; b < nb; ++b)
        {
          const Matrix4d dS = pseudoInertia(dy.segment<10>(10 * b));
          dSs[b] = Rinv[b] * dS * Rinv[b].transpose();
          dZs[b] = X[b] - dSs[b];
        }
      };
      auto longest = [&]() {
        double a = std::numeric_limits<double>::infinity();
        for (int b = 0; b < nb; ++b)
          a = std::min({a, longestStep(lam[b], dSs[b]), longestStep(lam[b], dZs[b])});
        return a;
      };

      std::vector<Matrix4d> M(nb);
      for (int b = 0; b < nb; ++b)
        M[b] = -L2[b];
      direction(M);
      const double a_aff = std::min(1.0, longest());
      double mu_aff = 0.0;
      for (int b = 0; b < nb; ++b)
      {
        const Matrix4d Lam = lam[b].asDiagonal();
        mu_aff += (Lam + a_aff * dSs[b]).cwiseProduct(Lam + a_aff * dZs[b]).sum();
        dSa[b] = dSs[b];
        dZa[b] = dZs[b];
      }
      mu_aff /= n;
      const double sigma = std::pow(mu_aff / mu, 3);
      for (int b = 0; b < nb; ++b)
        M[b] = sigma * mu * eye - L2[b] - sym(dSa[b] * dZa[b]);
      direction(M);
      const double a = std::min(1.0, 0.95 * longest());
      y += a * dy;
      for (int b = 0; b < nb; ++b)
      {
        S[b] = pseudoInertia(y.segment<10>(10 * b));
        Z[b] = sym(Z[b] + a * (Rinv[b].transpose() * dZs[b] * Rinv[b]));
      }
    }
  }
} // namespace ffadapt
