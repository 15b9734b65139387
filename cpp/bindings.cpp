//
// ffadapt compiled core: the Python bindings (nanobind), the only file that knows Python.
//
// Maps the core's classes to ffadapt._core and its errors to ffadapt's exceptions:
// SingularityError -> ffadapt.exceptions.SingularityError, StateError ("name: problem") ->
// ffadapt.exceptions.StateError, other std::invalid_argument -> ConfigError, any other C++
// exception -> CoreError; each with a one-line message. Here too: the Python controller that
// the closed loop calls back (PythonController), and the noise streams the Python side draws.
//

#include "ffadapt/adaptive.hpp"
#include "ffadapt/consistency.hpp"
#include "ffadapt/dynamics.hpp"
#include "ffadapt/model.hpp"
#include "ffadapt/navigation.hpp"
#include "ffadapt/simulator.hpp"

#include <nanobind/eigen/dense.h>
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/function.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <memory>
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

    /// A 1-D float64 array of any stride, as a Python callback returns it.
    typedef nb::ndarray<const double, nb::ndim<1>, nb::device::cpu> CArray1;
    /// A writable contiguous float64 buffer that the Python side allocated.
    typedef nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu> Buffer;

    /// out = the array (size checked), strided reads.
    void copyArray(const CArray1 & a, Eigen::Ref<VectorXd> out, const char * what)
    {
      if (Eigen::Index(a.shape(0)) != out.size())
        throw std::runtime_error(
          std::string(what) + ": " + std::to_string(a.shape(0)) + " entries but "
          + std::to_string(out.size()) + " expected");
      const auto view = a.view();
      for (Eigen::Index i = 0; i < out.size(); ++i)
        out[i] = view(size_t(i));
    }

    Buffer buffer(const nb::object & owner, const char * name, Eigen::Index size)
    {
      Buffer b = nb::cast<Buffer>(owner.attr(name));
      if (Eigen::Index(b.shape(0)) != size)
        throw std::invalid_argument(
          std::string(name) + ": " + std::to_string(b.shape(0)) + " entries but "
          + std::to_string(size) + " expected");
      return b;
    }

    Buffer buffer(const nb::dict & buffers, const char * name, Eigen::Index size)
    {
      if (!buffers.contains(name))
        throw std::invalid_argument(std::string("buffers: no ") + name);
      Buffer b = nb::cast<Buffer>(buffers[name]);
      if (Eigen::Index(b.shape(0)) != size)
        throw std::invalid_argument(
          std::string(name) + ": " + std::to_string(b.shape(0)) + " entries but "
          + std::to_string(size) + " expected");
      return b;
    }

    void fill(Buffer & b, const double * data, Eigen::Index size)
    {
      std::copy(data, data + size, b.data());
    }

    ///
    /// A Python ffadapt.control.Controller on the compiled plant: the calls of the Controller
    /// interface go to the methods of ``glue`` (ffadapt.sim.compiled.PythonControl), which
    /// calls the user's controller with its one Measurement and Reference of the run, whose
    /// arrays are read-only views of the buffers written here (q_buffer, v_buffer,
    /// pose_buffer, twist_buffer, accel_buffer, state_buffer), and checks what it returns as
    /// the Python loop does. A contract breach comes back as the Python loop's _Stop (its
    /// ``reason`` and message), Ctrl-C as KeyboardInterrupt; anything else propagates.
    ///
    class PythonController : public Controller
    {
    public:
      PythonController(nb::object glue, int nq, int nv, int p)
      : glue_(glue)
      , nq_(nq)
      , nv_(nv)
      , p_(p)
      , q_(buffer(glue, "q_buffer", nq))
      , v_(buffer(glue, "v_buffer", nv))
      , pose_(buffer(glue, "pose_buffer", 7))
      , twist_(buffer(glue, "twist_buffer", 6))
      , accel_(buffer(glue, "accel_buffer", 6))
      , start_(glue.attr("start"))
      , compute_(glue.attr("compute"))
      , estimate_(glue.attr("estimate"))
      , stop_(glue.attr("Stop"))
      {
        if (p < 0)
          throw std::invalid_argument("parameter count must be >= 0");
      }

      int parameterCount() const override
      {
        return p_;
      }

      bool needsPython() const override
      {
        return true;
      }

      void initialState(const Measurement & m, const Reference & ref, VectorXd & state) override
      {
        nb::gil_scoped_acquire gil;
        load(m, ref);
        const CArray1 x = nb::cast<CArray1>(call([&]() { return start_(m.t); }));
        state.resize(Eigen::Index(x.shape(0)));
        copyArray(x, state, "initial state");
        state_ = buffer(glue_, "state_buffer", state.size());
      }

      void compute(
        double t,
        const Measurement & m,
        const Reference & ref,
        const Eigen::Ref<const VectorXd> & state,
        ControlOutput & out) override
      {
        nb::gil_scoped_acquire gil;
        load(m, ref);
        checkState(state);
        fill(state_, state.data(), state.size());
        const nb::tuple r = nb::cast<nb::tuple>(call([&]() { return compute_(t, m.t); }));
        const CArray1 tau = nb::cast<CArray1>(r[0]), xdot = nb::cast<CArray1>(r[1]);
        out.tau.resize(nv_ - 6);
        copyArray(tau, out.tau, "tau");
        out.state_derivative.resize(state.size());
        copyArray(xdot, out.state_derivative, "state_derivative");
        if (r[2].is_none())
          out.reference_velocity.resize(0);
        else
        {
          const CArray1 v_r = nb::cast<CArray1>(r[2]);
          out.reference_velocity.resize(Eigen::Index(v_r.shape(0)));
          copyArray(v_r, out.reference_velocity, "reference_velocity");
        }
      }

      void parameterEstimate(
        double t, const Eigen::Ref<const VectorXd> & state, Eigen::Ref<VectorXd> a_hat) override
      {
        nb::gil_scoped_acquire gil;
        checkState(state);
        fill(state_, state.data(), state.size());
        const nb::object a = call([&]() { return estimate_(t); });
        if (a.is_none())
        {
          a_hat.setConstant(std::numeric_limits<double>::quiet_NaN());
          return;
        }
        copyArray(nb::cast<CArray1>(a), a_hat, "parameter_estimate");
      }

    private:
      /// The state's buffer is the one initialState sized (a call before it is refused).
      void checkState(const Eigen::Ref<const VectorXd> & state) const
      {
        if (!state_.is_valid())
          throw std::logic_error("the Python controller was called before its initial state");
        if (Eigen::Index(state_.shape(0)) != state.size())
          throw std::logic_error(
            "the Python controller's state has " + std::to_string(state.size())
            + " entries, its initial state " + std::to_string(state_.shape(0)));
      }

      void load(const Measurement & m, const Reference & ref)
      {
        if (m.q.size() != nq_ || m.v.size() != nv_)
          throw std::logic_error("measurement of the wrong size");
        fill(q_, m.q.data(), nq_);
        fill(v_, m.v.data(), nv_);
        fill(pose_, ref.pose.data(), 7);
        fill(twist_, ref.twist.data(), 6);
        fill(accel_, ref.accel.data(), 6);
      }

      /// The glue's call; its _Stop as a Stop, KeyboardInterrupt as an interruption, any
      /// other Python error propagated as it is.
      template<typename Call>
      nb::object call(Call && f)
      {
        try
        {
          return f();
        }
        catch (nb::python_error & e)
        {
          if (e.matches(stop_))
          {
            const std::string reason = nb::cast<std::string>(e.value().attr("reason"));
            const std::string message = nb::cast<std::string>(nb::str(e.value()));
            throw Stop(reason, message);
          }
          if (e.matches(PyExc_KeyboardInterrupt))
            throw Stop("interrupted", "");
          throw Propagate(std::current_exception());
        }
      }

      nb::object glue_;
      int nq_, nv_, p_;
      Buffer q_, v_, pose_, twist_, accel_, state_;
      nb::object start_, compute_, estimate_, stop_;
    };

    /// A writable row-major float64 matrix that the Python side allocated.
    typedef nb::ndarray<double, nb::ndim<2>, nb::c_contig, nb::device::cpu> Buffer2;

    Buffer2
    buffer2(const nb::dict & buffers, const char * name, Eigen::Index rows, Eigen::Index cols)
    {
      if (!buffers.contains(name))
        throw std::invalid_argument(std::string("buffers: no ") + name);
      Buffer2 b = nb::cast<Buffer2>(buffers[name]);
      if (Eigen::Index(b.shape(0)) != rows || Eigen::Index(b.shape(1)) != cols)
        throw std::invalid_argument(
          std::string(name) + ": shape (" + std::to_string(b.shape(0)) + ", "
          + std::to_string(b.shape(1)) + ") but expected (" + std::to_string(rows) + ", "
          + std::to_string(cols) + ")");
      return b;
    }

    ///
    /// The dynamic quantities written, call by call, into numpy arrays that the Python side
    /// made once (ffadapt.dynamics.compiled.CompiledDynamics: their read-only views are the
    /// fields of its Dynamics).
    ///
    struct BoundDynamics
    {
      BoundDynamics(DynamicsQuantities d, const nb::dict & buffers)
      : dyn(std::move(d))
      {
        const int nv = dyn.nv(), n = nv - 6;
        H = buffer2(buffers, "H", nv, nv);
        C = buffer2(buffers, "C", nv, nv);
        J_star_e = buffer2(buffers, "J_star_e", 6, n);
        H_star = buffer2(buffers, "H_star", n, n);
        J_b = buffer2(buffers, "J_b", 6, nv);
        J_star_b = buffer2(buffers, "J_star_b", 6, n);
        L_e = buffer(buffers, "L_e", 6);
        c_star = buffer(buffers, "c_star", n);
      }

      static void write(Buffer2 & b, const MatrixXd & m)
      {
        Eigen::Map<RowMatrixXd>(b.data(), m.rows(), m.cols()) = m;
      }

      void compute(const CVec & q, const CVec & v)
      {
        dyn.compute(q, v);
        write(H, dyn.H);
        write(C, dyn.C);
        write(J_star_e, dyn.J_star_e);
        write(H_star, dyn.H_star);
        write(J_b, dyn.J_b);
        write(J_star_b, dyn.J_star_b);
        fill(L_e, dyn.L_e.data(), 6);
        fill(c_star, dyn.c_star.data(), dyn.c_star.size());
      }

      DynamicsQuantities dyn;
      Buffer2 H, C, J_star_e, H_star, J_b, J_star_b;
      Buffer L_e, c_star;
    };

    /// A noise stream whose blocks come from a Python ffadapt.sim.noise.NoiseStream (its
    /// block() and reset()).
    std::shared_ptr<NoiseStream> pythonStream(const nb::object & stream)
    {
      const int width = nb::cast<int>(stream.attr("width"));
      const int rows = nb::cast<int>(stream.attr("block_rows"));
      nb::object block = stream.attr("block"), reset = stream.attr("reset");
      auto draw = [block](RowMatrixXd & out) {
        nb::gil_scoped_acquire gil;
        typedef nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu> Block;
        const Block b = nb::cast<Block>(block());
        if (Eigen::Index(b.shape(0)) != out.rows() || Eigen::Index(b.shape(1)) != out.cols())
          throw std::runtime_error("noise stream: a block of the wrong shape");
        std::copy(b.data(), b.data() + out.size(), out.data());
      };
      auto restart = [reset]() {
        nb::gil_scoped_acquire gil;
        reset();
      };
      return std::make_shared<NoiseStream>(width, rows, draw, restart);
    }

    /// A run as Python sees it: the rows by run-file key, and why the run stopped early.
    struct RunOutput
    {
      nb::dict arrays;
      bool complete;
      std::string message, stop_reason;
      long steps;
      double wall_time;
      nb::object saturated_samples, saturated_per_joint; // None without actuators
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

  m.def(
    "project_consistent",
    [](
      const CVec & x, const Eigen::Ref<const MatrixXd> & G, int n_bodies, double tol,
      int max_steps) {
      Projection out = projectConsistent(x, G, n_bodies, tol, max_steps);
      return nb::make_tuple(out.x, out.newton_steps, out.gap, out.residual);
    },
    "x"_a, "metric"_a, "n_bodies"_a, "tol"_a, "max_steps"_a,
    "The interior-point projection onto consistent parameters "
    "(ffadapt.dynamics.consistency, method 'interior-point'): (x, newton_steps, gap, residual).");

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
      [](Regressor & r, const CVec & a) {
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

  nb::class_<BoundDynamics>(
    m, "Dynamics",
    "The quantities of ffadapt.dynamics.compute_dynamics, written into given arrays "
    "(ffadapt.dynamics.compiled.CompiledDynamics).")
    .def(
      "__init__",
      [](
        BoundDynamics * self, const std::string & xml, const CMat & inertias,
        const std::string & base_frame, const Eigen::Matrix4d & base_offset,
        const nb::dict & buffers) {
        new (self) BoundDynamics(
          DynamicsQuantities(buildInvertedModel(xml, inertias), base_frame, base_offset), buffers);
      },
      "xml"_a, "inertias"_a, "base_frame"_a, "base_offset"_a, "buffers"_a,
      "buffers: float64 C-contiguous arrays by name: H, C (nv, nv), J_star_e (6, n), H_star "
      "(n, n), J_b (6, nv), J_star_b (6, n), L_e (6,), c_star (n,); kept and written by "
      "compute.")
    .def("compute", &BoundDynamics::compute, "q"_a, "v"_a)
    .def(
      "time_floor",
      [](BoundDynamics & d, const CVec & q, const CVec & v, int calls, int repeat) {
        nb::gil_scoped_release release;
        return d.dyn.timeFloor(q, v, calls, repeat);
      },
      "q"_a, "v"_a, "calls"_a, "repeat"_a = 1,
      "Median time [s] of crba, computeCoriolisMatrix and getFrameJacobian at (q, v).");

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

  nb::class_<Controller>(
    m, "Controller", "A controller the closed loop calls (ffadapt.control.Controller).");

  nb::class_<AdaptiveController, Controller>(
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

  nb::class_<PythonController, Controller>(
    m, "PythonController",
    "A Python ffadapt.control.Controller called back by the closed loop through glue "
    "(ffadapt.sim.compiled.PythonControl).")
    .def(nb::init<nb::object, int, int, int>(), "glue"_a, "nq"_a, "nv"_a, "p"_a);

  nb::class_<Plant>(m, "Plant", "The true plant: aba, the Lie group, recorded kinematics.")
    .def(
      "__init__",
      [](
        Plant * self, const std::string & xml, const CMat & inertias,
        const std::string & base_frame, const Eigen::Matrix4d & base_offset,
        const std::string & base_xml, const std::string & ee_frame) {
        new (self) Plant(buildInvertedModel(xml, inertias), base_frame, base_offset);
        if (!base_xml.empty())
          self->setBaseChain(buildKinematicModel(base_xml), ee_frame);
      },
      "xml"_a, "inertias"_a, "base_frame"_a, "base_offset"_a, "base_xml"_a = "", "ee_frame"_a = "",
      "base_xml: the base-rooted URDF (robot.urdf_xml()) and ee_frame its end-effector link, "
      "for the servicer's navigation filter (optional).")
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
      "end_effector_twist",
      [](Plant & p, const CVec & q_base, const CVec & v_base) {
        checkSize(q_base.size(), p.model().nq, "q_base");
        checkSize(v_base.size(), p.model().nv, "v_base");
        if (!p.hasBaseChain())
          throw std::invalid_argument("the plant was built without its base-rooted chain");
        VectorXd out(6);
        p.endEffectorTwist(q_base, v_base, out);
        return out;
      },
      "q_base"_a, "v_base"_a)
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
    .def_rw("start_angle", &CircleSettings::start_angle, "θ0 [rad].")
    .def_rw("excited", &CircleSettings::excited, "The excitation is superposed.")
    .def_rw("excitation", &CircleSettings::excitation, "The excitation (used if excited).");

  nb::class_<Excitation>(
    m, "Excitation", "The excitation as ffadapt.sim.trajectory.Excitation, by its field names.")
    .def(nb::init<>())
    .def_rw("radius_amplitude", &Excitation::radius_amplitude, "A_r [m].")
    .def_rw("radius_frequency", &Excitation::radius_frequency, "f_r [Hz].")
    .def_rw("orientation_amplitude", &Excitation::orientation_amplitude, "(3,) [rad].")
    .def_rw("orientation_frequency", &Excitation::orientation_frequency, "(3,) [Hz].")
    .def_rw("ramp", &Excitation::ramp, "Envelope duration [s].");

  nb::class_<MeasurementModel>(
    m, "MeasurementModel", "A sensor model over one run (ffadapt.sim.sensors.MeasurementModel).")
    .def("reset", &MeasurementModel::reset)
    .def(
      "measure",
      [](MeasurementModel & s, double t, const CVec & q, const CVec & v) {
        Measurement out;
        s.measure(t, q, v, out);
        return nb::make_tuple(out.t, out.q, out.v);
      },
      "t"_a, "q"_a, "v"_a, "(t of the sample, q, v) the controller gets at sample time t.");

  nb::class_<SensorNoise>(
    m, "SensorNoise", "Noise levels by the field names of ffadapt.sim.sensors.SensorNoise.")
    .def(nb::init<>())
    .def_rw("ee_position", &SensorNoise::ee_position)
    .def_rw("ee_attitude", &SensorNoise::ee_attitude)
    .def_rw("ee_linear_velocity", &SensorNoise::ee_linear_velocity)
    .def_rw("ee_angular_velocity", &SensorNoise::ee_angular_velocity)
    .def_rw("ee_angular_velocity_bias", &SensorNoise::ee_angular_velocity_bias)
    .def_rw("joint_angle", &SensorNoise::joint_angle)
    .def_rw("joint_rate", &SensorNoise::joint_rate)
    .def_rw("joint_rate_bias", &SensorNoise::joint_rate_bias)
    .def_rw("encoder_counts", &SensorNoise::encoder_counts)
    .def_rw("latency", &SensorNoise::latency);

  nb::class_<SensorModel, MeasurementModel>(
    m, "SensorModel", "White noise, bias walks, quantisation, latency (ffadapt.sim.sensors).")
    .def(
      "__init__",
      [](
        SensorModel * self, int n, const SensorNoise & levels, double control_period,
        const nb::object & noise) {
        new (self) SensorModel(n, levels, control_period, pythonStream(noise));
      },
      "n"_a, "levels"_a, "control_period"_a, "noise"_a,
      "noise: the ffadapt.sim.noise.NoiseStream of the run (width 15 + 3 n).");

  nb::class_<ServicerSensors>(
    m, "ServicerSensors",
    "A servicer's sensors as ffadapt.sim.navigation.ServicerSensorModel computed them.")
    .def(nb::init<>())
    .def_rw("vision_position", &ServicerSensors::vision_position)
    .def_rw("vision_attitude", &ServicerSensors::vision_attitude)
    .def_rw("gyro_noise", &ServicerSensors::gyro_noise)
    .def_rw("gyro_bias", &ServicerSensors::gyro_bias)
    .def_rw("joint_angle", &ServicerSensors::joint_angle)
    .def_rw("encoder_counts", &ServicerSensors::encoder_counts)
    .def_rw("latency", &ServicerSensors::latency)
    .def_rw("dt", &ServicerSensors::dt, "The control period [s].")
    .def_rw("frame_every", &ServicerSensors::frame_every)
    .def_rw("frame_latency", &ServicerSensors::frame_latency)
    .def_rw("gain_attitude", &ServicerSensors::gain_attitude)
    .def_rw("alpha", &ServicerSensors::alpha)
    .def_rw("beta", &ServicerSensors::beta)
    .def_rw("sos", &ServicerSensors::sos, "(1, 6) the joint rates' and the gyro's filter.")
    .def_rw(
      "zi_step", &ServicerSensors::zi_step,
      "(1, 2) the filter's memory at rest under a unit input (scipy.signal.sosfilt_zi).");

  nb::class_<ServicerSensorModel, MeasurementModel>(
    m, "ServicerSensorModel",
    "The servicer's sensors and navigation filter (ffadapt.sim.navigation).")
    .def(
      "__init__",
      [](
        ServicerSensorModel * self, const Plant & kinematics, const ServicerSensors & settings,
        const nb::object & noise) {
        new (self) ServicerSensorModel(kinematics, settings, pythonStream(noise));
      },
      "kinematics"_a, "settings"_a, "noise"_a,
      "kinematics: a Plant built with its base-rooted chain; noise: the run's "
      "ffadapt.sim.noise.NoiseStream (width 12 + n).");

  nb::class_<ActuatorModel>(
    m, "ActuatorModel", "Actuators by the field names of ffadapt.sim.actuators.ActuatorModel.")
    .def(nb::init<>())
    .def_rw("saturate", &ActuatorModel::saturate)
    .def_rw("torque_noise", &ActuatorModel::torque_noise)
    .def_rw("lag", &ActuatorModel::lag);

  nb::class_<Actuators>(m, "Actuators", "The actuators over one run (ffadapt.sim.actuators).")
    .def(
      "__init__",
      [](
        Actuators * self, const ActuatorModel & model, const CVec & effort,
        const nb::object & noise) { new (self) Actuators(model, effort, pythonStream(noise)); },
      "model"_a, "effort"_a, "noise"_a,
      "effort: (n,) limits, URDF order [N m]; noise: the run's ffadapt.sim.noise.NoiseStream.")
    .def("reset", &Actuators::reset)
    .def(
      "command",
      [](Actuators & a, double t, const CVec & tau) {
        checkSize(tau.size(), a.saturatedPerJoint().size(), "tau");
        a.command(t, tau);
      },
      "t"_a, "tau"_a)
    .def(
      "applied",
      [](const Actuators & a, double t) {
        VectorXd out(a.saturatedPerJoint().size());
        a.applied(t, out);
        return out;
      },
      "t"_a)
    .def_prop_ro("saturated_samples", &Actuators::saturatedSamples)
    .def_prop_ro("saturated_per_joint", [](const Actuators & a) { return a.saturatedPerJoint(); });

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
    .def_ro("wall_time", &RunOutput::wall_time, "[s].")
    .def_ro(
      "saturated_samples", &RunOutput::saturated_samples,
      "Control samples with a clipped command (None without actuators).")
    .def_ro(
      "saturated_per_joint", &RunOutput::saturated_per_joint,
      "The same per joint, URDF order (None without actuators).");

  nb::class_<Simulator>(m, "Simulator", "The closed loop (ffadapt.sim.loop.Simulator).")
    .def(
      nb::init<
        const Plant &, Controller &, const InclinedCircle &, const SimulatorSettings &,
        const RowShapes &, MeasurementModel *, Actuators *>(),
      "plant"_a, "controller"_a, "trajectory"_a, "settings"_a, "keys"_a,
      "sensors"_a.none() = nb::none(), "actuators"_a.none() = nb::none(), nb::keep_alive<1, 3>(),
      nb::keep_alive<1, 7>(), nb::keep_alive<1, 8>(),
      "keys: the run-file keys to record and their per-row shapes (ffadapt.sim.schema."
      "row_shapes(n, groups, p).items()); the controller, sensors and actuators are used, not "
      "copied (one run at a time).")
    .def_prop_ro("needs_python", &Simulator::needsPython)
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
        // a Python controller is called with the GIL held throughout; otherwise the run
        // releases it (the noise streams take it for each block)
        auto go = [&]() {
          try
          {
            return sim.run(q0, v0, steps, poll, poll_every);
          }
          catch (const Propagate & e)
          {
            std::rethrow_exception(e.error);
          }
        };
        const RunResult r = [&]() {
          if (sim.needsPython())
            return go();
          nb::gil_scoped_release release;
          return go();
        }();
        nb::object samples = nb::none(), per_joint = nb::none();
        if (r.has_actuators)
        {
          samples = nb::cast(r.saturated_samples);
          nb::list joints;
          for (Eigen::Index i = 0; i < r.saturated_per_joint.size(); ++i)
            joints.append(r.saturated_per_joint[i]);
          per_joint = joints;
        }
        return RunOutput{
          recordedArrays(r.record),
          r.complete,
          r.message,
          r.stop_reason,
          r.steps,
          r.wall_time,
          samples,
          per_joint};
      },
      "q0"_a, "v0"_a, "steps"_a, "progress"_a.none() = nb::none(), "poll_every"_a = 200)
    .def(
      "time_step",
      [](
        Simulator & sim, const CVec & q, const CVec & v, const CVec & xc, double t0, int calls,
        int repeat) {
        auto go = [&]() {
          try
          {
            return sim.timeStep(q, v, xc, t0, calls, repeat);
          }
          catch (const Propagate & e)
          {
            std::rethrow_exception(e.error);
          }
        };
        if (sim.needsPython())
          return go();
        nb::gil_scoped_release release;
        return go();
      },
      "q"_a, "v"_a, "xc"_a, "t0"_a, "calls"_a, "repeat"_a = 1);
}
