// fbl_pin symbolic-dynamics kernel: declarations shared by its translation units.
//
// The kernel is a small executable, compiled once per (sources, pin, casadi, compiler)
// and never per robot. It reads a Pinocchio model written by Python's
// `model.saveToBinary(path)`, converts it to the arm joint collection below, casts it to
// `ModelTpl<casadi::SX>`, replaces every body's inertia by symbolic dynamic parameters and
// runs Pinocchio's own algorithms on SX. The resulting casadi Functions are written to one
// file with casadi's FileSerializer.
//
// Each algorithm lives in its own translation unit (rnea.cpp, crba.cpp, aba.cpp,
// minv.cpp, kinematics.cpp, which also holds the one instantiation of the symbolic data;
// kernel.cpp holds main and the model loading) so that the expensive template
// instantiations compile in parallel and no single compiler process needs more than a
// few GB of RAM.
//
// Compile time is Pinocchio's templates instantiated on SX, and every algorithm's joint
// visitors are instantiated once per joint type of the model's joint collection. The
// default collection holds 25 types (free-flyer, planar, spherical, ellipsoid, helical,
// universal, translation, composite and mimic joints, ...), of which a fixed-base arm's
// URDF gives only the 12 of `JointCollectionArmTpl`; the symbolic model uses that one.
//
// `pinocchio/autodiff/casadi.hpp` must come before any other Pinocchio header.
#pragma once

// Pinocchio asks a model's joint variant whether it holds a mimic joint
// (`boost::get<JointModelMimicTpl<...>>(&joint)`); the arm collection has none, which
// boost's default strict get refuses to compile. The relaxed get answers "no" (a null
// pointer), and for the types a variant does hold both gets are the same code.
#ifndef BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
  #define BOOST_VARIANT_USE_RELAXED_GET_BY_DEFAULT
#endif

#include <pinocchio/autodiff/casadi.hpp>
#include <pinocchio/multibody.hpp>

#include <vector>

namespace fbl_kernel
{
  /// The joints a fixed-base arm's URDF gives (Pinocchio's URDF parser: revolute,
  /// continuous and prismatic joints, each about a coordinate axis or an unaligned one).
  /// Every other type is refused when the model is converted (kernel.cpp).
  template<typename _Scalar, int _Options>
  struct JointCollectionArmTpl
  {
    typedef _Scalar Scalar;
    static constexpr int Options = _Options;

    typedef ::pinocchio::JointModelRevoluteTpl<Scalar, Options, 0> JointModelRX;
    typedef ::pinocchio::JointModelRevoluteTpl<Scalar, Options, 1> JointModelRY;
    typedef ::pinocchio::JointModelRevoluteTpl<Scalar, Options, 2> JointModelRZ;
    typedef ::pinocchio::JointModelRevoluteUnalignedTpl<Scalar, Options>
      JointModelRevoluteUnaligned;
    typedef ::pinocchio::JointModelRevoluteUnboundedTpl<Scalar, Options, 0> JointModelRUBX;
    typedef ::pinocchio::JointModelRevoluteUnboundedTpl<Scalar, Options, 1> JointModelRUBY;
    typedef ::pinocchio::JointModelRevoluteUnboundedTpl<Scalar, Options, 2> JointModelRUBZ;
    typedef ::pinocchio::JointModelRevoluteUnboundedUnalignedTpl<Scalar, Options>
      JointModelRevoluteUnboundedUnaligned;
    typedef ::pinocchio::JointModelPrismaticTpl<Scalar, Options, 0> JointModelPX;
    typedef ::pinocchio::JointModelPrismaticTpl<Scalar, Options, 1> JointModelPY;
    typedef ::pinocchio::JointModelPrismaticTpl<Scalar, Options, 2> JointModelPZ;
    typedef ::pinocchio::JointModelPrismaticUnalignedTpl<Scalar, Options>
      JointModelPrismaticUnaligned;

    typedef boost::variant<
      JointModelRX,
      JointModelRY,
      JointModelRZ,
      JointModelRevoluteUnaligned,
      JointModelRUBX,
      JointModelRUBY,
      JointModelRUBZ,
      JointModelRevoluteUnboundedUnaligned,
      JointModelPX,
      JointModelPY,
      JointModelPZ,
      JointModelPrismaticUnaligned>
      JointModelVariant;

    typedef ::pinocchio::JointDataRevoluteTpl<Scalar, Options, 0> JointDataRX;
    typedef ::pinocchio::JointDataRevoluteTpl<Scalar, Options, 1> JointDataRY;
    typedef ::pinocchio::JointDataRevoluteTpl<Scalar, Options, 2> JointDataRZ;
    typedef ::pinocchio::JointDataRevoluteUnalignedTpl<Scalar, Options>
      JointDataRevoluteUnaligned;
    typedef ::pinocchio::JointDataRevoluteUnboundedTpl<Scalar, Options, 0> JointDataRUBX;
    typedef ::pinocchio::JointDataRevoluteUnboundedTpl<Scalar, Options, 1> JointDataRUBY;
    typedef ::pinocchio::JointDataRevoluteUnboundedTpl<Scalar, Options, 2> JointDataRUBZ;
    typedef ::pinocchio::JointDataRevoluteUnboundedUnalignedTpl<Scalar, Options>
      JointDataRevoluteUnboundedUnaligned;
    typedef ::pinocchio::JointDataPrismaticTpl<Scalar, Options, 0> JointDataPX;
    typedef ::pinocchio::JointDataPrismaticTpl<Scalar, Options, 1> JointDataPY;
    typedef ::pinocchio::JointDataPrismaticTpl<Scalar, Options, 2> JointDataPZ;
    typedef ::pinocchio::JointDataPrismaticUnalignedTpl<Scalar, Options>
      JointDataPrismaticUnaligned;

    typedef boost::variant<
      JointDataRX,
      JointDataRY,
      JointDataRZ,
      JointDataRevoluteUnaligned,
      JointDataRUBX,
      JointDataRUBY,
      JointDataRUBZ,
      JointDataRevoluteUnboundedUnaligned,
      JointDataPX,
      JointDataPY,
      JointDataPZ,
      JointDataPrismaticUnaligned>
      JointDataVariant;
  };

  using SX = ::casadi::SX;
  using ModelArm = ::pinocchio::ModelTpl<double, 0, JointCollectionArmTpl>;
  using ModelSX = ::pinocchio::ModelTpl<SX, 0, JointCollectionArmTpl>;
  using DataSX = ::pinocchio::DataTpl<SX, 0, JointCollectionArmTpl>;
} // namespace fbl_kernel

// Instantiated once, in kinematics.cpp, instead of in every unit that makes a DataSX.
extern template struct ::pinocchio::DataTpl<::casadi::SX, 0, fbl_kernel::JointCollectionArmTpl>;

namespace fbl_kernel
{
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
