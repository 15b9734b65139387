//
// ffadapt compiled core: the white-noise sensor model.
//

#include "ffadapt/sensors.hpp"

#include <pinocchio/spatial/explog.hpp>

#include <cmath>

namespace ffadapt
{
  namespace
  {
    Measurement sized(int n)
    {
      Measurement m;
      m.q.setZero(7 + n);
      m.v.setZero(6 + n);
      return m;
    }
  } // namespace

  SensorModel::SensorModel(
    int n, const SensorNoise & levels, double control_period, std::shared_ptr<NoiseStream> noise)
  : n_(n)
  , levels_(levels)
  , control_period_(control_period)
  , noise_(std::move(noise))
  , bias_w_(Vector3d::Zero())
  , bias_dphi_(VectorXd::Zero(n))
  , phi_(VectorXd::Zero(n))
  , dphi_(VectorXd::Zero(n))
  , queue_(size_t(std::max(0, levels.latency)) + 1, sized(n))
  {
    if (!noise_ || noise_->width() != 15 + 3 * n)
      throw std::invalid_argument(
        "sensor noise stream: width " + std::to_string(noise_ ? noise_->width() : 0)
        + " but the model draws " + std::to_string(15 + 3 * n) + " numbers a sample");
    if (!(control_period > 0.0))
      throw std::invalid_argument("control_period must be positive");
  }

  void SensorModel::reset()
  {
    noise_->reset();
    bias_w_.setZero();
    bias_dphi_.setZero();
    queue_.clear();
  }

  void SensorModel::sample(
    double t, const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    const int n = n_;
    const SensorNoise & nz = levels_;
    // the row: n_r, n_th, n_v, n_w (3 each), n_phi, n_dphi (n each), db_w (3), db_dphi (n)
    const double * row = noise_->next();
    const Eigen::Map<const Vector3d> n_r(row), n_th(row + 3), n_v(row + 6), n_w(row + 9);
    const Eigen::Map<const VectorXd> n_phi(row + 12, n), n_dphi(row + 12 + n, n);
    const Eigen::Map<const Vector3d> db_w(row + 12 + 2 * n);
    const Eigen::Map<const VectorXd> db_dphi(row + 15 + 2 * n, n);

    Measurement & m = queue_.push_back();
    m.t = t;
    Eigen::Quaterniond quat(q[6], q[3], q[4], q[5]);
    quat.normalize(); // as pin.XYZQUATToSE3
    const Vector3d position = q.head<3>() + nz.ee_position * n_r;
    const Matrix3d rotation =
      pinocchio::exp3(Vector3d(nz.ee_attitude * n_th)) * quat.toRotationMatrix();
    const Eigen::Quaterniond measured(rotation);
    m.q.head<3>() = position;
    m.q.segment<4>(3) = measured.coeffs(); // x y z w
    m.v.head<3>() = v.head<3>() + nz.ee_linear_velocity * n_v;
    m.v.segment<3>(3) = v.segment<3>(3) + nz.ee_angular_velocity * n_w + bias_w_;
    phi_ = -q.tail(n).reverse() + nz.joint_angle * n_phi; // URDF order and sign
    if (nz.encoder_counts != 0)
    {
      const double quantum = 2.0 * M_PI / double(nz.encoder_counts);
      for (int i = 0; i < n; ++i)
        phi_[i] = std::nearbyint(phi_[i] / quantum) * quantum; // numpy's round: half to even
    }
    dphi_ = -v.tail(n).reverse() + nz.joint_rate * n_dphi + bias_dphi_;
    // the biases walk after the sample that used them
    const double root = std::sqrt(control_period_);
    bias_w_ = bias_w_ + (nz.ee_angular_velocity_bias * root) * db_w;
    bias_dphi_ = bias_dphi_ + (nz.joint_rate_bias * root) * db_dphi;
    m.q.tail(n) = -phi_.reverse();
    m.v.tail(n) = -dphi_.reverse();
  }

  void SensorModel::measure(
    double t,
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    Measurement & out)
  {
    sample(t, q, v);
    const Measurement & oldest = queue_.front(); // taken latency periods ago
    out.t = oldest.t;
    out.q = oldest.q;
    out.v = oldest.v;
  }

} // namespace ffadapt
