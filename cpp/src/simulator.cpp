//
// ffadapt compiled core: the closed loop (Eigen only; the Pinocchio work is the plant's and
// the regressor's).
//

#include "ffadapt/simulator.hpp"
#include "ffadapt/timing.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

namespace ffadapt
{
  namespace
  {
    std::string at(double t)
    {
      return "t = " + formatG(t, 6) + " s";
    }

    /// (n,) as numpy prints a 1-D shape.
    std::string shape1(Eigen::Index n)
    {
      return "(" + std::to_string(n) + ",)";
    }

    const double NaN = std::numeric_limits<double>::quiet_NaN();
  } // namespace

  Simulator::Simulator(
    const Plant & plant,
    Controller & controller,
    const InclinedCircle & trajectory,
    const SimulatorSettings & settings,
    const RowShapes & keys,
    MeasurementModel * sensors,
    Actuators * actuators)
  : plant_(plant)
  , controller_(&controller)
  , trajectory_(trajectory)
  , settings_(settings)
  , sensors_(sensors)
  , actuators_(actuators)
  , recorder_(keys, plant.model().nv - 6, controller.parameterCount())
  , lyapunov_(settings.Gamma.size() > 0 || settings.a_true.size() > 0)
  {
    // sizes and counts only (indexing, division): the values are RunSettings', checked there
    nv_ = plant_.model().nv;
    nq_ = plant_.model().nq;
    n_ = nv_ - 6;
    p_ = controller_->parameterCount();
    if (settings_.substeps < 1 || settings_.record_every < 1)
      throw std::invalid_argument("substeps and record_every must be positive");
    checkSize(settings_.lower.size(), n_, "lower");
    checkSize(settings_.upper.size(), n_, "upper");
    if ((int)settings_.inverted_joint_names.size() != n_)
      throw std::invalid_argument("inverted_joint_names: one name per joint is needed");
    if (lyapunov_) // both or neither, of the estimate's size
    {
      checkSize(settings_.a_true.size(), p_, "a_true");
      checkShape(settings_.Gamma.rows(), settings_.Gamma.cols(), p_, p_, "Gamma");
    }
    // the mode's sensing (ffadapt/sim/loop.py: check_sensing, which refuses it first)
    if (sensors_ != nullptr && settings_.mode != Mode::Sampled)
      throw std::invalid_argument("a sensor model needs sampled mode");
    if (
      actuators_ != nullptr && settings_.mode != Mode::Sampled
      && (actuators_->model().torque_noise > 0.0 || actuators_->model().lag > 0.0))
      throw std::invalid_argument("actuator torque noise and lag need sampled mode");
    // inverted-chain coordinates: φ' = -reversed(φ)
    lo_inv_ = -settings_.upper.reverse();
    hi_inv_ = -settings_.lower.reverse();
    qi_.setZero(nq_);
    a_.setZero(nv_);
    q_base_.setZero(nq_);
    v_base_.setZero(nv_);
    tau_.setZero(n_);
    tau_inv_.setZero(n_);
    a_hat_.setZero(p_);
    meas_.q.setZero(nq_);
    meas_.v.setZero(nv_);
  }

  void Simulator::size(Eigen::Index nx)
  {
    if (nx == nx_)
      return;
    nx_ = nx;
    const Eigen::Index size = 2 * nv_ + (settings_.mode == Mode::Continuous ? nx : 0);
    z0_.setZero(size);
    z_.setZero(size);
    for (VectorXd & k : k_)
      k.setZero(size);
  }

  void Simulator::measure(
    double t, const Eigen::Ref<const VectorXd> & q, const Eigen::Ref<const VectorXd> & v)
  {
    if (sensors_ != nullptr)
      sensors_->measure(t, q, v, meas_);
    else
    {
      meas_.t = t;
      meas_.q = q;
      meas_.v = v;
    }
  }

