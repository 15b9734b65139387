//
// ffadapt compiled core: the Python bindings (nanobind), the only file that knows Python.
//
// Maps the core's classes to ffadapt._core and its errors to ffadapt's exceptions:
// SingularityError -> ffadapt.exceptions.SingularityError, StateError ("name: problem") ->
// ffadapt.exceptions.StateError, other std::invalid_argument -> ConfigError, any other C++
// exception -> CoreError; each with a one-line message.
//

#include "ffadapt/model.hpp"
#include "ffadapt/simulator.hpp"

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <optional>

namespace nb = nanobind;
using namespace nb::literals;

namespace ffadapt
{
  namespace
  {
    typedef Eigen::Ref<const VectorXd> CVec;
    typedef Eigen::Ref<const RowMatrixXd> CMat;

    std::string firstLine(const char * what)
    {
      std::string s(what);
      return s.substr(0, s.find('\n'));
    }

    void raise(const char * name, const std::string & message)
    {
      nb::object cls = nb::module_::import_("ffadapt.exceptions").attr(name);
      PyErr_SetObject(cls.ptr(), nb::str(message.c_str()).ptr());
    }

    void translate(const std::exception_ptr & p, void *)
    {
      try
      {
        std::rethrow_exception(p);
      }
      catch (const SingularityError & e)
      {
        raise("SingularityError", firstLine(e.what()));
      }
      catch (const StateError & e)
      {
        const std::string msg = firstLine(e.what());
        const size_t colon = msg.find(": ");
        nb::object cls = nb::module_::import_("ffadapt.exceptions").attr("StateError");
        nb::object err = colon == std::string::npos
                           ? cls("core", msg)
                           : cls(msg.substr(0, colon), msg.substr(colon + 2));
        PyErr_SetObject(cls.ptr(), err.ptr());
      }
      catch (const std::invalid_argument & e)
      {
        raise("ConfigError", firstLine(e.what()));
      }
      catch (const std::exception & e)
      {
        raise("CoreError", firstLine(e.what()));
      }
    }

    Reference makeReference(const CVec & pose, const CVec & twist, const CVec & accel)
    {
      checkSize(pose.size(), 7, "reference.pose");
      checkSize(twist.size(), 6, "reference.twist");
      checkSize(accel.size(), 6, "reference.accel");
      Reference ref;
      ref.pose = pose;
      ref.twist = twist;
      ref.accel = accel;
      return ref;
    }

    nb::dict outputDict(const ControlOutput & out)
    {
      nb::dict d;
      d["tau"] = out.tau;
      d["state_derivative"] = out.state_derivative;
      d["reference_velocity"] = out.reference_velocity;
      return d;
    }

    Reading parseReading(const std::string & reading)
    {
      if (reading == "exact")
        return Reading::Exact;
      if (reading == "printed")
        return Reading::Printed;
      throw std::invalid_argument("reading: '" + reading + "' is not one of ('exact', 'printed')");
    }
  } // namespace
} // namespace ffadapt

