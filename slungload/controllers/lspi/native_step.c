/* The LSPI tracker's whole control step as one CPython extension call
 * (slungload.controllers.lspi.compiled builds it; its docstring says what a step does).
 *
 * Compiled once per configuration after a block of #defines (SL_*) and the CasADi-generated
 * C of the tracker's two SX Functions (SL_IO: v -> cmd, x, reward; SL_KSTEP: the agents'
 * features and exact greedy action, kernel.build_step_function). Everything else a step
 * does is here, in the order of operations of the interpreted path, so both give the
 * same numbers to the bit:
 *   - the reference sample (the shipped trajectories' formulas, or the object's `sample`),
 *   - the exploration draws, straight from the NumPy Generator's bit generator
 *     (Generator.random and Generator.uniform draw next_double the same way),
 *   - the statistics update in place (LSPIAgent.accumulate),
 *   - every K_theta transitions the guarded solve's first branch (agent.guarded_solve) on
 *     SciPy's own LAPACK routines (their addresses come from scipy.linalg.cython_lapack),
 *   - the counters, which stay the LSPIAgent's own attributes.
 * It reads and writes the agent only through the public names its docstring lists: the plain
 * attributes in the instance dict, theta through its property.
 */
#include <math.h>
#include <string.h>

#define SL_STR2(x) #x
#define SL_STR(x) SL_STR2(x)
#define SL_CAT2(a, b) a##b
#define SL_CAT(a, b) SL_CAT2(a, b)

/* step() returns the command, or one of these ints for the Python side to handle. */
enum { SL_NEW_REFERENCE = 1, SL_REBIND = 2, SL_REBUILD = 3, SL_REFUSED = 4, SL_SOLVE_BACK = 5 };
/* how the reference is sampled: its `sample` method, or a shipped trajectory's formula */
enum { REF_CALL = 0, REF_LINE = 1, REF_CIRCLE = 2, REF_FIGURE8 = 3, REF_CONSTANT = 4, REF_STEP = 5 };

typedef void (*getrf_t)(int *, int *, double *, int *, int *, int *);
typedef void (*getrs_t)(char *, int *, int *, double *, int *, int *, double *, int *, int *);
typedef void (*gecon_t)(char *, int *, double *, int *, double *, double *, double *, int *, int *);
typedef double (*lange_t)(char *, int *, int *, double *, int *, double *);

/* numpy/random/bitgen.h: what a BitGenerator's "BitGenerator" capsule holds. */
typedef struct {
  void *state;
  uint64_t (*next_uint64)(void *);
  uint32_t (*next_uint32)(void *);
  double (*next_double)(void *);
  uint64_t (*next_raw)(void *);
} sl_bitgen_t;

/* solve group g holds agents solve_member[solve_offset[g] .. solve_offset[g + 1] - 1] */
static const int solve_offset[SL_GROUPS + 1] = SL_GROUP_OFFSET;
static const int solve_member[SL_B] = SL_GROUP_MEMBER;
static const double action_lo[SL_B] = SL_ACTION_LO;
static const double action_range[SL_B] = SL_ACTION_RANGE; /* np.subtract(hi, lo), as Generator.uniform */

static PyObject *s_G, *s_z, *s_theta, *s_rng, *s_options, *s_learning, *s_has_prev, *s_transitions,
    *s_since_solve, *s_solves, *s_sample, *s_pos, *s_vel, *s_acc, *s_bit_generator, *s_capsule;
static PyObject *s_fields[6];
static const int field_size[6] = {3, 3, 3, 3, 2, 2};
static const int field_offset[6] = {9, 12, 15, 18, 21, 23}; /* where each lands in v (_TrackerIO's layout) */

typedef struct {
  PyObject_HEAD
  PyObject *agent, *dict;                  /* the LSPIAgent and its instance dict */
  PyObject *G, *z, *theta, *rng, *options; /* what the pointers below were taken from */
  PyObject *reference;
  double *pG, *pz, *ptheta;
  sl_bitgen_t *bitgen;
  getrf_t getrf; getrs_t getrs; gecon_t gecon; lange_t lange;
  int ref_kind;
  double ref[10];
  double v[31], cmd[3], x[SL_B * SL_D], reward[SL_B];
  double u[SL_B], phi_prev[SL_B * SL_N], phi_taken[SL_B * SL_N], diff[SL_B * SL_N];
  double draw[SL_B], may[SL_B], explore[SL_B], u_explore[SL_B], integral[3], u_prev[3];
  double status[SL_GROUPS];
  /* a step whose solve was handed back, waiting for finish() */
  int pending, pending_learning;
} Step;