  void Simulator::control(
    double t,
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Eigen::Ref<const VectorXd> & xc,
    ControlOutput & out,
    bool measured)
  {
    if (!(q.allFinite() && v.allFinite() && xc.allFinite()))
      throw Stop("non_finite", "non-finite state at " + at(t));
    if (t != ref_time_) // RK4's two mid stages share a time, its last is the next first
    {
      trajectory_(t, ref_);
      ref_time_ = t;
    }
    if (!measured)
      measure(t, q, v);
    try
    {
      controller_->compute(t, meas_, ref_, xc, out);
    }
    catch (const Stop &)
    {
      throw;
    }
    catch (const Propagate &)
    {
      throw;
    }
    catch (const SingularityError & e)
    {
      throw Stop("singularity", "stopped at " + at(t) + ": " + e.what());
    }
    catch (const StateError & e)
    {
      throw Stop("controller_error", "controller error at " + at(t) + ": StateError: " + e.what());
    }
    catch (const std::invalid_argument & e)
    {
      throw Stop("controller_error", "controller error at " + at(t) + ": ValueError: " + e.what());
    }
    catch (const std::exception & e)
    {
      throw Stop(
        "controller_error", "controller error at " + at(t) + ": RuntimeError: " + e.what());
    }
    if (out.tau.size() != n_ || out.state_derivative.size() != xc.size())
      throw Stop(
        "controller_error", "controller returned tau of shape " + shape1(out.tau.size())
                              + " and state_derivative of shape "
                              + shape1(out.state_derivative.size()) + " at " + at(t) + ", expected "
                              + shape1(n_) + " and " + shape1(xc.size()));
    if (!out.tau.allFinite())
      throw Stop("non_finite", "controller returned a non-finite torque at " + at(t));
  }

  void Simulator::inverted(const VectorXd & tau)
  {
    tau_inv_ = -tau.reverse();
  }

  void Simulator::rk4Step(
    double t, double t_end, VectorXd & q, VectorXd & v, VectorXd & xc, const ControlOutput & held)
  {
    const double h = settings_.dt, h2 = 0.5 * h;
    const bool continuous = settings_.mode == Mode::Continuous;
    const bool lag = actuators_ != nullptr && actuators_->model().lag > 0.0;
    const int nv = nv_;
    z0_.head(nv).setZero();
    z0_.segment(nv, nv) = v;
    if (continuous)
      z0_.tail(nx_) = xc;
    const ControlOutput * out = &held;
    // the torque the joints apply: the command (saturated, in continuous mode), or in
    // sampled mode the held command through the actuators
    if (actuators_ == nullptr)
      inverted(out->tau);
    else
    {
      if (continuous)
        actuators_->saturate(out->tau, tau_);
      else
        actuators_->applied(t, tau_);
      inverted(tau_);
    }
    plant_.aba(q, v, tau_inv_, a_);
    k_[0].head(nv) = v;
    k_[0].segment(nv, nv) = a_;
    if (continuous)
      k_[0].tail(nx_) = out->state_derivative;
    const double times[3] = {t + h2, t + h2, t_end};
    const double c[3] = {h2, h2, h};
    for (int i = 1; i < 4; ++i)
    {
      z_ = z0_ + c[i - 1] * k_[i - 1];
      const auto th = z_.head(nv);
      const auto vi = z_.segment(nv, nv);
      plant_.integrate(q, th, qi_);
      if (continuous)
      {
        control(times[i - 1], qi_, vi, z_.tail(nx_), stage_out_);
        out = &stage_out_;
        if (actuators_ == nullptr)
          inverted(out->tau);
        else
        {
          actuators_->saturate(out->tau, tau_);
          inverted(tau_);
        }
      }
      else if (lag)
      {
        actuators_->applied(times[i - 1], tau_);
        inverted(tau_);
      }
      plant_.aba(qi_, vi, tau_inv_, a_);
      // the pull-back of the velocity to the tangent space at q
      k_[i].head<6>() = plant_.pullback(th.head<6>(), vi.head<6>());
      k_[i].segment(6, nv - 6) = vi.tail(nv - 6);
      k_[i].segment(nv, nv) = a_;
      if (continuous)
        k_[i].tail(nx_) = out->state_derivative;
    }
    const double w = h / 6.0;
    z_ = z0_ + (w * 1.0) * k_[0] + (w * 2.0) * k_[1] + (w * 2.0) * k_[2] + (w * 1.0) * k_[3];
    plant_.integrate(q, z_.head(nv), qi_);
    q = qi_;
    v = z_.segment(nv, nv);
    if (continuous)
      xc = z_.tail(nx_);
  }

