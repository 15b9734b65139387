//
// ffadapt compiled core: the inverted chain from URDF XML (the only TU with the URDF parser).
//

#include "ffadapt/model.hpp"

#include <pinocchio/parsers/urdf.hpp>

namespace ffadapt
{
  pinocchio::Model buildKinematicModel(const std::string & xml)
  {
    pinocchio::Model model;
    try
    {
      pinocchio::urdf::buildModelFromXML(xml, pinocchio::JointModelFreeFlyer(), model);
    }
    catch (const std::exception & e)
    {
      std::string what = e.what();
      what = what.substr(0, what.find('\n'));
      throw std::invalid_argument("Pinocchio could not build the model: " + what);
    }
    model.gravity.setZero(); // in orbit
    return model;
  }

  pinocchio::Model
  buildInvertedModel(const std::string & xml, const Eigen::Ref<const RowMatrixXd> & inertias)
  {
    pinocchio::Model model = buildKinematicModel(xml);
    if (model.njoints < 2 || model.nq != model.nv + 1)
      throw std::invalid_argument(
        "the model is not a chain on a free-flyer root (nq = " + std::to_string(model.nq)
        + ", nv = " + std::to_string(model.nv) + ")");
    if (inertias.rows() != model.njoints || inertias.cols() != 10)
      throw std::invalid_argument(
        "inertias: shape (" + std::to_string(inertias.rows()) + ", "
        + std::to_string(inertias.cols()) + ") but expected (" + std::to_string(model.njoints)
        + ", 10)");
    if (!inertias.allFinite())
      throw std::invalid_argument("inertias: non-finite entry");
    for (int j = 1; j < model.njoints; ++j)
    {
      const auto row = inertias.row(j);
      const pinocchio::Symmetric3 I(row(4), row(5), row(6), row(7), row(8), row(9));
      model.inertias[(size_t)j] = pinocchio::Inertia(row(0), Vector3d(row(1), row(2), row(3)), I);
    }
    return model;
  }

} // namespace ffadapt