/* ---- reading Python objects ------------------------------------------------------------ */

/* Copy `size` doubles of a NumPy array (or anything NumPy converts) to out; -1 on a wrong size. */
static int read_vector(PyObject *obj, double *out, int size) {
  if (PyArray_CheckExact(obj) && PyArray_TYPE((PyArrayObject *)obj) == NPY_DOUBLE &&
      PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) && PyArray_SIZE((PyArrayObject *)obj) == size &&
      PyArray_NDIM((PyArrayObject *)obj) == 1) {
    memcpy(out, PyArray_DATA((PyArrayObject *)obj), sizeof(double) * size);
    return 0;
  }
  PyArrayObject *arr = (PyArrayObject *)PyArray_FROM_OTF(obj, NPY_DOUBLE, NPY_ARRAY_IN_ARRAY);
  if (arr == NULL) { PyErr_Clear(); return -1; }
  int ok = PyArray_NDIM(arr) == 1 && PyArray_SIZE(arr) == size;
  if (ok) memcpy(out, PyArray_DATA(arr), sizeof(double) * size);
  Py_DECREF(arr);
  return ok ? 0 : -1;
}

static int read_field(PyObject *owner, PyObject *name, double *out, int size) {
  PyObject *value = PyObject_GetAttr(owner, name);
  if (value == NULL) return -2;
  int rc = read_vector(value, out, size);
  Py_DECREF(value);
  return rc;
}

/* The reference sample into v[0:9]; the formulas and their order of operations are
 * those of slungload.trajectories (math.sin / math.cos are the C library's). */
static int sample_reference(Step *s, PyObject *t_obj, double t) {
  double *p = s->ref, *v = s->v;
  int i;
  switch (s->ref_kind) {
    case REF_LINE: { /* start (3), delta (3), w */
      double w = p[6], c = cos(w * t), sn = sin(w * t), a = 0.5 * (1.0 - c), b = 0.5 * w * sn, d = 0.5 * w * w * c;
      for (i = 0; i < 3; ++i) { v[i] = p[i] + a * p[3 + i]; v[3 + i] = b * p[3 + i]; v[6 + i] = d * p[3 + i]; }
      return 0;
    }
    case REF_CIRCLE: { /* center (3), r, w */
      double r = p[3], w = p[4], c = cos(w * t), sn = sin(w * t);
      v[0] = p[0] + r * c; v[1] = p[1] + r * sn; v[2] = p[2] + 0.0;
      v[3] = -r * w * sn; v[4] = r * w * c; v[5] = 0.0;
      v[6] = -r * w * w * c; v[7] = -r * w * w * sn; v[8] = 0.0;
      return 0;
    }
    case REF_FIGURE8: { /* center (3), a, w */
      double a = p[3], w = p[4], s1 = sin(w * t), s2 = sin(2 * w * t);
      v[0] = p[0] + a * s1; v[1] = p[1] + 0.5 * a * s2; v[2] = p[2] + 0.0;
      v[3] = a * w * cos(w * t); v[4] = a * w * cos(2 * w * t); v[5] = 0.0;
      v[6] = -a * w * w * s1; v[7] = -2.0 * a * w * w * s2; v[8] = 0.0;
      return 0;
    }
    case REF_CONSTANT: /* position (3) */
      for (i = 0; i < 3; ++i) { v[i] = p[i]; v[3 + i] = 0.0; v[6 + i] = 0.0; }
      return 0;
    case REF_STEP: /* start (3), end (3), t_step */
      for (i = 0; i < 3; ++i) { v[i] = t >= p[6] ? p[3 + i] : p[i]; v[3 + i] = 0.0; v[6 + i] = 0.0; }
      return 0;
  }
  PyObject *sample = PyObject_CallMethodOneArg(s->reference, s_sample, t_obj);
  if (sample == NULL) return -2;
  int rc = read_field(sample, s_pos, v, 3);
  if (rc == 0) rc = read_field(sample, s_vel, v + 3, 3);
  if (rc == 0) rc = read_field(sample, s_acc, v + 6, 3);
  Py_DECREF(sample);
  return rc;
}

/* ---- the agents' counters (the LSPIAgent's attributes) ------------------------------- */

static int get_long(Step *s, PyObject *name, long long *out) {
  PyObject *value = PyDict_GetItemWithError(s->dict, name);
  if (value == NULL) {
    if (!PyErr_Occurred()) PyErr_Format(PyExc_AttributeError, "the LSPI agent has no %U", name);
    return -1;
  }
  *out = PyLong_AsLongLong(value);
  return (*out == -1 && PyErr_Occurred()) ? -1 : 0;
}

