// fbl_pin symbolic-dynamics kernel: entry point (see kernel.hpp for the design).
//
// Usage:
//   fbl_pin_kernel MODEL_BIN OUTPUT      write the Functions for one model
//   fbl_pin_kernel --version             print the pinocchio and casadi it was built with
//
// MODEL_BIN is a file written by Python's `pinocchio.Model.saveToBinary`. OUTPUT receives,
// through casadi::FileSerializer, one std::vector<casadi::Function>, in this order:
//   rnea(q, v, a, params) -> tau       nle(q, v, params) -> h     gravity(q, params) -> g
//   crba(q, params) -> M               aba(q, v, tau, params) -> a
//   minv(q, params) -> Minv            frame_position(q) -> p  (3 x nframes)
//   frame_placement(q, dq) -> (R, p)   at q (+) dq (3 x 3 nframes, 3 x nframes)
//
// `params` holds the 10 dynamic parameters of every body (joints 1 .. njoints-1), in
// Pinocchio's `Inertia::toDynamicParameters` order:
//   [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]
// with c the centre of mass and I the rotational inertia about the joint frame's origin,
// both in the joint frame. Everything else in the model (kinematic tree, placements,
// joint types, armature, gravity) is fixed numerically in the Functions.
//
// q has the model's nq entries (Pinocchio's configuration: a continuous joint is its
// (cos, sin)), v, a and tau its nv. Which models are in scope (fixed base, no mimic
// joints) is checked in Python before the kernel runs; the kernel itself refuses any
// joint outside `JointCollectionArmTpl` (kernel.hpp), naming it.
//
// Exit status: 0 on success, 2 if the arguments are wrong, 1 on any other error; the
// reason goes to stderr.
#include "kernel.hpp"

#include <pinocchio/serialization.hpp>

#include <casadi/config.h>

#include <exception>
#include <iostream>
#include <stdexcept>
#include <string>

namespace
{
  using fbl_kernel::SX;

  /// Pinocchio's Inertia::FromDynamicParameters, except that a zero mass gives a zero
  /// lever instead of 0/0: a massless body must not turn the Functions into NaN.
  fbl_kernel::ModelSX::Inertia inertia_from_parameters(const SX & params, casadi_int offset)
  {
    using Inertia = fbl_kernel::ModelSX::Inertia;
    using Symmetric3 = Inertia::Symmetric3;
    const SX mass = params(offset);
    const SX safe_mass = if_else(mass == 0, SX(1), mass);
    Inertia::Vector3 lever;
    for (int i = 0; i < 3; ++i)
      lever[i] = params(offset + 1 + i) / safe_mass;
    Eigen::Matrix<SX, 6, 1> rotational; // about the joint origin, (xx, xy, yy, xz, yz, zz)
    for (int i = 0; i < 6; ++i)
      rotational[i] = params(offset + 4 + i);
    return Inertia(
      mass, lever, Symmetric3(rotational) + Symmetric3::AlphaSkewSquare(mass, lever));
  }

  fbl_kernel::Inputs make_inputs(const fbl_kernel::ModelSX & model)
  {
    fbl_kernel::Inputs in;
    in.q = SX::sym("q", model.nq);
    in.v = SX::sym("v", model.nv);
    in.a = SX::sym("a", model.nv);
    in.tau = SX::sym("tau", model.nv);
    in.params = SX::sym("params", 10 * (model.njoints - 1));
    in.q_e.resize(model.nq);
    for (int i = 0; i < model.nq; ++i)
      in.q_e[i] = in.q(i);
    in.v_e.resize(model.nv);
    in.a_e.resize(model.nv);
    in.tau_e.resize(model.nv);
    for (int i = 0; i < model.nv; ++i)
    {
      in.v_e[i] = in.v(i);
      in.a_e[i] = in.a(i);
      in.tau_e[i] = in.tau(i);
    }
    return in;
  }

  /// The model on the arm joint collection; a joint of any other type is refused.
  fbl_kernel::ModelArm to_arm_collection(const pinocchio::Model & model)
  {
    for (std::size_t j = 1; j < model.joints.size(); ++j)
    {
      fbl_kernel::ModelArm::JointModel converted;
      try
      {
        converted = model.joints[j];
      }
      catch (const std::invalid_argument &)
      {
        throw std::invalid_argument(
          "joint '" + model.names[j] + "' of model '" + model.name + "' is a "
          + model.joints[j].shortname()
          + "; the kernel supports revolute, continuous and prismatic joints only "
            "(a fixed-base arm)");
      }
    }
    fbl_kernel::ModelArm arm;
    arm = model;
    return arm;
  }

  int run(const std::string & model_path, const std::string & output_path)
  {
    pinocchio::Model model_double;
    model_double.loadFromBinary(model_path);
    fbl_kernel::ModelSX model = to_arm_collection(model_double).cast<SX>();
    const fbl_kernel::Inputs in = make_inputs(model);
    for (int j = 1; j < model.njoints; ++j)
      model.inertias[static_cast<std::size_t>(j)] = inertia_from_parameters(in.params, 10 * (j - 1));

    std::vector<casadi::Function> functions = fbl_kernel::make_rnea_functions(model, in);
    functions.push_back(fbl_kernel::make_crba_function(model, in));
    functions.push_back(fbl_kernel::make_aba_function(model, in));
    functions.push_back(fbl_kernel::make_minv_function(model, in));
    functions.push_back(fbl_kernel::make_frame_position_function(model, in));
    functions.push_back(fbl_kernel::make_frame_placement_function(model, in));

    casadi::FileSerializer serializer(output_path);
    serializer.pack(functions);
    return 0;
  }
} // namespace

int main(int argc, char ** argv)
{
  if (argc == 2 && std::string(argv[1]) == "--version")
  {
    std::cout << "pinocchio " << PINOCCHIO_VERSION << " casadi " << CASADI_VERSION_STRING
              << "\n";
    return 0;
  }
  if (argc != 3)
  {
    std::cerr << "usage: " << argv[0] << " MODEL_BIN OUTPUT | --version\n";
    return 2;
  }
  try
  {
    return run(argv[1], argv[2]);
  }
  catch (const std::exception & error)
  {
    std::cerr << "fbl_pin kernel failed: " << error.what() << "\n";
    return 1;
  }
}
