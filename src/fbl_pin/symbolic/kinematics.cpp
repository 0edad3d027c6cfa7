// fbl_pin kernel translation unit: forward kinematics of every frame on casadi::SX.
//
// frame_position(q) -> p: the world translation of every frame.
// frame_placement(q, dq) -> (R, p): the world rotation and translation of every frame at
// q (+) dq (Pinocchio's integrate; dq in the tangent space, size nv); the
// task-space laws take their Jacobians (position, angular velocity) from these by CasADi's
// differentiation of Pinocchio's forward kinematics.
#include "kernel.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

// The one instantiation of the symbolic data (declared `extern` in kernel.hpp), here in the
// lightest unit rather than in kernel.cpp, the heaviest.
template struct pinocchio::DataTpl<fbl_kernel::SX, 0, fbl_kernel::JointCollectionArmTpl>;

namespace fbl_kernel
{
  ::casadi::Function make_frame_position_function(const ModelSX & model, const Inputs & in)
  {
    DataSX data(model);
    ::pinocchio::forwardKinematics(model, data, in.q_e);
    ::pinocchio::updateFramePlacements(model, data);
    MatrixSX p(3, model.nframes);
    for (int f = 0; f < model.nframes; ++f)
      p.col(f) = data.oMf[static_cast<std::size_t>(f)].translation();
    return ::casadi::Function("frame_position", {in.q}, {to_casadi(p)}, {"q"}, {"p"});
  }

  ::casadi::Function make_frame_placement_function(const ModelSX & model, const Inputs & in)
  {
    // dq is a displacement in the tangent space (size nv): the placements are those at
    // q (+) dq, Pinocchio's integrate, so that derivatives by dq at dq = 0 are Jacobians
    // by the joint velocities even where a configuration is not a vector (a continuous
    // joint's (cos, sin)).
    const SX dq = SX::sym("dq", model.nv);
    VectorSX dq_e(model.nv);
    for (int i = 0; i < model.nv; ++i)
      dq_e[i] = dq(i);
    VectorSX q_moved(model.nq);
    ::pinocchio::integrate(model, in.q_e, dq_e, q_moved);
    DataSX data(model);
    ::pinocchio::forwardKinematics(model, data, q_moved);
    ::pinocchio::updateFramePlacements(model, data);
    MatrixSX rotations(3, 3 * model.nframes);
    MatrixSX p(3, model.nframes);
    for (int f = 0; f < model.nframes; ++f)
    {
      const auto & placement = data.oMf[static_cast<std::size_t>(f)];
      rotations.block(0, 3 * f, 3, 3) = placement.rotation();
      p.col(f) = placement.translation();
    }
    return ::casadi::Function(
      "frame_placement", {in.q, dq}, {to_casadi(rotations), to_casadi(p)}, {"q", "dq"},
      {"R", "p"});
  }
} // namespace fbl_kernel