NB_MODULE(_core, m)
{
  using namespace ffadapt;
  m.doc() = "ffadapt's compiled closed-loop core (C++ on Pinocchio); see cpp/README.md";
  nb::register_exception_translator(&translate);

  nb::class_<Regressor>(
    m, "Regressor", "The exact regressor (ffadapt.dynamics.regressor.Regressor).")
    .def(
      "__init__",
      [](
        Regressor * self, const std::string & xml, const CMat & inertias,
        const std::vector<int> & joint_ids, const std::vector<RowMatrixXd> & maps) {
        if (joint_ids.size() != maps.size())
          throw std::invalid_argument("one parameter map per uncertain body is needed");
        std::vector<UncertainBody> bodies;
        for (size_t k = 0; k < maps.size(); ++k)
        {
          if (maps[k].rows() != 10 || maps[k].cols() != 10)
            throw std::invalid_argument("parameter maps must be 10x10");
          bodies.push_back(UncertainBody{joint_ids[k], Matrix10d(maps[k])});
        }
        new (self) Regressor(buildInvertedModel(xml, inertias), bodies);
      },
      "xml"_a, "inertias"_a, "joint_ids"_a, "maps"_a)
    .def_prop_ro("nv", &Regressor::nv)
    .def_prop_ro("n_params", &Regressor::nParams)
    .def("update", &Regressor::update, "q"_a, "v"_a)
    .def("set_reference_velocity", &Regressor::setReferenceVelocity, "v_r"_a)
    .def("set_reference_acceleration", &Regressor::setReferenceAcceleration, "a_r"_a)
    .def(
      "effort",
      [](const Regressor & r, const CVec & a) {
        VectorXd out(r.nv());
        r.effort(a, out);
        return out;
      },
      "a"_a)
    .def(
      "regressor_transpose",
      [](const Regressor & r, const CVec & u) {
        VectorXd out(r.nParams());
        r.regressorTranspose(u, out);
        return out;
      },
      "u"_a)
    .def(
      "inertia",
      [](const Regressor & r, const CVec & a) {
        MatrixXd out(r.nv(), r.nv());
        r.inertia(a, out);
        return out;
      },
      "a"_a)
    .def(
      "regressor",
      [](Regressor & r, const CVec & v_r, const CVec & a_r) {
        checkSize(v_r.size(), r.nv(), "v_r");
        checkSize(a_r.size(), r.nv(), "a_r");
        VectorXd W(r.nv());
        MatrixXd Y(r.nv(), r.nParams());
        r.regressor(v_r, a_r, W, Y);
        return nb::make_tuple(W, Y);
      },
      "v_r"_a, "a_r"_a)
    .def_prop_ro("H_known", [](const Regressor & r) { return MatrixXd(r.H_known()); })
    .def_prop_ro("C_known", [](const Regressor & r) { return MatrixXd(r.C_known()); })
    .def(
      "time_floor",
      [](Regressor & r, const CVec & q, const CVec & v, int calls, int repeat) {
        nb::gil_scoped_release release;
        return r.timeFloor(q, v, calls, repeat);
      },
      "q"_a, "v"_a, "calls"_a, "repeat"_a = 1,
      "Median time [s] of crba, computeCoriolisMatrix and the uncertain bodies' Jacobians.");

  nb::class_<AdaptiveController>(
    m, "AdaptiveController", "Eqs. (9)-(14) (ffadapt.control.adaptive.AdaptiveController).")
    .def(
      "__init__",
      [](
        AdaptiveController * self, const Regressor & regressor, const MatrixXd & K_v,
        const MatrixXd & Lambda, const MatrixXd & Lambda_q, const MatrixXd & Gamma_inv,
        const VectorXd & a_hat0, bool adapt, const std::string & reading, double dls_damping,
        double nullspace_gain, double centering_gain, const VectorXd & mid,
        const VectorXd & centering_weight) {
        if (K_v.rows() != 6 || K_v.cols() != 6 || Lambda.rows() != 6 || Lambda.cols() != 6)
          throw std::invalid_argument("gains: K_v and Lambda must be 6x6");
        ControllerSettings s;
        s.K_v = K_v;
        s.Lambda = Lambda;
        s.Lambda_q = Lambda_q;
        s.Gamma_inv = Gamma_inv;
        s.a_hat0 = a_hat0;
        s.adapt = adapt;
        s.reading = parseReading(reading);
        s.dls_damping = dls_damping;
        s.nullspace_gain = nullspace_gain;
        s.centering_gain = centering_gain;
        s.mid = mid;
        s.centering_weight = centering_weight;
        new (self) AdaptiveController(regressor, s);
      },
      "regressor"_a, "K_v"_a, "Lambda"_a, "Lambda_q"_a, "Gamma_inv"_a, "a_hat0"_a, "adapt"_a,
      "reading"_a, "dls_damping"_a, "nullspace_gain"_a, "centering_gain"_a, "mid"_a,
      "centering_weight"_a)
    .def("state_size", &AdaptiveController::stateSize)
    .def(
      "initial_state",
      [](
        AdaptiveController & c, const CVec & q, const CVec & v, const CVec & pose,
        const CVec & twist, const CVec & accel) {
        VectorXd state(c.stateSize());
        c.initialState(q, v, makeReference(pose, twist, accel), state);
        return state;
      },
      "q"_a, "v"_a, "pose"_a, "twist"_a, "accel"_a)
    .def(
      "compute",
      [](
        AdaptiveController & c, const CVec & q, const CVec & v, const CVec & pose,
        const CVec & twist, const CVec & accel, const CVec & state) {
        ControlOutput out;
        c.compute(q, v, makeReference(pose, twist, accel), state, out);
        return outputDict(out);
      },
      "q"_a, "v"_a, "pose"_a, "twist"_a, "accel"_a, "state"_a)
    .def(
      "time_compute",
      [](
        AdaptiveController & c, const CVec & q, const CVec & v, const CVec & pose,
        const CVec & twist, const CVec & accel, const CVec & state, int calls, int repeat) {
        const Reference ref = makeReference(pose, twist, accel);
        nb::gil_scoped_release release;
        return c.timeCompute(q, v, ref, state, calls, repeat);
      },
      "q"_a, "v"_a, "pose"_a, "twist"_a, "accel"_a, "state"_a, "calls"_a, "repeat"_a = 1);

  nb::class_<Plant>(m, "Plant", "The true plant: aba, the Lie group, recorded kinematics.")
    .def(
      "__init__",
      [](
        Plant * self, const std::string & xml, const CMat & inertias,
        const std::string & base_frame, const Eigen::Matrix4d & base_offset) {
        new (self) Plant(buildInvertedModel(xml, inertias), base_frame, base_offset);
      },
      "xml"_a, "inertias"_a, "base_frame"_a, "base_offset"_a)
    .def(
      "aba",
      [](Plant & p, const CVec & q, const CVec & v, const CVec & tau_inv) {
        checkSize(q.size(), p.model().nq, "q");
        checkSize(v.size(), p.model().nv, "v");
        checkSize(tau_inv.size(), p.model().nv - 6, "tau");
        VectorXd out(p.model().nv);
        p.aba(q, v, tau_inv, out);
        return out;
      },
      "q"_a, "v"_a, "tau_inv"_a)
    .def(
      "to_base",
      [](Plant & p, const CVec & q, const CVec & v) {
        checkSize(q.size(), p.model().nq, "q");
        checkSize(v.size(), p.model().nv, "v");
        VectorXd qb(p.model().nq), vb(p.model().nv);
        p.toBase(q, v, qb, vb);
        return nb::make_tuple(qb, vb);
      },
      "q"_a, "v"_a)
    .def(
      "inertia",
      [](Plant & p, const CVec & q) {
        checkSize(q.size(), p.model().nq, "q");
        return MatrixXd(p.inertia(q));
      },
      "q"_a)
    .def(
      "time_aba",
      [](Plant & p, const CVec & q, const CVec & v, const CVec & tau_inv, int calls, int repeat) {
        nb::gil_scoped_release release;
        return p.timeAba(q, v, tau_inv, calls, repeat);
      },
      "q"_a, "v"_a, "tau_inv"_a, "calls"_a, "repeat"_a = 1);

  nb::class_<InclinedCircle>(
    m, "InclinedCircle", "The inclined circle (ffadapt.sim.trajectory.InclinedCircle).")
    .def(
      "__init__",
      [](
        InclinedCircle * self, const Eigen::Vector3d & center, const Eigen::Vector3d & u,
        const Eigen::Vector3d & w, const Eigen::Vector4d & quat, double radius, double period,
        double ramp, double direction, double start_angle) {
        new (self) InclinedCircle{center, u, w, quat, radius, period, ramp, direction, start_angle};
      },
      "center"_a, "u"_a, "w"_a, "quat"_a, "radius"_a, "period"_a, "ramp"_a, "direction"_a,
      "start_angle"_a)
    .def(
      "__call__",
      [](const InclinedCircle & c, double t) {
        Reference ref;
        c(t, ref);
        return nb::make_tuple(VectorXd(ref.pose), VectorXd(ref.twist), VectorXd(ref.accel));
      },
      "t"_a);

  nb::class_<Simulator>(m, "Simulator", "The closed loop (ffadapt.sim.loop.Simulator).")
    .def(
      "__init__",
      [](
        Simulator * self, const Plant & plant, const AdaptiveController & controller,
        const InclinedCircle & trajectory, double dt, const std::string & mode, int substeps,
        int record_every, bool check_limits, std::optional<MatrixXd> Gamma,
        std::optional<VectorXd> a_true, const VectorXd & lower, const VectorXd & upper,
        const std::vector<std::string> & inverted_joint_names) {
        SimulatorSettings s;
        s.dt = dt;
        if (mode == "continuous")
          s.mode = Mode::Continuous;
        else if (mode == "sampled")
          s.mode = Mode::Sampled;
        else
          throw std::invalid_argument(
            "mode '" + mode + "' is not one of ('continuous', 'sampled')");
        s.substeps = substeps;
        s.record_every = record_every;
        s.check_limits = check_limits;
        s.lyapunov = Gamma.has_value() && a_true.has_value();
        if (s.lyapunov)
        {
          s.Gamma = *Gamma;
          s.a_true = *a_true;
        }
        s.lower = lower;
        s.upper = upper;
        s.inverted_joint_names = inverted_joint_names;
        new (self) Simulator(plant, controller, trajectory, s);
      },
      "plant"_a, "controller"_a, "trajectory"_a, "dt"_a, "mode"_a, "substeps"_a, "record_every"_a,
      "check_limits"_a, "Gamma"_a.none(), "a_true"_a.none(), "lower"_a, "upper"_a,
      "inverted_joint_names"_a)
    .def(
      "run",
      [](
        Simulator & sim, const VectorXd & q0, const VectorXd & v0, long steps,
        std::optional<nb::callable> progress, int poll_every) {
        // polled with the GIL held: a pending Ctrl-C (or SIGTERM mapped to
        // KeyboardInterrupt) stops the run as interrupted, as in the Python loop
        Poll poll = [&progress](long done) -> bool {
          nb::gil_scoped_acquire gil;
          if (PyErr_CheckSignals() != 0)
          {
            PyErr_Clear();
            return true;
          }
          if (progress)
          {
            try
            {
              (*progress)(done);
            }
            catch (nb::python_error & e)
            {
              if (e.matches(PyExc_KeyboardInterrupt))
                return true;
              e.discard_as_unraisable("ffadapt._core.Simulator.run progress");
            }
          }
          return false;
        };
        RunResult r;
        {
          nb::gil_scoped_release release;
          r = sim.run(q0, v0, steps, poll, poll_every);
        }
        const Recorder & rec = r.record;
        const Eigen::Index k = rec.rows;
        auto mat = [k](const RowMatrixXd & x) {
          return nb::cast(RowMatrixXd(x.topRows(k)), nb::rv_policy::move);
        };
        auto vec = [k](const RowMatrixXd & x) {
          return nb::cast(VectorXd(x.col(0).head(k)), nb::rv_policy::move);
        };
        nb::dict arrays;
        arrays["t"] = vec(rec.t);
        arrays["base_pose"] = mat(rec.base_pose);
        arrays["base_twist"] = mat(rec.base_twist);
        arrays["phi"] = mat(rec.phi);
        arrays["dphi"] = mat(rec.dphi);
        arrays["tau"] = mat(rec.tau);
        arrays["ee_pose"] = mat(rec.ee_pose);
        arrays["ee_twist"] = mat(rec.ee_twist);
        arrays["ee_pose_des"] = mat(rec.ee_pose_des);
        arrays["ee_twist_des"] = mat(rec.ee_twist_des);
        arrays["a_hat"] = mat(rec.a_hat);
        arrays["lyapunov"] = vec(rec.lyapunov);
        arrays["lyapunov_paper"] = vec(rec.lyapunov_paper);
        arrays["clearance"] = vec(rec.clearance);
        arrays["momentum"] = mat(rec.momentum);
        nb::dict out;
        out["arrays"] = arrays;
        out["complete"] = r.complete;
        out["message"] = r.message;
        out["stop_reason"] = r.stop_reason;
        out["steps"] = r.steps;
        out["wall_time"] = r.wall_time;
        return out;
      },
      "q0"_a, "v0"_a, "steps"_a, "progress"_a.none() = nb::none(), "poll_every"_a = 200)
    .def(
      "time_step",
      [](
        Simulator & sim, const CVec & q, const CVec & v, const CVec & xc, double t0, int calls,
        int repeat) {
        nb::gil_scoped_release release;
        return sim.timeStep(q, v, xc, t0, calls, repeat);
      },
      "q"_a, "v"_a, "xc"_a, "t0"_a, "calls"_a, "repeat"_a = 1);
}