  void Simulator::record(
    Recorder & rec,
    double t,
    const VectorXd & q,
    const VectorXd & v,
    const ControlOutput & out,
    const VectorXd & xc)
  {
    typedef Quantity Q;
    const int n = n_, p = p_;
    rec.set(Q::t, t);
    if (
      rec.records(Q::base_pose) || rec.records(Q::base_twist) || rec.records(Q::phi)
      || rec.records(Q::dphi))
    {
      plant_.toBase(q, v, q_base_, v_base_);
      rec.set(Q::base_pose, q_base_.head<7>());
      rec.set(Q::base_twist, worldAligned(q_base_.head<7>(), v_base_.head<6>()));
      rec.set(Q::phi, q_base_.tail(n));
      rec.set(Q::dphi, v_base_.tail(n));
    }
    if (actuators_ == nullptr)
      rec.set(Q::tau, out.tau);
    else
    { // what the joints apply at t (saturated, noisy, lagging), and the command
      if (settings_.mode == Mode::Sampled)
        actuators_->applied(t, tau_);
      else
        actuators_->saturate(out.tau, tau_);
      rec.set(Q::tau, tau_);
      rec.set(Q::tau_commanded, out.tau);
    }
    if (sensors_ != nullptr) // what the controller measured
    {
      rec.set(Q::ee_pose_measured, meas_.q.head<7>());
      rec.set(Q::ee_twist_measured, worldAligned(meas_.q.head<7>(), meas_.v.head<6>()));
      rec.set(Q::phi_measured, -meas_.q.tail(n).reverse());
      rec.set(Q::dphi_measured, -meas_.v.tail(n).reverse());
    }
    rec.set(Q::ee_pose, q.head<7>());
    rec.set(Q::ee_twist, worldAligned(q.head<7>(), v.head<6>()));
    rec.set(Q::ee_pose_des, ref_.pose);
    rec.set(Q::ee_twist_des, ref_.twist);
    if (p > 0 && (rec.records(Q::a_hat) || lyapunov_))
    {
      controller_->parameterEstimate(t, xc, a_hat_);
      rec.set(Q::a_hat, a_hat_);
    }
    if (
      lyapunov_ && out.reference_velocity.size() == nv_
      && (rec.records(Q::lyapunov) || rec.records(Q::lyapunov_paper)))
    {
      // V = 1/2 s_full^T H s_full + 1/2 ã^T Γ ã and the paper's (15) with H* (eq. 6)
      const MatrixXd & H = plant_.inertia(q);
      const VectorXd s_full = out.reference_velocity - v;
      const VectorXd a_err = settings_.a_true - a_hat_;
      const double parameter_term = 0.5 * a_err.dot(settings_.Gamma * a_err);
      const auto H_e = H.topLeftCorner<6, 6>();
      const auto H_em = H.topRightCorner(6, n);
      const MatrixXd H_star = H.bottomRightCorner(n, n)
                              - H_em.transpose() * Eigen::PartialPivLU<Matrix6d>(H_e).solve(H_em);
      const auto s_q = s_full.tail(n);
      const double V = 0.5 * s_full.dot(H * s_full) + parameter_term;
      const double V_paper = 0.5 * s_q.dot(H_star * s_q) + parameter_term;
      // an overflow is "not defined" (NaN): a run file holds no infinity
      rec.set(Q::lyapunov, std::isfinite(V) ? V : NaN);
      rec.set(Q::lyapunov_paper, std::isfinite(V_paper) ? V_paper : NaN);
    }
    if (rec.records(Q::momentum))
      rec.set(Q::momentum, plant_.worldMomentum(q, v));
    rec.next();
  }

  void Simulator::check(double t, const VectorXd & q, const VectorXd & v, const VectorXd & xc) const
  {
    if (!(q.allFinite() && v.allFinite() && xc.allFinite()))
      throw Stop("non_finite", "non-finite state at " + at(t));
    if (!settings_.check_limits)
      return;
    for (int i = 0; i < n_; ++i)
    {
      const double p = q[7 + i];
      if (p < lo_inv_[i] || p > hi_inv_[i])
        throw Stop(
          "joint_limit", "joint " + settings_.inverted_joint_names[(size_t)i]
                           + " left its position limits at " + at(t));
    }
  }

