// Pinocchio's algorithms of one simulation step, callable from compiled code.
//
// The simulation step needs, per RK4 stage, four of Pinocchio's algorithms (crba, the
// generalised gravity, the Coriolis matrix with the frame placement of the tip, and ABA).
// Called from Python each costs about 1.5 us of binding on top of its 0.5 us of work, and
// the laws around them are compiled code already; these plain C functions let the compiled
// simulation loop (rled_redundant.compiled_run) call the same algorithms directly.
//
// They run Pinocchio's own explicit instantiations (libpinocchio_default, the library the
// Python bindings use) on the Python objects' own Model and Data, so every result is bit for
// bit what pin.crba, pin.computeCoriolisMatrix, ... return (tests/test_native.py), and the
// views rled_redundant keeps into Data (J, dJ, ov, oMf) see what these calls leave there.
//
// Matrices are written row-major (NumPy's C order). Built on first use by
// rled_redundant.native (g++, the headers of the installed pin and cmeel-eigen wheels).

#include <boost/python.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>

namespace bp = boost::python;
using Model = pinocchio::Model;
using Data = pinocchio::Data;
using Vector = Eigen::Map<const Eigen::VectorXd>;
using Ref = Eigen::Ref<const Eigen::VectorXd>;  // the argument type of Pinocchio's instantiations

namespace {

template <class T>
void* address_of(PyObject* object) {
  bp::extract<T&> extracted(object);
  return extracted.check() ? static_cast<void*>(&extracted()) : nullptr;
}

// the mass matrix Pinocchio's crba leaves in data.M (its upper triangle), whole, row-major
void write_mass_matrix(const Data& data, long n, double* M) {
  for (long i = 0; i < n; ++i)
    for (long j = 0; j < n; ++j) M[i * n + j] = i <= j ? data.M(i, j) : data.M(j, i);
}

}  // namespace

extern "C" {

// The version of this interface; rled_redundant.native refuses a library of another.
long rled_interface_version() { return 1; }

// The C++ pinocchio::Model and pinocchio::Data of Python objects (null if they are not).
void* rled_model_address(PyObject* model) { return address_of<Model>(model); }
void* rled_data_address(PyObject* data) { return address_of<Data>(data); }

// RobotModel.dynamics_function: M (crba), G (computeGeneralizedGravity; when gravity does
// no work, `gravity` = 0, G is not touched: the caller's zeros), C (computeCoriolisMatrix,
// which also fills data.J, data.dJ and data.ov) and the placement of frame `tip`
// (updateFramePlacement), in that order.
void rled_dynamics_terms(void* model_address, void* data_address, long tip, long gravity,
                         const double* q, const double* v, double* M, double* C, double* G) {
  const Model& model = *static_cast<const Model*>(model_address);
  Data& data = *static_cast<Data*>(data_address);
  const long n = model.nv;
  const Vector qa(q, model.nq), va(v, model.nv);
  const Ref qr(qa), vr(va);
  pinocchio::crba(model, data, qr);
  write_mass_matrix(data, n, M);
  if (gravity) {
    pinocchio::computeGeneralizedGravity(model, data, qr);
    for (long i = 0; i < n; ++i) G[i] = data.g[i];
  }
  pinocchio::computeCoriolisMatrix(model, data, qr, vr);
  for (long i = 0; i < n; ++i)
    for (long j = 0; j < n; ++j) C[i * n + j] = data.C(i, j);
  pinocchio::updateFramePlacement(model, data, static_cast<pinocchio::FrameIndex>(tip));
}

// RobotModel.mass_matrix: M(q) by crba.
void rled_mass_matrix(void* model_address, void* data_address, const double* q, double* M) {
  const Model& model = *static_cast<const Model*>(model_address);
  Data& data = *static_cast<Data*>(data_address);
  const Vector qa(q, model.nq);
  pinocchio::crba(model, data, Ref(qa));
  write_mass_matrix(data, model.nv, M);
}

// RobotModel.forward_dynamics: qdd = ABA(q, v, tau); tau and qdd may be the same array.
void rled_forward_dynamics(void* model_address, void* data_address, const double* q, const double* v,
                           const double* tau, double* qdd) {
  const Model& model = *static_cast<const Model*>(model_address);
  Data& data = *static_cast<Data*>(data_address);
  const Vector qa(q, model.nq), va(v, model.nv), ta(tau, model.nv);
  pinocchio::aba(model, data, Ref(qa), Ref(va), Ref(ta));
  for (long i = 0; i < model.nv; ++i) qdd[i] = data.ddq[i];
}

}  // extern "C"
