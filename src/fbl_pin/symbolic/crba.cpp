// fbl_pin kernel translation unit: Pinocchio's CRBA (joint-space inertia) on casadi::SX.
#include "kernel.hpp"

#include <pinocchio/algorithm/crba.hpp>

namespace fbl_kernel
{
  ::casadi::Function make_crba_function(const ModelSX & model, const Inputs & in)
  {
    DataSX data(model);
    // C++ crba fills only the upper triangle (the Python binding symmetrizes).
    MatrixSX m = ::pinocchio::crba(model, data, in.q_e);
    symmetrize_from_upper(m);
    return ::casadi::Function("crba", {in.q, in.params}, {to_casadi(m)}, {"q", "params"}, {"M"});
  }
} // namespace fbl_kernel
