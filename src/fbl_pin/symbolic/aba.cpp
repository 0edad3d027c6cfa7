// fbl_pin kernel translation unit: Pinocchio's ABA (forward dynamics) on casadi::SX.
#include "kernel.hpp"

#include <pinocchio/algorithm/aba.hpp>

namespace fbl_kernel
{
  ::casadi::Function make_aba_function(const ModelSX & model, const Inputs & in)
  {
    DataSX data(model);
    const SX a = to_casadi(::pinocchio::aba(model, data, in.q_e, in.v_e, in.tau_e));
    return ::casadi::Function(
      "aba", {in.q, in.v, in.tau, in.params}, {a}, {"q", "v", "tau", "params"}, {"a"});
  }
} // namespace fbl_kernel
