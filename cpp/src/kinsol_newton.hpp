// Internal: one KINSOL Newton solver with a dense linear solver and a user Jacobian, as single
// shooting configures it (multiple shooting runs its own banded Newton iteration). Owns its
// vectors, matrix, linear solver and KINSOL memory.
#pragma once
#include <kinsol/kinsol.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

namespace softarm {

struct KinsolNewton {
  N_Vector u = nullptr, scale = nullptr;  // unknowns and unit scaling (callers scale themselves)
  SUNMatrix J = nullptr;
  SUNLinearSolver LS = nullptr;
  void* kmem = nullptr;

  KinsolNewton(SUNContext ctx, int n, KINSysFn f, KINLsJacFn jac, void* user, double tol,
               int max_iterations) {
    u = N_VNew_Serial(n, ctx);
    scale = N_VNew_Serial(n, ctx);
    N_VConst(1.0, u);
    N_VConst(1.0, scale);
    J = SUNDenseMatrix(n, n, ctx);
    LS = SUNLinSol_Dense(u, J, ctx);
    kmem = KINCreate(ctx);
    KINInit(kmem, f, u);
    KINSetUserData(kmem, user);
    KINSetLinearSolver(kmem, LS, J);
    KINSetJacFn(kmem, jac);
    KINSetFuncNormTol(kmem, tol);
    KINSetScaledStepTol(kmem, 1e-15);
    KINSetNumMaxIters(kmem, max_iterations);
    KINSetMaxSetupCalls(kmem, 1);  // the Jacobian callback runs every iteration
    // The default cap is 1000 |u0|, i.e. 1 for a zero guess: too small for a first load step.
    KINSetMaxNewtonStep(kmem, 1e8);
    KINSetPrintLevel(kmem, 0);
    KINSetErrHandlerFn(kmem, [](int, const char*, const char*, char*, void*) {}, nullptr);
  }
  ~KinsolNewton() {
    KINFree(&kmem);
    SUNLinSolFree(LS);
    SUNMatDestroy(J);
    N_VDestroy(u);
    N_VDestroy(scale);
  }
  KinsolNewton(const KinsolNewton&) = delete;
  KinsolNewton& operator=(const KinsolNewton&) = delete;

  double* data() { return N_VGetArrayPointer(u); }
  // Newton with full steps, or with KINSOL's line search; returns the KINSOL flag.
  int solve(bool line_search, long* iterations) {
    const int flag = KINSol(kmem, u, line_search ? KIN_LINESEARCH : KIN_NONE, scale, scale);
    KINGetNumNonlinSolvIters(kmem, iterations);
    return flag;
  }
  static bool ok(int flag) { return flag == KIN_SUCCESS || flag == KIN_INITIAL_GUESS_OK; }
};

}  // namespace softarm
