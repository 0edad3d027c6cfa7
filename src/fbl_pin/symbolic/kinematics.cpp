// fbl_pin kernel translation unit: forward kinematics of every frame on casadi::SX.
#include "kernel.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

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
} // namespace fbl_kernel
