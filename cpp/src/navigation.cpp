//
// ffadapt compiled core: the servicer's sensors and navigation filter.
//

#include "ffadapt/navigation.hpp"

#include <pinocchio/spatial/explog.hpp>

#include <cmath>

namespace ffadapt
{
  ServicerSensorModel::ServicerSensorModel(
    const Plant & kinematics, const ServicerSensors & settings, std::shared_ptr<NoiseStream> noise)
  : kinematics_(kinematics)
  , s_(settings)
  , noise_(std::move(noise))
  , n_(kinematics.model().nv - 6)
  , k_(0)
  , started_(false)
  , have_prev_(false)
  , raw_(size_t(std::max(0, settings.latency)) + 1, Raw{Vector3d::Zero(), VectorXd::Zero(n_)})
  , frames_(
      size_t(std::max(0, settings.frame_latency) / std::max(1, settings.frame_every)) + 2,
      Frame{0, Vector3d::Zero(), Matrix3d::Identity()})
  , history_(
      size_t(std::max(0, settings.frame_latency) + std::max(0, settings.latency)) + 2,
      Estimate{Vector3d::Zero(), Matrix3d::Identity()})
  {
    const int n = n_;
    if (!noise_ || noise_->width() != 12 + n)
      throw std::invalid_argument(
        "sensor noise stream: width " + std::to_string(noise_ ? noise_->width() : 0)
        + " but the model draws " + std::to_string(12 + n) + " numbers a sample");
    if (!kinematics_.hasBaseChain())
      throw std::invalid_argument("the servicer's sensors need the plant's base-rooted chain");
    checkShape(s_.sos.rows(), s_.sos.cols(), 1, 6, "sos");
    checkShape(s_.zi_step.rows(), s_.zi_step.cols(), 1, 2, "zi_step");
    if (s_.frame_every < 1 || s_.frame_latency < 0 || s_.latency < 0 || !(s_.dt > 0.0))
      throw std::invalid_argument(
        "frame_every, frame_latency, latency and dt must be positive (or zero latencies)");
    bias_.setZero();
    p_.setZero();
    v_.setZero();
    R_.setIdentity();
    phi_prev_.setZero(n);
    x_.setZero(n + 3);
    rates_.setZero(n + 3);
    zi0_.setZero(n + 3);
    zi1_.setZero(n + 3);
    q_b_.setZero(7 + n);
    v_b_.setZero(6 + n);
    q_base_.setZero(7 + n);
    q_base_[6] = 1.0;
    v_base_.setZero(6 + n);
    v_ee_.setZero(6);
  }

  void ServicerSensorModel::reset()
  {
    noise_->reset();
    k_ = 0;
    bias_.setZero();
    raw_.clear();
    frames_.clear();
    history_.clear();
    have_prev_ = false;
    zi0_.setZero();
    zi1_.setZero();
    p_.setZero();
    v_.setZero();
    R_.setIdentity();
    started_ = false;
  }

  void ServicerSensorModel::sample(
    const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    const int n = n_;
    const ServicerSensors & s = s_;
    // the row: n_p, n_th, n_w, n_b (3 each), n_phi (n)
    const double * row = noise_->next();
    const Eigen::Map<const Vector3d> n_p(row), n_th(row + 3), n_w(row + 6), n_b(row + 9);
    const Eigen::Map<const VectorXd> n_phi(row + 12, n);
    kinematics_.toBase(q, v, q_b_, v_b_);
    Raw & raw = raw_.push_back();
    raw.gyro = v_b_.segment<3>(3) + s.gyro_noise * n_w + bias_;
    bias_ = bias_ + (s.gyro_bias * std::sqrt(s.dt)) * n_b;
    raw.phi = q_b_.tail(n) + s.joint_angle * n_phi;
    if (s.encoder_counts != 0)
    {
      const double quantum = 2.0 * M_PI / double(s.encoder_counts);
      for (int i = 0; i < n; ++i)
        raw.phi[i] = std::nearbyint(raw.phi[i] / quantum) * quantum; // numpy's round
    }
    if (k_ % s.frame_every == 0)
    {
      Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
      quat.normalize(); // as pin.XYZQUATToSE3
      if (frames_.size() == frames_.capacity())
        throw std::logic_error("navigation: more frames in flight than the buffer holds");
      Frame & f = frames_.push_back();
      f.k = k_;
      f.position = q.head<3>() + s.vision_position * n_p;
      f.rotation = pinocchio::exp3(Vector3d(s.vision_attitude * n_th)) * quat.toRotationMatrix();
      if (!started_) // the navigation ran before the run, the robot at rest
      {
        p_ = f.position;
        R_ = f.rotation;
        started_ = true;
      }
    }
  }

