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
    /// Ends a run early with a message and its category (ffadapt/sim/loop.py: _Stop).
    struct Stop
    {
      std::string reason, message;
    };

    std::string at(double t)
    {
      return "t = " + formatG(t, 6) + " s";
    }
  } // namespace

  Simulator::Simulator(
    const Plant & plant,
    const AdaptiveController & controller,
    const InclinedCircle & trajectory,
    const SimulatorSettings & settings,
    const RowShapes & keys)
  : plant_(plant)
  , controller_(controller)
  , trajectory_(trajectory)
  , settings_(settings)
  , recorder_(keys, controller.n(), controller.p())
  , lyapunov_(settings.Gamma.size() > 0 || settings.a_true.size() > 0)
  {
    // sizes and counts only (indexing, division): the values are RunSettings', checked there
    n_ = controller_.n();
    nv_ = plant_.model().nv;
    nq_ = plant_.model().nq;
    if (nv_ != 6 + n_)
      throw std::invalid_argument(
        "the plant has nv = " + std::to_string(nv_) + ", the controller n = " + std::to_string(n_));
    if (settings_.substeps < 1 || settings_.record_every < 1)
      throw std::invalid_argument("substeps and record_every must be positive");
    checkSize(settings_.lower.size(), n_, "lower");
    checkSize(settings_.upper.size(), n_, "upper");
    if ((int)settings_.inverted_joint_names.size() != n_)
      throw std::invalid_argument("inverted_joint_names: one name per joint is needed");
    if (lyapunov_) // both or neither
    {
      const int p = controller_.p();
      checkSize(settings_.a_true.size(), p, "a_true");
      checkShape(settings_.Gamma.rows(), settings_.Gamma.cols(), p, p, "Gamma");
    }
    // inverted-chain coordinates: φ' = -reversed(φ)
    lo_inv_ = -settings_.upper.reverse();
    hi_inv_ = -settings_.lower.reverse();
    nx_ = controller_.stateSize();
    const int size = 2 * nv_ + (settings_.mode == Mode::Continuous ? nx_ : 0);
    z0_.setZero(size);
    z_.setZero(size);
    for (VectorXd & k : k_)
      k.setZero(size);
    qi_.setZero(nq_);
    a_.setZero(nv_);
    q_base_.setZero(nq_);
    v_base_.setZero(nv_);
  }

  void Simulator::control(
    double t,
    const Eigen::Ref<const VectorXd> & q,
    const Eigen::Ref<const VectorXd> & v,
    const Eigen::Ref<const VectorXd> & xc,
    ControlOutput & out)
  {
    if (!(q.allFinite() && v.allFinite() && xc.allFinite()))
      throw Stop{"non_finite", "non-finite state at " + at(t)};
    if (t != ref_time_) // RK4's two mid stages share a time, its last is the next first
    {
      trajectory_(t, ref_);
      ref_time_ = t;
    }
    try
    {
      controller_.compute(q, v, ref_, xc, out);
    }
    catch (const SingularityError & e)
    {
      throw Stop{"singularity", "stopped at " + at(t) + ": " + e.what()};
    }
    catch (const StateError & e)
    {
      throw Stop{"controller_error", "controller error at " + at(t) + ": StateError: " + e.what()};
    }
    catch (const std::exception & e)
    {
      throw Stop{
        "controller_error", "controller error at " + at(t) + ": RuntimeError: " + e.what()};
    }
    if (!out.tau.allFinite())
      throw Stop{"non_finite", "controller returned a non-finite torque at " + at(t)};
  }

  void Simulator::rk4Step(
    double t, double t_end, VectorXd & q, VectorXd & v, VectorXd & xc, const ControlOutput & held)
  {
    const double h = settings_.dt, h2 = 0.5 * h;
    const bool continuous = settings_.mode == Mode::Continuous;
    const int nv = nv_;
    z0_.head(nv).setZero();
    z0_.segment(nv, nv) = v;
    if (continuous)
      z0_.tail(nx_) = xc;
    const ControlOutput * out = &held;
    plant_.aba(q, v, out->tau_inv, a_);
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
      }
      plant_.aba(qi_, vi, out->tau_inv, a_);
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
    const int n = n_, p = controller_.p();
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
    rec.set(Q::tau, out.tau);
    rec.set(Q::ee_pose, q.head<7>());
    rec.set(Q::ee_twist, worldAligned(q.head<7>(), v.head<6>()));
    rec.set(Q::ee_pose_des, ref_.pose);
    rec.set(Q::ee_twist_des, ref_.twist);
    rec.set(Q::a_hat, xc.head(p));
    if (lyapunov_ && (rec.records(Q::lyapunov) || rec.records(Q::lyapunov_paper)))
    {
      // V = 1/2 s_full^T H s_full + 1/2 ã^T Γ ã and the paper's (15) with H* (eq. 6)
      const MatrixXd & H = plant_.inertia(q);
      const VectorXd s_full = out.reference_velocity - v;
      const VectorXd a_err = settings_.a_true - xc.head(p);
      const double parameter_term = 0.5 * a_err.dot(settings_.Gamma * a_err);
      const auto H_e = H.topLeftCorner<6, 6>();
      const auto H_em = H.topRightCorner(6, n);
      const MatrixXd H_star = H.bottomRightCorner(n, n)
                              - H_em.transpose() * Eigen::PartialPivLU<Matrix6d>(H_e).solve(H_em);
      const auto s_q = s_full.tail(n);
      rec.set(Q::lyapunov, 0.5 * s_full.dot(H * s_full) + parameter_term);
      rec.set(Q::lyapunov_paper, 0.5 * s_q.dot(H_star * s_q) + parameter_term);
    }
    if (rec.records(Q::momentum))
      rec.set(Q::momentum, plant_.worldMomentum(q, v));
    rec.next();
  }

  void Simulator::check(double t, const VectorXd & q, const VectorXd & v, const VectorXd & xc) const
  {
    if (!(q.allFinite() && v.allFinite() && xc.allFinite()))
      throw Stop{"non_finite", "non-finite state at " + at(t)};
    if (!settings_.check_limits)
      return;
    for (int i = 0; i < n_; ++i)
    {
      const double p = q[7 + i];
      if (p < lo_inv_[i] || p > hi_inv_[i])
        throw Stop{
          "joint_limit", "joint " + settings_.inverted_joint_names[(size_t)i]
                           + " left its position limits at " + at(t)};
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
    VectorXd q = q0, v = v0, xc = VectorXd::Zero(nx_);
    trajectory_(0.0, ref_);
    ref_time_ = 0.0;
    controller_.initialState(q, v, ref_, xc);
    ControlOutput out;
    long step = 0;
    const auto t0 = std::chrono::steady_clock::now();
    try
    {
      for (long c = 0; c <= ctrl_steps; ++c)
      {
        const double t = double(c * s.substeps) * s.dt;
        control(t, q, v, xc, out);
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
          throw Stop{"interrupted", "interrupted at " + at(double(step) * s.dt)};
      }
    }
    catch (const Stop & e)
    {
      result.complete = false;
      result.message = e.message;
      result.stop_reason = e.reason;
    }
    const std::chrono::duration<double> wall = std::chrono::steady_clock::now() - t0;
    result.steps = step;
    result.wall_time = wall.count();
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
    checkSize(xc.size(), nx_, "xc");
    VectorXd qw(q), vw(v), xw(xc);
    ControlOutput out;
    long k = 0;
    const double dt = settings_.dt;
    auto one = [&]() {
      const double t = t0 + double(k) * dt;
      ++k;
      qw = q;
      vw = v;
      xw = xc;
      control(t, qw, vw, xw, out);
      rk4Step(t, t0 + double(k) * dt, qw, vw, xw, out);
    };
    try
    {
      one(); // the warm-up, and the outputs sized
      return medianTime(one, calls, repeat);
    }
    catch (const Stop & e)
    {
      throw std::runtime_error("timing stopped: " + e.message);
    }
  }

} // namespace ffadapt
