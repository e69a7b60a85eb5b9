// Pinocchio's algorithms for the engine's compiled path (rled_redundant.accel).
//
// The compiled loop calls, per RK4 stage, the terms the laws read from the controller's known
// model (rled_redundant.model.known_terms: crba, generalized gravity, Coriolis matrix, the
// tip's placement, frame Jacobian and its time variation) and the plant's articulated-body
// algorithm (model.forward_dynamics). These plain C functions run the same Pinocchio
// algorithms on a copy of the Python model, so the compiled path needs no Python per stage.
//
// Matrices are written row-major (NumPy's C order). Built on first use by
// rled_redundant.accel.native (the C++ compiler, the headers of the installed pin wheel, and
// the compile definitions Pinocchio's own CMake targets export).

#include <boost/python.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>

#include <vector>

namespace {

struct Robot {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameIndex tip;
  bool gravity;
  // the terms of the last rled_known_terms_view call: M, C (n x n), G (n), J6, J6_dot (6 x n),
  // p (3), R (3 x 3), Jw (6 x n), row-major, one after the other
  std::vector<double> terms;
  Robot(const pinocchio::Model& m, long tip_frame, long with_gravity)
      : model(m), data(m), tip(static_cast<pinocchio::FrameIndex>(tip_frame)), gravity(with_gravity != 0),
        terms(2 * m.nv * m.nv + 19 * m.nv + 12) {}
};

using Vector = Eigen::Map<const Eigen::VectorXd>;
// the argument type of Pinocchio's explicit instantiations (libpinocchio_default): with it the
// calls below link to them instead of instantiating the algorithms here (2 minutes of compiling)
using Ref = Eigen::Ref<const Eigen::VectorXd>;

template <class Matrix>
void write_row_major(const Matrix& A, double* out) {
  for (Eigen::Index i = 0; i < A.rows(); ++i)
    for (Eigen::Index j = 0; j < A.cols(); ++j) out[i * A.cols() + j] = A(i, j);
}

}  // namespace

extern "C" {

// The version of this interface; rled_redundant.accel refuses a library of another.
long rled_interface_version() { return 3; }

// A robot for the functions below: a copy of the pinocchio.Model a Python object wraps, its
// own Data, the tip frame, and whether gravity does work (else G is zeros). Null if the object
// is not a pinocchio.Model of the Pinocchio this was built against.
void* rled_robot_new(PyObject* model, long tip, long gravity) {
  boost::python::extract<const pinocchio::Model&> extracted(model);
  if (!extracted.check()) return nullptr;
  return new Robot(extracted(), tip, gravity);
}

void rled_robot_delete(void* robot) { delete static_cast<Robot*>(robot); }

// model.known_terms: M (crba, whole), G, C (computeCoriolisMatrix, which leaves data.J and
// data.dJ), the tip's placement, its LOCAL_WORLD_ALIGNED frame Jacobian and time variation
// (6 x n each), its position p (3), rotation R (3 x 3) and the world joint Jacobians Jw (6 x n).
void rled_known_terms(void* handle, const double* q, const double* v, double* M, double* C, double* G,
                      double* J6, double* J6_dot, double* p, double* R, double* Jw) {
  Robot& robot = *static_cast<Robot*>(handle);
  const pinocchio::Model& model = robot.model;
  pinocchio::Data& data = robot.data;
  const long n = model.nv;
  const Vector qm(q, model.nq), vm(v, model.nv);
  const Ref qv(qm), vv(vm);
  pinocchio::crba(model, data, qv);
  data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
  write_row_major(data.M, M);
  if (robot.gravity) {
    pinocchio::computeGeneralizedGravity(model, data, qv);
    for (long i = 0; i < n; ++i) G[i] = data.g[i];
  } else {
    for (long i = 0; i < n; ++i) G[i] = 0.0;
  }
  pinocchio::computeCoriolisMatrix(model, data, qv, vv);
  write_row_major(data.C, C);
  pinocchio::updateFramePlacement(model, data, robot.tip);
  Eigen::Matrix<double, 6, Eigen::Dynamic> J = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, n);
  Eigen::Matrix<double, 6, Eigen::Dynamic> dJ = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, n);
  pinocchio::getFrameJacobian(model, data, robot.tip, pinocchio::LOCAL_WORLD_ALIGNED, J);
  pinocchio::getFrameJacobianTimeVariation(model, data, robot.tip, pinocchio::LOCAL_WORLD_ALIGNED, dJ);
  write_row_major(J, J6);
  write_row_major(dJ, J6_dot);
  const pinocchio::SE3& tip = data.oMf[robot.tip];
  for (int i = 0; i < 3; ++i) p[i] = tip.translation()[i];
  write_row_major(tip.rotation(), R);
  write_row_major(data.J, Jw);
}

// The same terms into the robot's own buffer (laid out as Robot::terms says); its address. The
// compiled known_terms returns views of it: no allocation per call, valid until the next call.
double* rled_known_terms_view(void* handle, const double* q, const double* v) {
  Robot& robot = *static_cast<Robot*>(handle);
  const long n = robot.model.nv;
  double* M = robot.terms.data();
  double* C = M + n * n;
  double* G = C + n * n;
  double* J6 = G + n;
  double* J6_dot = J6 + 6 * n;
  double* p = J6_dot + 6 * n;
  double* R = p + 3;
  double* Jw = R + 9;
  rled_known_terms(handle, q, v, M, C, G, J6, J6_dot, p, R, Jw);
  return M;
}

// model.forward_dynamics: qdd = ABA(q, v, tau).
void rled_forward_dynamics(void* handle, const double* q, const double* v, const double* tau, double* qdd) {
  Robot& robot = *static_cast<Robot*>(handle);
  const pinocchio::Model& model = robot.model;
  const Vector qm(q, model.nq), vm(v, model.nv), tm(tau, model.nv);
  pinocchio::aba(model, robot.data, Ref(qm), Ref(vm), Ref(tm));
  for (long i = 0; i < model.nv; ++i) qdd[i] = robot.data.ddq[i];
}

// Over K samples (arrays row-major, one sample a row): M(q_k) into M (K x n x n), and with X
// not null X_k = M(q_k) a_k + C(q_k, v_k) w_k + G(q_k) (K x n) — crba, computeCoriolisMatrix and
// generalized gravity as rled_known_terms — for the signals derived after a run from its logged
// samples (rled_redundant.accel.samples): one call for the whole run, no Python per sample.
void rled_terms_over(void* handle, long K, const double* q, const double* v, const double* a, const double* w,
                     double* X, double* M) {
  Robot& robot = *static_cast<Robot*>(handle);
  const pinocchio::Model& model = robot.model;
  pinocchio::Data& data = robot.data;
  const long n = model.nv, nq = model.nq;
  for (long k = 0; k < K; ++k) {
    const Vector qm(q + k * nq, nq);
    const Ref qv(qm);
    pinocchio::crba(model, data, qv);
    data.M.triangularView<Eigen::StrictlyLower>() = data.M.transpose().triangularView<Eigen::StrictlyLower>();
    if (M != nullptr) write_row_major(data.M, M + k * n * n);
    if (X == nullptr) continue;
    const Vector vm(v + k * n, n), am(a + k * n, n), wm(w + k * n, n);
    Eigen::VectorXd x = data.M * am;
    if (robot.gravity) x += pinocchio::computeGeneralizedGravity(model, data, qv);
    x += pinocchio::computeCoriolisMatrix(model, data, qv, Ref(vm)) * wm;
    for (long i = 0; i < n; ++i) X[k * n + i] = x[i];
  }
}

}  // extern "C"