static int set_long(Step *s, PyObject *name, long long value) {
  PyObject *obj = PyLong_FromLongLong(value);
  if (obj == NULL) return -1;
  int rc = PyDict_SetItem(s->dict, name, obj);
  Py_DECREF(obj);
  return rc;
}

static int get_flag(Step *s, PyObject *name) {
  PyObject *value = PyDict_GetItemWithError(s->dict, name);
  if (value == NULL) {
    if (!PyErr_Occurred()) PyErr_Format(PyExc_AttributeError, "the LSPI agent has no %U", name);
    return -1;
  }
  return PyObject_IsTrue(value);
}

/* ---- arithmetic ---------------------------------------------------------------------- */

static void io(Step *s) {
  const double *arg[SL_IO_ARGS] = {s->v};
  double *res[SL_IO_RES] = {s->cmd, s->x, s->reward};
  casadi_int iw[SL_IO_IW + 1];
  double w[SL_IO_W + 1];
  SL_IO(arg, res, iw, w, 0);
}

static void kernel(Step *s, double improved, const double *explore, const double *u_explore, double *u,
                   double *phi_taken, double *diff) {
  const double *arg[SL_KSTEP_ARGS] = {s->x, s->ptheta, &improved, explore, u_explore, s->phi_prev};
  double *res[SL_KSTEP_RES] = {u, phi_taken, diff};
  casadi_int iw[SL_KSTEP_IW + 1];
  double w[SL_KSTEP_W + 1];
  SL_KSTEP(arg, res, iw, w, 0);
}

/* G <- rho G + (1 - rho) beta I + phi diff^T, z <- rho z + phi r (LSPIAgent.accumulate's order). */
static void accumulate(Step *s) {
  int a, i, j;
  for (a = 0; a < SL_B; ++a) {
    const double *phi = s->phi_prev + a * SL_N, *diff = s->diff + a * SL_N;
    for (i = 0; i < SL_N; ++i) {
      double *row = s->pG + (a * SL_N + i) * SL_N, g;
      for (j = 0; j < SL_N; ++j) {
        g = row[j];
#if SL_FORGET
        g *= SL_RHO;
        if (i == j) g += SL_BETA_DIAG;
#endif
        row[j] = g + phi[i] * diff[j];
      }
      g = s->pz[a * SL_N + i];
#if SL_FORGET
      g *= SL_RHO;
#endif
      s->pz[a * SL_N + i] = g + phi[i] * s->reward[a];
    }
  }
}

/* Whether LAPACK's condition estimate of the LU factors in `lu` (column-major, L unit
 * lower, U upper) is sure to pass ``rcond >= SL_RCOND_MIN``, from an upper bound on
 * ||A^-1||_1 = ||U^-1 L^-1 P^T||_1 <= ||U^-1||_1 ||L^-1||_1 that costs less than dgecon:
 * U^-1 by back substitution, and for L (|l_ij| <= 1 under partial pivoting) the bound
 * ||L^-1||_1 <= ||M(L)^-1||_1, M(L) the comparison matrix (|T^-1| <= M(T)^-1 for a
 * triangular T: Higham, Accuracy and Stability of Numerical Algorithms, 2nd ed., 2002,
 * Thm. 8.12), the largest entry of M(L)^-T e. dgecon's estimate of ||A^-1||_1 is a lower
 * bound (Hager's method, ibid. Sec. 15.3), so its rcond is at least 1 / (anorm * bound);
 * the factor 4 covers the rounding of both for any matrix this accepts (relative errors
 * of order n u cond <= 1e-3 there). When the bound cannot show it, dgecon decides.
 * The bound's n^3 / 6 multiply-adds beat dgecon only for small n (measured: half its
 * time at n = 27, slower at n = 108), so larger bases go straight to dgecon. */
