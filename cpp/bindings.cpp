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
#include <nanobind/stl/pair.h>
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

    // the Python side's names of the two enumerations (AdaptiveController.reading,
    // RunSettings.mode)
    Reading parseReading(const std::string & reading)
    {
      if (reading == "exact")
        return Reading::Exact;
      if (reading == "printed")
        return Reading::Printed;
      throw std::invalid_argument("reading: '" + reading + "' is not one of ('exact', 'printed')");
    }

    std::string readingName(Reading reading)
    {
      return reading == Reading::Exact ? "exact" : "printed";
    }

    Mode parseMode(const std::string & mode)
    {
      if (mode == "continuous")
        return Mode::Continuous;
      if (mode == "sampled")
        return Mode::Sampled;
      throw std::invalid_argument("mode '" + mode + "' is not one of ('continuous', 'sampled')");
    }

    std::string modeName(Mode mode)
    {
      return mode == Mode::Continuous ? "continuous" : "sampled";
    }

    /// A run as Python sees it: the rows by run-file key, and why the run stopped early.
    struct RunOutput
    {
      nb::dict arrays;
      bool complete;
      std::string message, stop_reason;
      long steps;
      double wall_time;
    };

    /// The filled rows of each column: (rows,) for a number a row, (rows, width) otherwise.
    nb::dict recordedArrays(const Recorder & rec)
    {
      const Eigen::Index k = rec.rows();
      nb::dict arrays;
      for (const Recorder::Column & c : rec.columns())
        arrays[c.name.c_str()] = c.scalar
                                   ? nb::cast(VectorXd(c.data.col(0).head(k)), nb::rv_policy::move)
                                   : nb::cast(RowMatrixXd(c.data.topRows(k)), nb::rv_policy::move);
      return arrays;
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

  nb::class_<ControllerSettings>(
    m, "ControllerSettings",
    "Gains and options of the compiled controller, named as ffadapt.control.adaptive."
    "AdaptiveController holds them (the values checked there, the sizes by the controller).")
    .def(nb::init<>())
    .def_rw("K_v", &ControllerSettings::K_v, "(6, 6) output error gain of (9) [1/s].")
    .def_rw("Lambda", &ControllerSettings::Lambda, "(6, 6) Cartesian gain of (11).")
    .def_rw("Lambda_q", &ControllerSettings::Lambda_q, "(n, n) joint gain of (12), URDF order.")
    .def_rw("Gamma_inv", &ControllerSettings::Gamma_inv, "(p, p) adaptation gain of (13).")
    .def_rw("a_hat0", &ControllerSettings::a_hat0, "(p,) initial estimate.")
    .def_rw("adapt", &ControllerSettings::adapt, "Integrate (13); False freezes a_hat.")
    .def_prop_rw(
      "reading", [](const ControllerSettings & s) { return readingName(s.reading); },
      [](ControllerSettings & s, const std::string & r) { s.reading = parseReading(r); },
      "'exact' or 'printed': the reading of (11).")
    .def_rw("dls_damping", &ControllerSettings::dls_damping, "λ of the DLS inverse [kg m].")
    .def_rw("nullspace_gain", &ControllerSettings::nullspace_gain, "K_n [1/s].")
    .def_rw("centering_gain", &ControllerSettings::centering_gain, "K_c [rad^2/s].")
    .def_rw(
      "centering_mid", &ControllerSettings::centering_mid,
      "(n,) joint-range middle [rad], inverted chain's coordinates.")
    .def_rw(
      "centering_weight", &ControllerSettings::centering_weight,
      "(n,) 1 / half-range^2 [1/rad^2], inverted chain's order.");

  nb::class_<AdaptiveController>(
    m, "AdaptiveController", "Eqs. (9)-(14) (ffadapt.control.adaptive.AdaptiveController).")
    .def(nb::init<const Regressor &, const ControllerSettings &>(), "regressor"_a, "settings"_a)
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

  nb::class_<CircleSettings>(
    m, "CircleSettings",
    "The circle as ffadapt.sim.trajectory.InclinedCircle computed it, by its attribute names.")
    .def(nb::init<>())
    .def_rw("center", &CircleSettings::center, "(3,) centre [m], world frame.")
    .def_rw("u", &CircleSettings::u, "(3,) first vector of the plane.")
    .def_rw("w", &CircleSettings::w, "(3,) second vector of the plane.")
    .def_rw("quat", &CircleSettings::quat, "(4,) constant orientation (x, y, z, w).")
    .def_rw("radius", &CircleSettings::radius, "[m].")
    .def_rw("period", &CircleSettings::period, "One revolution at full rate [s].")
    .def_rw("ramp", &CircleSettings::ramp, "Ramp-up of the rate [s].")
    .def_rw("direction", &CircleSettings::direction, "+1 or -1.")
    .def_rw("start_angle", &CircleSettings::start_angle, "θ0 [rad].");

  nb::class_<InclinedCircle>(
    m, "InclinedCircle", "The inclined circle (ffadapt.sim.trajectory.InclinedCircle).")
    .def(nb::init<const CircleSettings &>(), "settings"_a)
    .def(
      "__call__",
      [](const InclinedCircle & c, double t) {
        Reference ref;
        c(t, ref);
        return nb::make_tuple(VectorXd(ref.pose), VectorXd(ref.twist), VectorXd(ref.accel));
      },
      "t"_a);

  nb::class_<SimulatorSettings>(
    m, "SimulatorSettings",
    "A run's settings by the names of ffadapt.sim.settings.RunSettings (which checks them), "
    "the robot's limits, and Gamma and a_true for the Lyapunov functions (both or neither).")
    .def(nb::init<>())
    .def_rw("dt", &SimulatorSettings::dt, "Integration step [s].")
    .def_prop_rw(
      "mode", [](const SimulatorSettings & s) { return modeName(s.mode); },
      [](SimulatorSettings & s, const std::string & mode) { s.mode = parseMode(mode); },
      "'continuous' or 'sampled'.")
    .def_rw("substeps", &SimulatorSettings::substeps, "Integration steps per control period.")
    .def_rw("record_every", &SimulatorSettings::record_every, "Control periods per row.")
    .def_rw("check_limits", &SimulatorSettings::check_limits, "Stop at a joint limit.")
    .def_rw("Gamma", &SimulatorSettings::Gamma, "(p, p) Γ, or empty.")
    .def_rw("a_true", &SimulatorSettings::a_true, "(p,) true parameters, or empty.")
    .def_rw("lower", &SimulatorSettings::lower, "(n,) lower position limits, URDF order [rad].")
    .def_rw("upper", &SimulatorSettings::upper, "(n,) upper position limits, URDF order [rad].")
    .def_rw(
      "inverted_joint_names", &SimulatorSettings::inverted_joint_names,
      "(n,) joint names, inverted chain's order.");

  nb::class_<RunOutput>(m, "RunResult", "A compiled run: its rows and how it ended.")
    .def_ro("arrays", &RunOutput::arrays, "Rows by run-file key, in the order of the keys.")
    .def_ro("complete", &RunOutput::complete)
    .def_ro("message", &RunOutput::message, "Why the run stopped early ('' if complete).")
    .def_ro("stop_reason", &RunOutput::stop_reason, "The category of the message.")
    .def_ro("steps", &RunOutput::steps, "Integration steps taken.")
    .def_ro("wall_time", &RunOutput::wall_time, "[s].");

  nb::class_<Simulator>(m, "Simulator", "The closed loop (ffadapt.sim.loop.Simulator).")
    .def(
      nb::init<
        const Plant &, const AdaptiveController &, const InclinedCircle &,
        const SimulatorSettings &, const RowShapes &>(),
      "plant"_a, "controller"_a, "trajectory"_a, "settings"_a, "keys"_a,
      "keys: the run-file keys to record and their per-row shapes (ffadapt.sim.schema."
      "row_shapes(n, (), p).items()).")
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
        const RunResult r = [&]() {
          nb::gil_scoped_release release;
          return sim.run(q0, v0, steps, poll, poll_every);
        }();
        return RunOutput{
          recordedArrays(r.record), r.complete, r.message, r.stop_reason, r.steps, r.wall_time};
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
