//
// ffadapt compiled core: the dynamic quantities of §II on the inverted chain
// (ffadapt/dynamics/quantities.py, compute_dynamics).
//

#ifndef FFADAPT_DYNAMICS_HPP
#define FFADAPT_DYNAMICS_HPP

#include "ffadapt/fwd.hpp"

#include <pinocchio/multibody.hpp>

namespace ffadapt
{
  ///
  /// \brief H, its blocks, the Coriolis matrix C, J*_e (eq. 5), L_e (eq. 4), H* and c*
  ///        (eqs. 6-7), J_b and J*_b (eq. 6) at one state, LOCAL frames throughout, as
  ///        compute_dynamics computes them.
  ///
  /// Pinocchio work: crba, computeCoriolisMatrix (which also leaves the joint Jacobians and
  /// placements in data) and getFrameJacobian of the base link's frame; then a Cholesky
  /// factorisation of H_e (6 x 6) for H_e^-1 H_em and H_e^-1 (C v)_e. All workspaces are
  /// allocated by the constructor.
  ///
  class DynamicsQuantities
  {
  public:
    /// \param[in] model the inverted chain (with the inertias whose dynamics are wanted).
    /// \param[in] base_frame the base link's frame in it; \param[in] base_offset the pose of
    ///            the base link's original frame in that frame (4x4, link_offsets).
    DynamicsQuantities(
      const pinocchio::Model & model,
      const std::string & base_frame,
      const Eigen::Matrix4d & base_offset);

    int nv() const
    {
      return model_.nv;
    }
    int nq() const
    {
      return model_.nq;
    }

    /// \brief Every quantity at the inverted-chain state (q, v); StateError ("q: ...") for
    ///        a vector of the wrong size or with a non-finite entry.
    void compute(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    /// \brief Median time [s] of the Pinocchio calls compute() makes (crba,
    ///        computeCoriolisMatrix, getFrameJacobian), repeat samples of calls calls.
    double timeFloor(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      int calls,
      int repeat);

    MatrixXd H;        ///< (nv, nv) inertia, symmetric
    MatrixXd C;        ///< (nv, nv) Coriolis matrix (Hdot - 2 C skew)
    MatrixXd J_star_e; ///< (6, n) -H_e^-1 H_em
    Vector6d L_e;      ///< total momentum about the end-effector, its frame
    MatrixXd H_star;   ///< (n, n) H_m - H_em^T H_e^-1 H_em
    VectorXd c_star;   ///< (n,) the reduced nonlinear term
    MatrixXd J_b;      ///< (6, nv) base Jacobian (base twist in the base frame)
    MatrixXd J_star_b; ///< (6, n) J_m - J_e H_e^-1 H_em

  private:
    pinocchio::Model model_;
    pinocchio::Data data_;
    pinocchio::FrameIndex base_frame_;
    Matrix6d offset_inv_action_; // the action matrix of base_offset^-1
    VectorXd q_, v_, Cv_;
    Matrix6Xd J_frame_;
    MatrixXd He_inv_Hem_;
  };

} // namespace ffadapt

#endif // FFADAPT_DYNAMICS_HPP
