//
// ffadapt compiled core: the paper's inclined circle (ffadapt/sim/trajectory.py, InclinedCircle).
//

#ifndef FFADAPT_TRAJECTORY_HPP
#define FFADAPT_TRAJECTORY_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/signals.hpp"

namespace ffadapt
{
  ///
  /// \brief A circle of radius ``radius`` through the start point, in the plane spanned by u
  ///        and w, orientation held constant; the angle's rate follows the smoothstep
  ///        Ω (3s² - 2s³), s = t / ramp, up to Ω = direction 2π / period, then stays constant.
  ///
  /// The point at angle θ is center + radius (cos(θ0 + θ) u + sin(θ0 + θ) w); centre, u and w
  /// are given as the Python object computed them.
  ///
  struct InclinedCircle
  {
    Vector3d center, u, w;
    Eigen::Vector4d quat; ///< (x, y, z, w), constant
    double radius = 0.30;
    double period = 10.0;
    double ramp = 2.0;
    double direction = 1.0;
    double start_angle = 0.0;

    /// \brief θ [rad], θ̇ [rad/s], θ̈ [rad/s²] at time t.
    void angle(double t, double & th, double & dth, double & ddth) const;

    /// \brief The desired motion at time t.
    void operator()(double t, Reference & ref) const;
  };

} // namespace ffadapt

#endif // FFADAPT_TRAJECTORY_HPP
