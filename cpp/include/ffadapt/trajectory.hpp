//
// ffadapt compiled core: the paper's inclined circle and the excitation superposed on it
// (ffadapt/sim/trajectory.py, InclinedCircle and Excitation).
//

#ifndef FFADAPT_TRAJECTORY_HPP
#define FFADAPT_TRAJECTORY_HPP

#include "ffadapt/fwd.hpp"
#include "ffadapt/signals.hpp"

namespace ffadapt
{
  /// \brief Sinusoids superposed on the circle, named as ffadapt.sim.trajectory.Excitation's
  ///        fields (checked there).
  struct Excitation
  {
    double radius_amplitude = 0.0;                     ///< A_r [m]
    double radius_frequency = 0.0;                     ///< f_r [Hz]
    Vector3d orientation_amplitude = Vector3d::Zero(); ///< (A_1, A_2, A_3) [rad]
    Vector3d orientation_frequency = Vector3d::Zero(); ///< (f_1, f_2, f_3) [Hz]
    double ramp = 2.0;                                 ///< envelope duration [s]
  };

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
    bool excited = false;     ///< the excitation is superposed
    Excitation excitation;    ///< (used if excited)
  };

  ///
  /// \brief A circle of radius ``radius`` through the start point, in the plane spanned by u
  ///        and w, orientation held constant; the angle's rate follows the smoothstep
  ///        Ω (3s² - 2s³), s = t / ramp, up to Ω = direction 2π / period, then stays constant.
  ///        With an excitation, the radius and the orientation oscillate about it (the
  ///        Python Excitation's docstring gives the exact angular velocity and acceleration).
  ///
  /// The point at angle θ is center + r(t) (cos(θ0 + θ) u + sin(θ0 + θ) w).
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
    /// \brief Desired quaternion (x y z w), world angular velocity and acceleration of the
    ///        excited orientation at t (Excitation.orientation).
    void orientation(double t, Eigen::Vector4d & quat, Vector3d & omega, Vector3d & alpha) const;

    CircleSettings settings_;
    Vector3d center_, u_, w_;
    Eigen::Vector4d quat_;
  };

} // namespace ffadapt

#endif // FFADAPT_TRAJECTORY_HPP