#define SL_BOUND_MAX_N 48
static int surely_conditioned(const double *lu, double anorm) {
  double col[SL_N], y[SL_N], inverse[SL_N], sum, norm, bound_u = 0.0, bound_l = 0.0;
  int i, j, k;
  for (k = 0; k < SL_N; ++k) inverse[k] = 1.0 / lu[k * SL_N + k]; /* one rounding more, inside the margin */
  for (j = 0; j < SL_N; ++j) { /* column j of U^-1: U col = e_j (rows 0..j), column by column */
    for (i = 0; i <= j; ++i) col[i] = i == j ? 1.0 : 0.0;
    norm = 0.0;
    for (k = j; k >= 0; --k) {
      const double *u_k = lu + k * SL_N, x = col[k] * inverse[k];
      col[k] = x;
      norm += fabs(x);
      for (i = 0; i < k; ++i) col[i] -= u_k[i] * x;
    }
    if (!(norm <= bound_u)) bound_u = norm; /* a NaN norm propagates */
  }
  for (j = SL_N - 1; j >= 0; --j) {
    sum = 1.0;
    for (i = j + 1; i < SL_N; ++i) sum += fabs(lu[j * SL_N + i]) * y[i];
    y[j] = sum;
    if (y[j] > bound_l) bound_l = y[j];
  }
  return anorm * bound_u * bound_l * (4.0 * SL_RCOND_MIN) <= 1.0;
}

/* agent.guarded_solve's first branch for every solve group: status 0 and theta replaced,
 * or status 1 (singular, ill-conditioned, not finite) and theta kept for the caller. */
static int solve(Step *s) {
  double a[SL_N * SL_N], x[SL_N], work[4 * SL_N], anorm, rcond;
  int ipiv[SL_N], iwork[SL_N], n = SL_N, one = 1, info, g, i, j, m, handed_back = 0;
  char norm = '1', trans = 'N';
  for (g = 0; g < SL_GROUPS; ++g) {
    const int first = solve_offset[g], last = solve_offset[g + 1];
    const double *g0 = s->pG + solve_member[first] * SL_N * SL_N, *z0 = s->pz + solve_member[first] * SL_N;
    /* the pooled agents' statistics summed left to right, as G[group].sum(axis=0) */
    for (i = 0; i < SL_N; ++i)
      for (j = 0; j < SL_N; ++j) a[j * SL_N + i] = g0[i * SL_N + j];
    for (i = 0; i < SL_N; ++i) x[i] = z0[i];
    for (m = first + 1; m < last; ++m) {
      const double *gm = s->pG + solve_member[m] * SL_N * SL_N, *zm = s->pz + solve_member[m] * SL_N;
      for (i = 0; i < SL_N; ++i)
        for (j = 0; j < SL_N; ++j) a[j * SL_N + i] += gm[i * SL_N + j];
      for (i = 0; i < SL_N; ++i) x[i] += zm[i];
    }
    s->status[g] = 1.0;
    info = 0;
    anorm = s->lange(&norm, &n, &n, a, &n, work);
    s->getrf(&n, &n, a, &n, ipiv, &info);
    if (info == 0) {
      int conditioned = SL_N <= SL_BOUND_MAX_N && surely_conditioned(a, anorm);
      if (!conditioned) {
        s->gecon(&norm, &n, a, &n, &anorm, &rcond, work, iwork, &info);
        conditioned = info == 0 && rcond >= SL_RCOND_MIN;
      }
      if (conditioned) {
        s->getrs(&trans, &n, &one, a, &n, ipiv, x, &n, &info);
        if (info == 0) {
          s->status[g] = 0.0;
          for (i = 0; i < SL_N; ++i) if (!isfinite(x[i])) s->status[g] = 1.0;
        }
      }
    }
    if (s->status[g] == 0.0) {
      for (m = first; m < last; ++m) memcpy(s->ptheta + solve_member[m] * SL_N, x, sizeof x);
    } else {
      handed_back = 1;
    }
  }
  return handed_back;
}

/* ---- the step -------------------------------------------------------------------------- */

static int bound_to_agent(Step *s) {
  PyObject *d = s->dict;
  if (PyDict_GetItem(d, s_G) != s->G || PyDict_GetItem(d, s_z) != s->z || PyDict_GetItem(d, s_rng) != s->rng) return 0;
  PyObject *theta = PyObject_GetAttr(s->agent, s_theta); /* a property: the array it returns is the one bound */
  if (theta == NULL) { PyErr_Clear(); return 0; }          /* bind() then raises the error */
  Py_DECREF(theta);
  return theta == s->theta;
}

static PyObject *status(int code) { return PyLong_FromLong(code); }

