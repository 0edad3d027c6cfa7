// fbl_pin symbolic-dynamics kernel: declarations shared by its translation units.
//
// The kernel is a small executable, compiled once per (sources, pin, casadi, compiler)
// and never per robot. It reads a Pinocchio model written by Python's
// `model.saveToBinary(path)`, casts it to `ModelTpl<casadi::SX>`, replaces every body's
// inertia by symbolic dynamic parameters and runs Pinocchio's own algorithms on SX. The
// resulting casadi Functions are written to one file with casadi's FileSerializer.
//
// Each algorithm lives in its own translation unit (rnea.cpp, crba.cpp, aba.cpp,
// minv.cpp, kinematics.cpp; kernel.cpp holds main and the model loading) so that the
// expensive template instantiations compile in parallel and no single compiler process
// needs more than a few GB of RAM.
//
// `pinocchio/autodiff/casadi.hpp` must come before any other Pinocchio header.
#pragma once

#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/multibody.hpp>

#include <vector>

namespace fbl_kernel
{
  using SX = ::casadi::SX;
  using ModelSX = ::pinocchio::ModelTpl<SX>;
  using DataSX = ::pinocchio::DataTpl<SX>;
  using VectorSX = Eigen::Matrix<SX, Eigen::Dynamic, 1>;
  using MatrixSX = Eigen::Matrix<SX, Eigen::Dynamic, Eigen::Dynamic>;

  /// Symbolic inputs shared by every generated Function: each as a casadi column
  /// (the Function's input) and as an Eigen vector of its elements (Pinocchio's input).
  struct Inputs
  {
    SX q, v, a, tau, params; // casadi columns: nq, nv, nv, nv, 10 * (njoints - 1)
    VectorSX q_e, v_e, a_e, tau_e;
  };

  /// rnea(q, v, a, params) -> tau, nle(q, v, params) -> h, gravity(q, params) -> g.
  std::vector<::casadi::Function> make_rnea_functions(const ModelSX & model, const Inputs & in);
  /// crba(q, params) -> M, full symmetric.
  ::casadi::Function make_crba_function(const ModelSX & model, const Inputs & in);
  /// aba(q, v, tau, params) -> a.
  ::casadi::Function make_aba_function(const ModelSX & model, const Inputs & in);
  /// minv(q, params) -> Minv, full symmetric.
  ::casadi::Function make_minv_function(const ModelSX & model, const Inputs & in);
  /// frame_position(q) -> p, 3 x nframes world translations of every frame, model order.
  ::casadi::Function make_frame_position_function(const ModelSX & model, const Inputs & in);
  /// frame_placement(q, dq) -> (R, p) at q (+) dq (integrate): R is 3 x 3 nframes (frame f's world rotation in columns
  /// 3 f .. 3 f + 2), p is 3 x nframes (world translations), model order.
  ::casadi::Function make_frame_placement_function(const ModelSX & model, const Inputs & in);

  /// Copy the upper triangle of a square matrix onto its lower triangle.
  inline void symmetrize_from_upper(MatrixSX & m)
  {
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      for (Eigen::Index i = j + 1; i < m.rows(); ++i)
        m(i, j) = m(j, i);
  }

  /// Eigen vector/matrix of SX elements -> one casadi SX matrix.
  template<typename Derived>
  SX to_casadi(const Eigen::MatrixBase<Derived> & src)
  {
    SX dst;
    ::pinocchio::casadi::copy(src, dst);
    return dst;
  }
} // namespace fbl_kernel
