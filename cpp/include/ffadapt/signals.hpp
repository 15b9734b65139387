//
// ffadapt compiled core: the signals between the closed loop's parts
// (ffadapt/control/signals.py, ffadapt/control/controller.py ControlOutput).
//
// The measurement has no type of its own here: the controller takes the measured (q, v) of
// the inverted chain as two vectors (the fields of the Python Measurement; the compiled core
// measures exactly, at the time the loop is at).
//

#ifndef FFADAPT_SIGNALS_HPP
#define FFADAPT_SIGNALS_HPP

#include "ffadapt/fwd.hpp"

namespace ffadapt
{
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
    VectorXd tau;                ///< (n,) joint torques, URDF order and sign [N m]
    VectorXd tau_inv;            ///< (n,) the same on the inverted chain (reversed, opposite sign)
    VectorXd state_derivative;   ///< rate of [a_hat; phidot_r] (exact) or [a_hat] (printed)
    VectorXd reference_velocity; ///< (nv,) v_r = [eta; phidot_r], LOCAL
  };

} // namespace ffadapt

#endif // FFADAPT_SIGNALS_HPP
