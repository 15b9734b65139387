//
// ffadapt compiled core: the true plant (forward dynamics), its Lie group, and the recorded
// kinematic quantities (ffadapt/sim/loop.py's plant, ffadapt/robot/model.py
// FreeFloatingRobot.to_base, ffadapt/sim/recording.py world_aligned and world_momentum).
//

#ifndef FFADAPT_PLANT_HPP
#define FFADAPT_PLANT_HPP

#include "ffadapt/fwd.hpp"

#include <pinocchio/multibody.hpp>

namespace ffadapt
{
  ///
  /// \brief The inverted chain with the true parameters: aba (no gravity, no external force),
  ///        the configuration manifold's operations and what the run file records.
  ///
  class Plant
  {
  public:
    /// \param[in] model the inverted model with the true parameters.
    /// \param[in] base_frame name of the base link's frame in the model.
    /// \param[in] base_offset pose of the base link's original frame in its inverted-chain
    ///            frame (FreeFloatingRobot.link_offsets[base_link]), 4x4 homogeneous.
    Plant(
      const pinocchio::Model & model,
      const std::string & base_frame,
      const Eigen::Matrix4d & base_offset);

    const pinocchio::Model & model() const
    {
      return model_;
    }

    /// \brief vdot = aba(q, v, [0; tau_inv]) (tau_inv on the inverted chain).
    void aba(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Eigen::Ref<const VectorXd> & tau_inv,
      Eigen::Ref<VectorXd> vdot);

    /// \brief q ⊕ θ (pinocchio::integrate).
    void integrate(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & theta,
      Eigen::Ref<VectorXd> q_out) const;

    /// \brief The root part of the pull-back of a velocity at q ⊕ θ to the tangent space at q:
    ///        Jlog6(exp6(θ_root)) v_root, the inverse right Jacobian of SE(3)'s exponential.
    Vector6d pullback(const Vector6d & theta_root, const Vector6d & v_root) const;

    /// \brief The base-rooted state of an inverted-chain state (FreeFloatingRobot.to_base):
    ///        base pose (x y z qx qy qz qw), base twist (LOCAL), φ, φ̇ in URDF order and sign.
    void toBase(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      Eigen::Ref<VectorXd> q_base,
      Eigen::Ref<VectorXd> v_base);

    /// \brief Give the plant the base-rooted chain (kinematics only) and the end-effector's
    ///        frame in it, for endEffectorTwist (the servicer's navigation filter).
    void setBaseChain(const pinocchio::Model & base_model, const std::string & ee_frame);

    bool hasBaseChain() const
    {
      return has_base_chain_;
    }

    /// \brief The end-effector twist (LOCAL) of a base-rooted state (q_base, v_base): the
    ///        velocity part of FreeFloatingRobot.to_inverted.
    void endEffectorTwist(
      const Eigen::Ref<const VectorXd> & q_base,
      const Eigen::Ref<const VectorXd> & v_base,
      Eigen::Ref<VectorXd> v_ee);

    /// \brief The true inertia H(q), symmetric.
    const MatrixXd & inertia(const Eigen::Ref<const VectorXd> & q);

    /// \brief World linear momentum and angular momentum about the world origin.
    Vector6d
    worldMomentum(const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v);

    /// \brief Median time [s] of one aba at (q, v, tau_inv), repeat samples of calls calls.
    double timeAba(
      const Eigen::Ref<const VectorXd> & q,
      const Eigen::Ref<const VectorXd> & v,
      const Eigen::Ref<const VectorXd> & tau_inv,
      int calls,
      int repeat);

  private:
    pinocchio::Model model_;
    pinocchio::Data data_, kin_data_;
    pinocchio::FrameIndex base_frame_;
    pinocchio::SE3 base_offset_;
    VectorXd q_, v_, tau_full_;
    MatrixXd H_;
    bool has_base_chain_ = false;
    pinocchio::Model base_model_;
    pinocchio::Data base_data_;
    pinocchio::FrameIndex ee_frame_ = 0;
  };

  /// \brief A LOCAL twist of a frame at pose (x y z qx qy qz qw), world-aligned: both
  ///        3-vectors rotated by the frame's orientation.
  Vector6d
  worldAligned(const Eigen::Ref<const Vector7d> & pose, const Eigen::Ref<const Vector6d> & twist);

} // namespace ffadapt

#endif // FFADAPT_PLANT_HPP
