//
// ffadapt compiled core: the inclined circle and its excitation.
//

#include "ffadapt/trajectory.hpp"

#include <Eigen/Geometry>

#include <cmath>

namespace ffadapt
{
  namespace
  {
    /// s(t) = u^3 (10 - 15 u + 6 u^2), u = t / T clipped to [0, 1], and its rates
    /// (trajectory.py: _smootherstep).
    void smootherstep(double t, double T, double & s, double & ds, double & dds)
    {
      if (t <= 0.0)
      {
        s = ds = dds = 0.0;
        return;
      }
      if (T <= 0.0 || t >= T)
      {
        s = 1.0;
        ds = dds = 0.0;
        return;
      }
      const double u = t / T;
      s = std::pow(u, 3) * (10.0 - 15.0 * u + 6.0 * u * u);
      ds = 30.0 * u * u * std::pow(1.0 - u, 2) / T;
      dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / std::pow(T, 2);
    }

    /// A s(t) sin(2π f t) with the smootherstep envelope, and its rates (trajectory.py: _sine).
    void sine(
      double t,
      double amplitude,
      double frequency,
      double ramp,
      double & x,
      double & dx,
      double & ddx)
    {
      double s, ds, dds;
      smootherstep(t, ramp, s, ds, dds);
      const double om = 2.0 * M_PI * frequency;
      const double sn = std::sin(om * t), cs = std::cos(om * t);
      x = amplitude * s * sn;
      dx = amplitude * (ds * sn + s * om * cs);
      ddx = amplitude * (dds * sn + 2.0 * ds * om * cs - s * om * om * sn);
    }

    /// The rotation about axis 0, 1 or 2 by angle (trajectory.py: _rot).
    Matrix3d rot(int axis, double angle)
    {
      const double c = std::cos(angle), s = std::sin(angle);
      const int i = axis == 0 ? 1 : axis == 1 ? 2 : 0;
      const int j = axis == 0 ? 2 : axis == 1 ? 0 : 1;
      Matrix3d R = Matrix3d::Identity();
      R(i, i) = c;
      R(i, j) = -s;
      R(j, i) = s;
      R(j, j) = c;
      return R;
    }
  } // namespace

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

  void InclinedCircle::orientation(
    double t, Eigen::Vector4d & quat, Vector3d & omega, Vector3d & alpha) const
  {
    const Excitation & e = settings_.excitation;
    double th[3][3];
    for (int i = 0; i < 3; ++i)
      sine(
        t, e.orientation_amplitude[i], e.orientation_frequency[i], e.ramp, th[i][0], th[i][1],
        th[i][2]);
    const Matrix3d Rx = rot(0, th[0][0]), Ry = rot(1, th[1][0]), Rz = rot(2, th[2][0]);
    const Vector3d ex = Vector3d::UnitX(), ey = Vector3d::UnitY(), ez = Vector3d::UnitZ();
    const Vector3d a1 = ex * th[0][1];
    const Vector3d a2 = Rx * ey * th[1][1];
    const Matrix3d RxRy = Rx * Ry;
    const Vector3d a3 = RxRy * ez * th[2][1];
    Vector3d dw = ex * th[0][2] + Rx * ey * th[1][2] + RxRy * ez * th[2][2];
    dw = dw + a1.cross(a2) + (a1 + a2).cross(a3);
    const Matrix3d R0 =
      Eigen::Quaterniond(quat_[3], quat_[0], quat_[1], quat_[2]).toRotationMatrix();
    const Matrix3d R = R0 * RxRy * Rz;
    Eigen::Quaterniond q(R);
    q.normalize();
    quat << q.x(), q.y(), q.z(), q.w();
    if (quat.dot(quat_) < 0) // the same hemisphere as the start, for continuity
      quat = -quat;
    omega = R0 * (a1 + a2 + a3);
    alpha = R0 * dw;
  }

  void InclinedCircle::operator()(double t, Reference & ref) const
  {
    double th, dth, ddth;
    angle(t, th, dth, ddth);
    const double a = settings_.start_angle + th;
    const double c = std::cos(a), s = std::sin(a);
    const bool excited = settings_.excited;
    double r = settings_.radius, dr = 0.0, ddr = 0.0;
    if (excited)
    {
      const Excitation & e = settings_.excitation;
      sine(t, e.radius_amplitude, e.radius_frequency, e.ramp, r, dr, ddr);
      r = settings_.radius + r;
    }
    // p = centre + r(t) (c u + s w): radial unit vector n = c u + s w, tangent m
    const Vector3d n = c * u_ + s * w_, m = -s * u_ + c * w_;
    ref.pose.head<3>() = center_ + r * n;
    ref.twist.head<3>() = dr * n + r * dth * m;
    ref.accel.head<3>() = (ddr - r * std::pow(dth, 2)) * n + (2.0 * dr * dth + r * ddth) * m;
    if (!excited)
    {
      ref.pose.tail<4>() = quat_;
      ref.twist.tail<3>().setZero();
      ref.accel.tail<3>().setZero();
      return;
    }
    Eigen::Vector4d quat;
    Vector3d omega, alpha;
    orientation(t, quat, omega, alpha);
    ref.pose.tail<4>() = quat;
    ref.twist.tail<3>() = omega;
    ref.accel.tail<3>() = alpha;
  }

} // namespace ffadapt
