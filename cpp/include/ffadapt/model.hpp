//
// ffadapt compiled core: the inverted chain as a Pinocchio model.
//

#ifndef FFADAPT_MODEL_HPP
#define FFADAPT_MODEL_HPP

#include "ffadapt/fwd.hpp"

#include <pinocchio/multibody.hpp>

namespace ffadapt
{
  /// \brief The inverted chain (free-flyer root at the end-effector body) parsed from the
  ///        re-rooted URDF XML that the Python side writes (one re-rooting implementation:
  ///        ffadapt/robot/reroot.py; ffadapt/robot/model.py builds Python's models from the
  ///        same XML), in orbit (zero gravity), with the given body inertias.
  ///
  /// The inertias are given, not re-derived from the XML, so that one XML serves the
  /// known-link model of the regressor and the true plant alike, bit for bit as Python's
  /// Pinocchio models hold them.
  ///
  /// \param[in] xml URDF XML of the inverted chain
  /// (ffadapt.robot.urdf.to_xml(robot.inverted_urdf)).
  /// \param[in] inertias (njoints, 10): per joint, mass, lever (3), rotational inertia about the
  ///            centre of mass (xx, xy, yy, xz, yz, zz); row 0 (the universe) is not used.
  ///
  /// \return the model; throws std::invalid_argument if the XML cannot be parsed, is not an
  ///         inverted chain (nq != nv + 1) or the inertias have the wrong shape.
  pinocchio::Model
  buildInvertedModel(const std::string & xml, const Eigen::Ref<const RowMatrixXd> & inertias);

  /// \brief A free-flyer model of URDF XML for its kinematics (the base-rooted chain of
  ///        FreeFloatingRobot.base_model, built from the same XML, robot.urdf_xml()); zero
  ///        gravity, the inertias as the XML gives them.
  ///
  /// \return the model; throws std::invalid_argument if the XML cannot be parsed.
  pinocchio::Model buildKinematicModel(const std::string & xml);

} // namespace ffadapt

#endif // FFADAPT_MODEL_HPP