/* The action with the current theta, the features kept for the next transition, the command. */
static PyObject *finish_step(Step *s, int due, int learning) {
  int i;
  if (due) {
    double diff[SL_B * SL_N];
    kernel(s, 1.0, s->explore, s->u_explore, s->u, s->phi_taken, diff);
  }
  if (learning) memcpy(s->phi_prev, s->phi_taken, sizeof s->phi_prev);
  memcpy(s->u_prev, s->u, sizeof s->u_prev);
  npy_intp size = SL_PD_IN_IO ? 3 : SL_B;
  PyObject *out = PyArray_SimpleNew(1, &size, NPY_DOUBLE);
  if (out == NULL) return NULL;
  double *o = (double *)PyArray_DATA((PyArrayObject *)out);
#if SL_PD_IN_IO
  for (i = 0; i < 3; ++i) {
    double c = s->cmd[i] + s->u[i];
    c = c < SL_LIMIT ? c : SL_LIMIT; /* LSPITracker.act: minimum, then maximum */
    o[i] = c > -SL_LIMIT ? c : -SL_LIMIT;
  }
#else
  for (i = 0; i < SL_B; ++i) o[i] = s->u[i];
#endif
  return out;
}

/* v from the reference, the estimate, the last correction and the error integral:
 * 0, -1 with a Python error set, or SL_REFUSED (a wrong size or a value not finite). */
static int read_inputs(Step *s, PyObject *t_obj, PyObject *estimate) {
  double t = PyFloat_AsDouble(t_obj), *v = s->v, integral[3];
  if (t == -1.0 && PyErr_Occurred()) return -1;
  int i, rc = sample_reference(s, t_obj, t);
  for (i = 0; i < 6 && rc == 0; ++i) rc = read_field(estimate, s_fields[i], v + field_offset[i], field_size[i]);
  if (rc == -2) return -1;
  if (rc != 0) return SL_REFUSED;
  memcpy(integral, s->integral, sizeof integral);
#if SL_USE_INTEGRAL
  for (i = 0; i < 3; ++i) {
    double e = integral[i] + SL_DT * (v[i] - v[15 + i]);
    integral[i] = e < -SL_INTEGRAL_SCALE ? -SL_INTEGRAL_SCALE : (e > SL_INTEGRAL_SCALE ? SL_INTEGRAL_SCALE : e);
  }
#endif
  memcpy(v + 25, s->u_prev, sizeof s->u_prev);
  memcpy(v + 28, integral, sizeof integral);
  for (i = 0; i < 31; ++i) if (!isfinite(v[i])) return SL_REFUSED;
  memcpy(s->integral, integral, sizeof integral); /* kept only for a step that is taken */
  return 0;
}

/* The exploration level after this step's transition (LSPIAgent.epsilon's schedule) and the draws
 * of LSPIAgent.step: B uniforms, then B uniforms in U only when some agent explores. */
static double draw_exploration(Step *s, long long transitions, int learn) {
  long long decayed = transitions + learn - SL_WARMUP;
  double e = SL_EPS0 * exp(-SL_EPS_DECAY * (double)(decayed > 0 ? decayed : 0)), eps = e > SL_EPS_MIN ? e : SL_EPS_MIN;
  int i, explores = 0;
  for (i = 0; i < SL_B; ++i) s->may[i] = 1.0;
#ifdef SL_SWING_LIMIT
  for (i = 0; i < 2; ++i) s->may[i] = fabs(s->v[21 + i]) <= SL_SWING_LIMIT;
#endif
  for (i = 0; i < SL_B; ++i) {
    s->draw[i] = s->bitgen->next_double(s->bitgen->state);
    if (s->draw[i] < eps && s->may[i] != 0.0) explores = 1;
  }
  if (explores)
    for (i = 0; i < SL_B; ++i) s->u_explore[i] = action_lo[i] + action_range[i] * s->bitgen->next_double(s->bitgen->state);
  return eps;
}

