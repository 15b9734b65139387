//
// ffadapt compiled core: the signals between the closed loop's parts
// (ffadapt/control/signals.py, ffadapt/control/controller.py ControlOutput).
//

#ifndef FFADAPT_SIGNALS_HPP
#define FFADAPT_SIGNALS_HPP

#include "ffadapt/fwd.hpp"

namespace ffadapt
{
  /// \brief What the sensors give at time t, as the inverted chain's state: end-effector pose
  ///        (x y z qx qy qz qw) and joint angles φ'; end-effector twist (LOCAL) and φ̇'.
  struct Measurement
  {
    double t = 0.0; ///< when it was taken [s] (earlier than the loop's time under latency)
    VectorXd q;     ///< (7+n,)
    VectorXd v;     ///< (6+n,)
  };

  /// \brief Desired end-effector motion at one instant (world frame): pose x y z qx qy qz qw,
  ///        twist (linear velocity of the origin, angular velocity) and its derivative.
  struct Reference
  {
    Vector7d pose;
    Vector6d twist;
    Vector6d accel;
  };

  /// \brief What the controller returns at one instant.
  struct ControlOutput
  {
    VectorXd tau;              ///< (n,) joint torques, URDF order and sign [N m]
    VectorXd state_derivative; ///< rate of the controller's state
    /// (nv,) v_r = [eta; phidot_r], LOCAL, for the Lyapunov functions; empty if the controller
    /// has none (Python: None)
    VectorXd reference_velocity;
  };

} // namespace ffadapt

#endif // FFADAPT_SIGNALS_HPP