  RunResult Simulator::run(
    const Eigen::Ref<const VectorXd> & q0,
    const Eigen::Ref<const VectorXd> & v0,
    long steps,
    const Poll & poll,
    int poll_every)
  {
    checkSize(q0.size(), nq_, "q0");
    checkSize(v0.size(), nv_, "v0");
    if (steps < 1)
      throw std::invalid_argument("steps must be positive");
    const SimulatorSettings & s = settings_;
    const long ctrl_steps = steps / s.substeps;
    const long rows = ctrl_steps / s.record_every + 1;
    if (rows > 2147483647L)
      throw std::invalid_argument("too many rows to record: " + std::to_string(rows));
    RunResult result{recorder_};
    Recorder & rec = result.record;
    rec.allocate(rows);
    VectorXd q = q0, v = v0, xc;
    trajectory_(0.0, ref_);
    ref_time_ = 0.0;
    if (sensors_ != nullptr)
      sensors_->reset();
    if (actuators_ != nullptr)
      actuators_->reset();
    measure(0.0, q, v); // the first sample serves both calls at t = 0
    ControlOutput out;
    long step = 0;
    const auto t0 = std::chrono::steady_clock::now();
    try
    {
      controller_->initialState(meas_, ref_, xc);
      size(xc.size());
      for (long c = 0; c <= ctrl_steps; ++c)
      {
        const double t = double(c * s.substeps) * s.dt;
        control(t, q, v, xc, out, c == 0);
        if (actuators_ != nullptr)
        {
          if (s.mode == Mode::Sampled)
            actuators_->command(t, out.tau);
          else
            actuators_->count(out.tau, tau_);
        }
        if (c % s.record_every == 0)
          record(rec, t, q, v, out, xc);
        if (c == ctrl_steps)
          break;
        if (s.mode == Mode::Sampled)
        {
          for (int sub = 0; sub < s.substeps; ++sub)
          {
            const double ts = t + sub * s.dt;
            rk4Step(ts, ts + s.dt, q, v, xc, out);
          }
          xc += (s.substeps * s.dt) * out.state_derivative;
        }
        else
        {
          const double t_next = double((c + 1) * s.substeps) * s.dt; // the next iteration's t
          rk4Step(t, t_next, q, v, xc, out);
        }
        step += s.substeps;
        check(t + s.substeps * s.dt, q, v, xc);
        if (poll && (c + 1) % std::max(1, poll_every) == 0 && poll(step))
          throw Stop("interrupted", "");
      }
    }
    catch (const Stop & e)
    {
      result.complete = false;
      result.stop_reason = e.reason;
      // an interruption is reported at the steps taken (a Python controller's Ctrl-C too)
      result.message =
        e.reason == "interrupted" ? "interrupted at " + at(double(step) * s.dt) : e.what();
    }
    const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
    result.steps = step;
    result.wall_time = wall.count();
    if (actuators_ != nullptr)
    {
      result.has_actuators = true;
      result.saturated_samples = actuators_->saturatedSamples();
      result.saturated_per_joint = actuators_->saturatedPerJoint();
    }
    return result;
  }

  double Simulator::timeStep(
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Eigen::Ref<const VectorXd> & xc,
    double t0,
    int calls,
    int repeat)
  {
    checkSize(q.size(), nq_, "q");
    checkSize(v.size(), nv_, "v");
    size(xc.size());
    VectorXd qw(q), vw(v), xw(xc);
    ControlOutput out;
    long k = 0;
    const double dt = settings_.dt;
    if (sensors_ != nullptr)
      sensors_->reset();
    if (actuators_ != nullptr)
      actuators_->reset();
    // the controller started at (q, v, t0), as a run starts it; the steps then take xc
    trajectory_(t0, ref_);
    ref_time_ = t0;
    measure(t0, q, v);
    VectorXd x_start;
    controller_->initialState(meas_, ref_, x_start);
    checkSize(xc.size(), x_start.size(), "xc");
    auto one = [&]() {
      const double t = t0 + double(k) * dt;
      ++k;
      qw = q;
      vw = v;
      xw = xc;
      control(t, qw, vw, xw, out);
      if (actuators_ != nullptr && settings_.mode == Mode::Sampled)
        actuators_->command(t, out.tau);
      rk4Step(t, t0 + double(k) * dt, qw, vw, xw, out);
    };
    try
    {
      one(); // the warm-up, and the outputs sized
      return medianTime(one, calls, repeat);
    }
    catch (const Stop & e)
    {
      throw std::runtime_error("timing stopped: " + std::string(e.what()));
    }
  }

} // namespace ffadapt