static PyObject *Step_step(Step *s, PyObject *const *args, Py_ssize_t nargs) {
  if (nargs != 3) { PyErr_SetString(PyExc_TypeError, "step(t, estimate, reference)"); return NULL; }
  if (args[2] != s->reference) return status(SL_NEW_REFERENCE);
  if (PyDict_GetItem(s->dict, s_options) != s->options) return status(SL_REBUILD);
  if (!bound_to_agent(s)) return status(SL_REBIND);
  int i, rc = read_inputs(s, args[0], args[1]);
  if (rc != 0) return rc < 0 ? NULL : status(rc);
  int learning = get_flag(s, s_learning), has_prev = get_flag(s, s_has_prev);
  long long transitions, since_solve, solves;
  if (learning < 0 || has_prev < 0 || get_long(s, s_transitions, &transitions) || get_long(s, s_since_solve, &since_solve)
      || get_long(s, s_solves, &solves))
    return NULL;
  io(s);
  int learn = learning && has_prev, due = learn && since_solve + 1 >= SL_SOLVE_EVERY, handed_back = 0;
  double eps = learning ? draw_exploration(s, transitions, learn) : -1.0, improved = solves > 0 ? 1.0 : 0.0;
  for (i = 0; i < SL_B; ++i) s->explore[i] = (double)(s->draw[i] < eps) * s->may[i];
  if (due) { /* diff with the old theta now; the action after the solve (finish_step) */
    double u[SL_B], taken[SL_B * SL_N], none[SL_B] = {0.0};
    kernel(s, improved, none, none, u, taken, s->diff);
  } else {
    kernel(s, improved, s->explore, s->u_explore, s->u, s->phi_taken, s->diff);
  }
  if (learn) {
    accumulate(s);
    transitions += 1;
    since_solve += 1;
  }
  if (due) {
    since_solve = 0;
    solves += 1;
    handed_back = solve(s);
  }
  if (learn && (set_long(s, s_transitions, transitions) || set_long(s, s_since_solve, since_solve))) return NULL;
  if (due && set_long(s, s_solves, solves)) return NULL;
  if (learning && !has_prev && PyDict_SetItem(s->dict, s_has_prev, Py_True)) return NULL;
  if (handed_back) {
    s->pending = 1;
    s->pending_learning = learning;
    return status(SL_SOLVE_BACK);
  }
  return finish_step(s, due, learning);
}

static PyObject *Step_finish(Step *s, PyObject *unused) {
  if (!s->pending) { PyErr_SetString(PyExc_RuntimeError, "no step is waiting for its solve"); return NULL; }
  s->pending = 0;
  return finish_step(s, 1, s->pending_learning);
}

static int take_array(PyObject *obj, Py_ssize_t size, double **out, const char *name) {
  if (!PyArray_CheckExact(obj) || PyArray_TYPE((PyArrayObject *)obj) != NPY_DOUBLE
      || !PyArray_IS_C_CONTIGUOUS((PyArrayObject *)obj) || !PyArray_ISWRITEABLE((PyArrayObject *)obj)
      || PyArray_SIZE((PyArrayObject *)obj) != size) {
    PyErr_Format(PyExc_TypeError, "the agent's %s must be a writable C-contiguous float64 array of %zd values",
                 name, size);
    return -1;
  }
  *out = (double *)PyArray_DATA((PyArrayObject *)obj);
  return 0;
}

/* bind(): take the agent's current G, z, theta and Generator (after forget, load or reset). */
static PyObject *Step_bind(Step *s, PyObject *unused) {
  PyObject *G = PyDict_GetItem(s->dict, s_G), *z = PyDict_GetItem(s->dict, s_z), *rng = PyDict_GetItem(s->dict, s_rng);
  if (G == NULL || z == NULL || rng == NULL) {
    PyErr_SetString(PyExc_AttributeError, "the LSPI agent lacks G, z or rng");
    return NULL;
  }
  PyObject *theta = PyObject_GetAttr(s->agent, s_theta); /* a new reference, kept below */
  if (theta == NULL) return NULL;
  double *pG, *pz, *ptheta;
  if (take_array(G, SL_B * SL_N * SL_N, &pG, "G") || take_array(z, SL_B * SL_N, &pz, "z")
      || take_array(theta, SL_B * SL_N, &ptheta, "theta")) {
    Py_DECREF(theta);
    return NULL;
  }
  PyObject *bit_generator = PyObject_GetAttr(rng, s_bit_generator);
  if (bit_generator == NULL) { Py_DECREF(theta); return NULL; }
  PyObject *capsule = PyObject_GetAttr(bit_generator, s_capsule);
  Py_DECREF(bit_generator);
  if (capsule == NULL) { Py_DECREF(theta); return NULL; }
  sl_bitgen_t *bitgen = (sl_bitgen_t *)PyCapsule_GetPointer(capsule, "BitGenerator");
  Py_DECREF(capsule);
  if (bitgen == NULL) { Py_DECREF(theta); return NULL; }
  Py_INCREF(G); Py_INCREF(z); Py_INCREF(rng);
  Py_XSETREF(s->G, G); Py_XSETREF(s->z, z); Py_XSETREF(s->theta, theta); Py_XSETREF(s->rng, rng);
  s->pG = pG; s->pz = pz; s->ptheta = ptheta; s->bitgen = bitgen; /* the Generator held keeps the state alive */
  Py_RETURN_NONE;
}

