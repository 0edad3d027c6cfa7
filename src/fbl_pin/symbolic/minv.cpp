// fbl_pin kernel translation unit: Pinocchio's computeMinverse on casadi::SX.
//
// Kept apart from aba.cpp although both come from aba.hpp: each instantiation is
// heavy, and separate translation units compile in parallel.
#include "kernel.hpp"

#include <pinocchio/algorithm/aba.hpp>

namespace fbl_kernel
{
  ::casadi::Function make_minv_function(const ModelSX & model, const Inputs & in)
  {
    DataSX data(model);
    // Like crba, computeMinverse fills only the upper triangle.
    MatrixSX minv = ::pinocchio::computeMinverse(model, data, in.q_e);
    symmetrize_from_upper(minv);
    return ::casadi::Function(
      "minv", {in.q, in.params}, {to_casadi(minv)}, {"q", "params"}, {"Minv"});
  }
} // namespace fbl_kernel
