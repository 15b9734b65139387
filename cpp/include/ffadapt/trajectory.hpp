//
// ffadapt compiled core: the paper's inclined circle (ffadapt/sim/trajectory.py, InclinedCircle).
//

#ifndef FFADAPT_TRAJECTORY_HPP
#define FFADAPT_TRAJECTORY_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/signals.hpp"

namespace ffadapt
{
  /// \brief The circle as the Python InclinedCircle computed it (its centre and plane) and its
  ///        timing, named as that object's public attributes; values checked there.
  struct CircleSettings
  {
    VectorXd center;          ///< (3,) centre [m], world frame
    VectorXd u, w;            ///< (3,) orthonormal vectors spanning the plane
    VectorXd quat;            ///< (4,) the constant orientation (x, y, z, w)
    double radius = 0.30;     ///< [m]
    double period = 10.0;     ///< one revolution at full rate [s]
    double ramp = 2.0;        ///< smoothstep ramp-up of the rate [s]
    double direction = 1.0;   ///< +1 or -1: the sense of the revolution
    double start_angle = 0.0; ///< θ0 [rad], the start point's angle
  };

  ///
  /// \brief A circle of radius ``radius`` through the start point, in the plane spanned by u
  ///        and w, orientation held constant; the angle's rate follows the smoothstep
  ///        Ω (3s² - 2s³), s = t / ramp, up to Ω = direction 2π / period, then stays constant.
  ///
  /// The point at angle θ is center + radius (cos(θ0 + θ) u + sin(θ0 + θ) w).
  ///
  class InclinedCircle
  {
  public:
    /// \brief Throws std::invalid_argument (one line) for a vector of the wrong size.
    explicit InclinedCircle(const CircleSettings & settings);

    const CircleSettings & settings() const
    {
      return settings_;
    }

    /// \brief θ [rad], θ̇ [rad/s], θ̈ [rad/s²] at time t.
    void angle(double t, double & th, double & dth, double & ddth) const;

    /// \brief The desired motion at time t.
    void operator()(double t, Reference & ref) const;

  private:
    CircleSettings settings_;
    Vector3d center_, u_, w_;
    Eigen::Vector4d quat_;
  };

} // namespace ffadapt

#endif // FFADAPT_TRAJECTORY_HPP