/* set_reference(reference, kind, parameters): the object step() expects and how to sample it. */
static PyObject *Step_set_reference(Step *s, PyObject *args) {
  PyObject *reference, *parameters;
  int kind;
  if (!PyArg_ParseTuple(args, "OiO", &reference, &kind, &parameters)) return NULL;
  memset(s->ref, 0, sizeof s->ref);
  Py_ssize_t size = kind == REF_CALL ? 0 : PySequence_Size(parameters);
  if (size < 0 || size > (Py_ssize_t)(sizeof s->ref / sizeof s->ref[0])
      || (kind != REF_CALL && read_vector(parameters, s->ref, (int)size) != 0)) {
    PyErr_Clear();
    PyErr_SetString(PyExc_ValueError, "bad reference parameters");
    return NULL;
  }
  Py_INCREF(reference);
  Py_XSETREF(s->reference, reference);
  s->ref_kind = kind;
  Py_RETURN_NONE;
}

/* reset(): a new episode (the error integral and the last correction back to zero). */
static PyObject *Step_reset(Step *s, PyObject *unused) {
  memset(s->integral, 0, sizeof s->integral);
  memset(s->u_prev, 0, sizeof s->u_prev);
  s->pending = 0;
  Py_RETURN_NONE;
}

/* A new float64 array of the given shape holding a copy of `data`. */
static PyObject *array_of(int ndim, npy_intp *shape, const double *data) {
  PyObject *out = PyArray_SimpleNew(ndim, shape, NPY_DOUBLE);
  if (out != NULL) memcpy(PyArray_DATA((PyArrayObject *)out), data, sizeof(double) * PyArray_SIZE((PyArrayObject *)out));
  return out;
}

static PyObject *Step_correction(Step *s, PyObject *unused) {
  npy_intp size = 3;
  return array_of(1, &size, s->u_prev);
}

/* state(): (phi_prev (B, n), u_prev (3,), integral (3,)), what a step carries to the next. */
static PyObject *Step_state(Step *s, PyObject *unused) {
  npy_intp shape[2] = {SL_B, SL_N}, three = 3;
  PyObject *phi = array_of(2, shape, s->phi_prev), *u = array_of(1, &three, s->u_prev),
           *integral = array_of(1, &three, s->integral);
  if (phi == NULL || u == NULL || integral == NULL) { Py_XDECREF(phi); Py_XDECREF(u); Py_XDECREF(integral); return NULL; }
  return Py_BuildValue("(NNN)", phi, u, integral);
}

/* set_state(phi_prev, u_prev, integral): continue from another step's state(). */
static PyObject *Step_set_state(Step *s, PyObject *args) {
  PyObject *phi, *u, *integral;
  if (!PyArg_ParseTuple(args, "OOO", &phi, &u, &integral)) return NULL;
  double p[SL_B * SL_N], a[3], b[3];
  if (read_vector(phi, p, SL_B * SL_N) || read_vector(u, a, 3) || read_vector(integral, b, 3)) {
    PyErr_SetString(PyExc_ValueError, "set_state: phi_prev (B n), u_prev (3) and integral (3) flattened");
    return NULL;
  }
  memcpy(s->phi_prev, p, sizeof p); memcpy(s->u_prev, a, sizeof a); memcpy(s->integral, b, sizeof b);
  Py_RETURN_NONE;
}

static PyObject *Step_inputs(Step *s, PyObject *unused) {
  npy_intp shape[2] = {SL_B, SL_D};
  return array_of(2, shape, s->x);
}

static PyObject *Step_handed_back(Step *s, PyObject *unused) {
  PyObject *out = PyList_New(0);
  for (int g = 0; out != NULL && g < SL_GROUPS; ++g) {
    if (s->status[g] == 0.0) continue;
    PyObject *index = PyLong_FromLong(g);
    if (index == NULL || PyList_Append(out, index)) { Py_XDECREF(index); Py_CLEAR(out); break; }
    Py_DECREF(index);
  }
  return out;
}

static int Step_init(Step *s, PyObject *args, PyObject *kwds) {
  PyObject *agent;
  unsigned long long lapack[4];
  if (!PyArg_ParseTuple(args, "O(KKKK)", &agent, &lapack[0], &lapack[1], &lapack[2], &lapack[3])) return -1;
  PyObject *dict = PyObject_GenericGetDict(agent, NULL);
  if (dict == NULL) return -1;
  PyObject *options = PyDict_GetItem(dict, s_options);
  if (options == NULL) { Py_DECREF(dict); PyErr_SetString(PyExc_AttributeError, "the agent has no options"); return -1; }
  Py_INCREF(agent); Py_INCREF(options);
  Py_XSETREF(s->agent, agent); Py_XSETREF(s->dict, dict); Py_XSETREF(s->options, options);
  s->getrf = (getrf_t)(uintptr_t)lapack[0]; s->getrs = (getrs_t)(uintptr_t)lapack[1];
  s->gecon = (gecon_t)(uintptr_t)lapack[2]; s->lange = (lange_t)(uintptr_t)lapack[3];
  memset(s->phi_prev, 0, sizeof s->phi_prev);
  memset(s->draw, 0, sizeof s->draw);
  memset(s->u_explore, 0, sizeof s->u_explore);
  Py_CLEAR(s->reference);
  Step_reset(s, NULL);
  PyObject *bound = Step_bind(s, NULL);
  if (bound == NULL) return -1;
  Py_DECREF(bound);
  return 0;
}

