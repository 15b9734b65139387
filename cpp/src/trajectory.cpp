//
// ffadapt compiled core: the inclined circle.
//

#include "ffadapt/trajectory.hpp"

#include <cmath>

namespace ffadapt
{
  InclinedCircle::InclinedCircle(const CircleSettings & settings)
  : settings_(settings)
  {
    checkSize(settings.center.size(), 3, "center");
    checkSize(settings.u.size(), 3, "u");
    checkSize(settings.w.size(), 3, "w");
    checkSize(settings.quat.size(), 4, "quat");
    center_ = settings.center;
    u_ = settings.u;
    w_ = settings.w;
    quat_ = settings.quat;
  }

  void InclinedCircle::angle(double t, double & th, double & dth, double & ddth) const
  {
    const double Om = settings_.direction * 2.0 * M_PI / settings_.period;
    const double T = settings_.ramp;
    if (t <= 0.0)
    {
      th = dth = ddth = 0.0;
      return;
    }
    if (T > 0.0 && t < T)
    {
      const double s = t / T;
      th = Om * T * (std::pow(s, 3) - 0.5 * std::pow(s, 4));
      dth = Om * (3 * std::pow(s, 2) - 2 * std::pow(s, 3));
      ddth = Om * (6 * s - 6 * std::pow(s, 2)) / T;
      return;
    }
    th = Om * (t - 0.5 * T);
    dth = Om;
    ddth = 0.0;
  }

  void InclinedCircle::operator()(double t, Reference & ref) const
  {
    double th, dth, ddth;
    angle(t, th, dth, ddth);
    const double a = settings_.start_angle + th;
    const double c = std::cos(a), s = std::sin(a);
    const double r = settings_.radius;
    const Vector3d &u = u_, &w = w_;
    const Vector3d pos = center_ + r * (c * u + s * w);
    const Vector3d vel = r * dth * (-s * u + c * w);
    const Vector3d acc = r * ddth * (-s * u + c * w) - r * (dth * dth) * (c * u + s * w);
    ref.pose << pos, quat_;
    ref.twist << vel, Vector3d::Zero();
    ref.accel << acc, Vector3d::Zero();
  }

} // namespace ffadapt