  void ServicerSensorModel::measure(
    double t,
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    Measurement & out)
  {
    const int n = n_;
    const ServicerSensors & s = s_;
    const double dt = s.dt;
    sample(q, v);
    const Raw & raw = raw_.front(); // sampled `latency` periods ago (the first, until then)
    // joint rates: the encoder angles differenced and low-passed, the gyro through the same
    // filter (scipy.signal.sosfilt's transposed direct form II, one section, n + 3 channels)
    if (have_prev_)
      x_.head(n) = (raw.phi - phi_prev_) / dt;
    else // at rest under the first readings
    {
      x_.head(n).setZero();
      zi0_.tail<3>() = s.zi_step(0, 0) * raw.gyro;
      zi1_.tail<3>() = s.zi_step(0, 1) * raw.gyro;
    }
    x_.tail<3>() = raw.gyro;
    phi_prev_ = raw.phi;
    have_prev_ = true;
    const auto sos = s.sos.row(0);
    for (int i = 0; i < n + 3; ++i)
    {
      const double x = x_[i];
      const double y = sos[0] * x + zi0_[i];
      zi0_[i] = sos[1] * x - sos[4] * y + zi1_[i];
      zi1_[i] = sos[2] * x - sos[5] * y;
      rates_[i] = y;
    }
    const auto dphi = rates_.head(n);
    // end-effector angular velocity (LOCAL) from the base's through the arm's kinematics
    q_base_.tail(n) = raw.phi;
    v_base_.segment<3>(3) = rates_.tail<3>();
    v_base_.tail(n) = dphi;
    kinematics_.endEffectorTwist(q_base_, v_base_, v_ee_);
    const Vector3d omega = v_ee_.tail<3>();
    // propagate from the last sample (the first starts at the first frame), then correct
    // with the frames that arrive now
    if (k_ > 0)
    {
      p_ = p_ + dt * v_;
      R_ = R_ * pinocchio::exp3(Vector3d(dt * omega));
    }
    Estimate & now = history_.push_back();
    now.p = p_;
    now.R = R_;
    while (!frames_.empty() && frames_.front().k + s.frame_latency <= k_)
    {
      const Frame f = frames_.front();
      frames_.pop_front();
      // samples since the frame was taken (at most the history's depth)
      const long back = std::min(k_ - f.k, long(history_.size()) - 1);
      const Estimate then = history_[size_t(long(history_.size()) - 1 - back)];
      const Vector3d r = f.position - then.p;
      const Vector3d dp = s.alpha * r, dv = s.beta * r;
      // the correction made at the frame's instant, carried to every later estimate of the
      // history and to now (exact for the tracker's constant-velocity model)
      for (long j = 0; j <= back; ++j)
      {
        const double since = double(back - j) * dt; // from the frame to history entry -1 - j
        Estimate & e = history_[size_t(long(history_.size()) - 1 - j)];
        e.p = e.p + dp + since * dv;
      }
      p_ = p_ + dp + (double(back) * dt) * dv;
      v_ = v_ + dv;
      const Matrix3d delta = then.R.transpose() * f.rotation;
      R_ = R_ * pinocchio::exp3(Vector3d(s.gain_attitude * pinocchio::log3(delta)));
      history_.back().p = p_;
      history_.back().R = R_;
    }
    ++k_;
    const Eigen::Quaterniond quat(R_);
    out.t = t;
    out.q.resize(7 + n);
    out.v.resize(6 + n);
    out.q.head<3>() = p_;
    out.q.segment<4>(3) = quat.coeffs(); // x y z w, as pin.SE3ToXYZQUAT
    out.q.tail(n) = -raw.phi.reverse();
    out.v.head<3>() = R_.transpose() * v_;
    out.v.segment<3>(3) = omega;
    out.v.tail(n) = -dphi.reverse();
  }

} // namespace ffadapt