static void Step_dealloc(Step *s) {
  Py_XDECREF(s->agent); Py_XDECREF(s->dict); Py_XDECREF(s->G); Py_XDECREF(s->z); Py_XDECREF(s->theta);
  Py_XDECREF(s->rng); Py_XDECREF(s->options); Py_XDECREF(s->reference);
  Py_TYPE(s)->tp_free((PyObject *)s);
}

static PyMethodDef Step_methods[] = {
    {"step", (PyCFunction)(void (*)(void))Step_step, METH_FASTCALL, "step(t, estimate, reference): one control step"},
    {"finish", (PyCFunction)Step_finish, METH_NOARGS, "finish(): the step after handed-back solves"},
    {"bind", (PyCFunction)Step_bind, METH_NOARGS, "bind(): take the agent's current arrays and Generator"},
    {"set_reference", (PyCFunction)Step_set_reference, METH_VARARGS, "set_reference(reference, kind, parameters)"},
    {"reset", (PyCFunction)Step_reset, METH_NOARGS, "reset(): a new episode"},
    {"correction", (PyCFunction)Step_correction, METH_NOARGS, "correction(): the last correction (3,)"},
    {"state", (PyCFunction)Step_state, METH_NOARGS, "state(): (phi_prev, u_prev, integral)"},
    {"set_state", (PyCFunction)Step_set_state, METH_VARARGS, "set_state(phi_prev, u_prev, integral)"},
    {"inputs", (PyCFunction)Step_inputs, METH_NOARGS, "inputs(): the agents' inputs (B, d) at the last step"},
    {"handed_back", (PyCFunction)Step_handed_back, METH_NOARGS, "handed_back(): solve groups to solve in Python"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject StepType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = SL_STR(SL_MODULE) ".Step",
    .tp_basicsize = sizeof(Step),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "One LSPI tracker's compiled control step.",
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Step_init,
    .tp_dealloc = (destructor)Step_dealloc,
    .tp_methods = Step_methods,
};

static struct PyModuleDef module_def = {PyModuleDef_HEAD_INIT, SL_STR(SL_MODULE), NULL, -1, NULL};

PyMODINIT_FUNC SL_CAT(PyInit_, SL_MODULE)(void) {
  import_array();
  static const char *fields[6] = {"quad_position_m", "quad_velocity_mps", "load_position_m", "load_velocity_mps",
                                  "swing_rad", "swing_rate_radps"};
  for (int i = 0; i < 6; ++i) s_fields[i] = PyUnicode_InternFromString(fields[i]);
  s_G = PyUnicode_InternFromString("G"); s_z = PyUnicode_InternFromString("z");
  s_theta = PyUnicode_InternFromString("theta"); s_rng = PyUnicode_InternFromString("rng");
  s_options = PyUnicode_InternFromString("options"); s_learning = PyUnicode_InternFromString("learning");
  s_has_prev = PyUnicode_InternFromString("has_prev"); s_transitions = PyUnicode_InternFromString("transitions");
  s_since_solve = PyUnicode_InternFromString("since_solve"); s_solves = PyUnicode_InternFromString("solves");
  s_sample = PyUnicode_InternFromString("sample"); s_pos = PyUnicode_InternFromString("pos");
  s_vel = PyUnicode_InternFromString("vel"); s_acc = PyUnicode_InternFromString("acc");
  s_bit_generator = PyUnicode_InternFromString("bit_generator"); s_capsule = PyUnicode_InternFromString("capsule");
  if (PyType_Ready(&StepType) < 0) return NULL;
  PyObject *m = PyModule_Create(&module_def);
  if (m == NULL) return NULL;
  Py_INCREF(&StepType);
  if (PyModule_AddObject(m, "Step", (PyObject *)&StepType) < 0) { Py_DECREF(&StepType); Py_DECREF(m); return NULL; }
  return m;
}
