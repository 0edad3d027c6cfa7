// fbl_pin kernel translation unit: Pinocchio's RNEA family on casadi::SX.
#include "kernel.hpp"

#include <pinocchio/algorithm/rnea.hpp>

namespace fbl_kernel
{
  std::vector<::casadi::Function> make_rnea_functions(const ModelSX & model, const Inputs & in)
  {
    DataSX data(model);
    const SX tau = to_casadi(::pinocchio::rnea(model, data, in.q_e, in.v_e, in.a_e));
    const SX h = to_casadi(::pinocchio::nonLinearEffects(model, data, in.q_e, in.v_e));
    const SX g = to_casadi(::pinocchio::computeGeneralizedGravity(model, data, in.q_e));
    return {
      ::casadi::Function(
        "rnea", {in.q, in.v, in.a, in.params}, {tau}, {"q", "v", "a", "params"}, {"tau"}),
      ::casadi::Function("nle", {in.q, in.v, in.params}, {h}, {"q", "v", "params"}, {"h"}),
      ::casadi::Function("gravity", {in.q, in.params}, {g}, {"q", "params"}, {"g"}),
    };
  }
} // namespace fbl_kernel
