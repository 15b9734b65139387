//
// ffadapt compiled core: the exact regressor of the inverted chain
// (ffadapt/dynamics/regressor.py).
//

#ifndef FFADAPT_REGRESSOR_HPP
#define FFADAPT_REGRESSOR_HPP

#include "ffadapt/fwd.hpp"

#include <pinocchio/multibody.hpp>

#include <vector>

namespace ffadapt
{
  /// \brief One uncertain link: the Pinocchio joint whose body holds it and the map M (10x10)
  ///        from the link's ten linear parameters (its own frame) to the joint frame.
  struct UncertainBody
  {
    int joint_id;
    Matrix10d M;
  };

  /// \brief The 6x6 spatial inertia (linear part first) of linear parameters pi, for any value
  ///        of pi (zero or negative mass included): [m I, -[h]x; [h]x, I_o], h = m c.
  Matrix6d spatialInertiaMatrix(const Vector10d & pi);

  ///
  /// \brief ``H(q) a_r + C(q, v) v_r = W + [Y; Z] a`` (Property 1, eqs. 2-3), exact.
  ///
  /// Body k (LOCAL Jacobian J_k, v_k = J_k v, w_k = J_k v_r, alpha_k = J_k a_r + Jdot_k v_r)
  /// contributes J_k^T [I_k (alpha_k + 1/2 v_k x w_k) + 1/2 (v_k x* I_k w_k + w_k x* I_k v_k)],
  /// linear in its parameters: the bracket is Phi_k pi_k with
  /// Phi_k = bodyRegressor(0, alpha_k + 1/2 v_k x w_k)
  ///       + 1/4 [bodyRegressor(v_k + w_k, 0) - bodyRegressor(v_k - w_k, 0)]  (polarisation,
  /// written out as the bilinear form it is: no bodyRegressor call),
  /// and pi_k = M_k a_k (Phi_k M_k is never formed: Phi_k (M_k a_k), M_k^T (Phi_k^T J_k u)). The
  /// known links go through crba and computeCoriolisMatrix on the model in which the uncertain
  /// links are massless.
  ///
  /// Use as the Python class: update(q, v), then setReferenceVelocity(v_r),
  /// setReferenceAcceleration(a_r), then effort(a) and regressorTranspose(u) (never forming
  /// [Y; Z]) or inertia(a) after update.
  ///
  class Regressor
  {
  public:
    /// \param[in] known_model the inverted chain with the uncertain links massless.
    /// \param[in] bodies the uncertain bodies in the order of a (10 parameters each).
    Regressor(const pinocchio::Model & known_model, const std::vector<UncertainBody> & bodies);

    int nv() const
    {
      return nv_;
    }
    int nParams() const
    {
      return 10 * int(bodies_.size());
    }
    const pinocchio::Model & model() const
    {
      return model_;
    }
    const std::vector<UncertainBody> & bodies() const
    {
      return bodies_;
    }

    /// \brief Known-link H and C at (q, v) and the uncertain bodies' Jacobians: crba,
    ///        computeCoriolisMatrix (which leaves data.J, data.dJ), one getJointJacobian and
    ///        getJointJacobianTimeVariation (LOCAL) per uncertain body that is not the root.
    void update(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    /// \brief The body terms that depend on v_r only (w_k = J_k v_r).
    void setReferenceVelocity(const Eigen::Ref<const VectorXd> & v_r);

    /// \brief The body regressors Phi_k M_k for a_r (at the v_r set last).
    void setReferenceAcceleration(const Eigen::Ref<const VectorXd> & a_r);

    /// \brief ``H(a) a_r + C(a) v_r = W + [Y; Z] a`` (nv,) at the v_r, a_r set last [N, N m].
    void effort(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<VectorXd> out) const;

    /// \brief ``[Y; Z]^T u`` (p,) at the v_r, a_r set last.
    void regressorTranspose(const Eigen::Ref<const VectorXd> & u, Eigen::Ref<VectorXd> out) const;

    /// \brief ``H(q)`` with parameters a (any value): H_known + sum_k J_k^T I_k(M_k a_k) J_k.
    void inertia(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<MatrixXd> out);

    /// \brief The coupling block H_em (6 x n) of H(q) with parameters a, alone: what the
    ///        controller's DLS inverse needs, without the rest of H.
    void couplingInertia(const Eigen::Ref<const VectorXd> & a, Eigen::Ref<MatrixXd> H_em);

    /// \brief ``H(q) x`` (nv,) with the parameters of the last inertia() or
    ///        couplingInertia().
    void inertiaTimes(const Eigen::Ref<const VectorXd> & x, Eigen::Ref<VectorXd> out) const;

    /// \brief (W, [Y; Z]) at the last update for (v_r, a_r) (tests and inspection only).
    void regressor(
      const Eigen::Ref<const VectorXd> & v_r,
      const Eigen::Ref<const VectorXd> & a_r,
      Eigen::Ref<VectorXd> W,
      Eigen::Ref<MatrixXd> Yfull);

    const MatrixXd & H_known() const
    {
      return data_.M; // symmetrised by update()
    }
    const MatrixXd & C_known() const
    {
      return data_.C;
    }

    /// \brief Median time [s] of the controller's Pinocchio floor (the calls of update) at
    ///        (q, v), over repeat samples of calls calls each.
    double timeFloor(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      int calls,
      int repeat);

  private:
    pinocchio::Model model_;
    pinocchio::Data data_;
    std::vector<UncertainBody> bodies_;
    int nv_;

    // H_known() is data_.M and C_known() data_.C, left by crba and computeCoriolisMatrix
    std::vector<Matrix6Xd> J_, dJ_; // LOCAL joint Jacobian and its time variation per body
    std::vector<Vector6d> v_k_, w_k_, alpha_k_;
    std::vector<Matrix6x10d> Phi_;      // Phi_k at the last a_r (in pi_k; M_k applied apart)
    std::vector<Matrix6x10d> Phi_quad_; // the quadratic part of Phi_k, at the last v_r
    std::vector<Vector6d> half_vxw_;    // 1/2 v_k x w_k, at the last v_r
    VectorXd v_r_, a_r_, q_, v_;
    std::vector<Matrix6d> I_; // the bodies' spatial inertias at the last inertia parameters
    mutable Matrix6Xd IJ_;    // workspaces of inertia() and couplingInertia()
    MatrixXd IJm_;
  };

} // namespace ffadapt

#endif // FFADAPT_REGRESSOR_HPP
