#if @CHECK@
#include <float.h>
#include <limits.h>

/* Scale the n x n matrix `a` by a power of two (exact, so neither the condition number nor
 * the sign of the determinant changes) when its largest entry is outside [2^-32, 2^32], so
 * that no product below (at most 4 entries and eps^2) over- or underflows unless a column
 * is 2^-395 times smaller than the largest (then cond A is reported huge, and the caller
 * decides). Returns the binary exponent e such that the original matrix is 2^e times the
 * scaled one, or INT_MIN if `a` is zero. */
static int @NAME@_normalise(casadi_real* a) {
  casadi_real largest = 0.0;
  casadi_int i;
  int exponent = 0;
  for (i = 0; i < @ND@ * @ND@; ++i)
    if (fabs(a[i]) > largest) largest = fabs(a[i]);
  if (largest == 0.0) return INT_MIN;
  if (largest < 2.3283064365386963e-10 || largest > 4294967296.0) {
    const casadi_real scale = ldexp(1.0, -(frexp(largest, &exponent), exponent));
    for (i = 0; i < @ND@ * @ND@; ++i) a[i] *= scale;
  }
  return exponent;
}

/* 2-norm condition number of the @ND@ x @ND@ column-major matrix `a` (overwritten), the
 * quantity numpy.linalg.cond computes; infinite if a singular value is zero. */
static casadi_real @NAME@_condition(casadi_real* a) {
#if @ND@ == 2
  /* Closed form: the singular values s1 >= s2 have s1 s2 = |det a| and s1^2 + s2^2 =
   * |a|_F^2, so cond + 1 / cond = |a|_F^2 / |det a| (accurate to ~eps cond, as the SVD). */
  casadi_real frobenius, det, ratio;
  if (@NAME@_normalise(a) == INT_MIN) return INFINITY;
  frobenius = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + a[3] * a[3];
  det = fabs(a[0] * a[3] - a[2] * a[1]);
  if (!(det > 0.0)) return INFINITY;
  ratio = frobenius / det;
  if (ratio > 1e150) return ratio;
  return 0.5 * (ratio + sqrt(fmax((ratio - 2.0) * (ratio + 2.0), 0.0)));
#else
  /* One-sided Jacobi (Hestenes): rotate pairs of columns until they are orthogonal; the
   * singular values are then the column norms. */
  const casadi_int n = @ND@;
  casadi_real smax = 0.0, smin = INFINITY;
  casadi_int sweep, i, j, r, rotated;
  if (@NAME@_normalise(a) == INT_MIN) return INFINITY;
  for (sweep = 0; sweep < 64; ++sweep) {
    rotated = 0;
    for (i = 0; i < n - 1; ++i) {
      for (j = i + 1; j < n; ++j) {
        casadi_real* ai = a + i * n;
        casadi_real* aj = a + j * n;
        casadi_real alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, c, s;
        for (r = 0; r < n; ++r) {
          alpha += ai[r] * ai[r];
          beta += aj[r] * aj[r];
          gamma += ai[r] * aj[r];
        }
        /* columns orthogonal to working precision: |gamma| <= eps sqrt(alpha beta) */
        if (!(gamma * gamma > DBL_EPSILON * DBL_EPSILON * alpha * beta)) continue;
        rotated = 1;
        zeta = (beta - alpha) / (2.0 * gamma);
        /* the smaller root of t^2 + 2 zeta t - 1 = 0; 1 / (2 zeta) where zeta^2 overflows */
        t = fabs(zeta) < 1e150 ? 1.0 / (fabs(zeta) + sqrt(1.0 + zeta * zeta)) : 0.5 / fabs(zeta);
        if (zeta < 0.0) t = -t;
        c = 1.0 / sqrt(1.0 + t * t);
        s = c * t;
        for (r = 0; r < n; ++r) {
          const casadi_real xi = ai[r], xj = aj[r];
          ai[r] = c * xi - s * xj;
          aj[r] = s * xi + c * xj;
        }
      }
    }
    if (!rotated) break;
  }
  for (i = 0; i < n; ++i) { /* squared singular values */
    casadi_real norm = 0.0;
    for (r = 0; r < n; ++r) norm += a[i * n + r] * a[i * n + r];
    if (norm > smax) smax = norm;
    if (norm < smin) smin = norm;
  }
  return smin > 0.0 ? sqrt(smax / smin) : INFINITY;
#endif
}

/* Sign of det a (+1, -1, or 0 if exactly singular) for the @ND@ x @ND@ column-major matrix
 * `a` (overwritten), from LU with partial pivoting as numpy.linalg.det (LAPACK getrf, then
 * det = sign * exp(log|det|)). Sets *tiny when |det a| < 2^-1000, where numpy's
 * exp(log|det|) may underflow (below 2^-1074) to a zero sign. */
static casadi_real @NAME@_det_sign(casadi_real* a, casadi_int* tiny) {
  const casadi_int n = @ND@;
  casadi_real sign = 1.0, magnitude = 1.0;
  casadi_int k, r, c, pivot;
  int exponent = @NAME@_normalise(a), e;
  *tiny = 1;
  if (exponent == INT_MIN) return 0.0;
  exponent *= (int)n;
  for (k = 0; k < n; ++k) {
    pivot = k;
    for (r = k + 1; r < n; ++r)
      if (fabs(a[k * n + r]) > fabs(a[k * n + pivot])) pivot = r;
    if (a[k * n + pivot] == 0.0) return 0.0;
    if (pivot != k) {
      for (c = 0; c < n; ++c) {
        const casadi_real swap = a[c * n + k];
        a[c * n + k] = a[c * n + pivot];
        a[c * n + pivot] = swap;
      }
      sign = -sign;
    }
    if (a[k * n + k] < 0.0) sign = -sign;
    magnitude *= fabs(a[k * n + k]);
    if (magnitude < 1e-200 || magnitude > 1e200) { /* rare: keep it representable */
      magnitude = frexp(magnitude, &e);
      exponent += e;
    }
    for (r = k + 1; r < n; ++r) {
      const casadi_real factor = a[k * n + r] / a[k * n + k];
      for (c = k + 1; c < n; ++c) a[c * n + r] -= factor * a[c * n + k];
    }
  }
  if (exponent == 0 && magnitude >= 1e-200) {
    *tiny = 0;
  } else {
    magnitude = frexp(magnitude, &e);
    *tiny = exponent + e < -1000;
  }
  return sign;
}
#endif

/* Sampled-data closed loop over `samples` periods (fbl_pin.sim.compiled_loop):
 * tau_k = law(q_k, v_k + noise_k, y_d_k, dy_d_k, ddy_d_k, kp, kv, controller_params),
 * saturated to +-limit, held while `substeps` RK4 steps of the plant integrate to t_{k+1}
 * with tau_k + disturbance_k. Row-major histories of samples + 1 rows. Optional inputs
 * (limit, disturbance, noise) may be NULL. Returns 0, or a status (1 non-finite torque,
 * 2 state out of range, 3 a function failed, 4 the decoupling matrix needs the caller's
 * check) with *last the sample where it happened.
 *
 * Singularity check (compiled in when the law outputs its decoupling matrix A): at every
 * sample, A is written to `matrix` (column-major) and the loop stops with status 4 when A
 * is not finite, its condition number `*condition` is within a relative 1e-6 of
 * `max_condition` or above (or too large for the sign of det A to be certain), or the sign
 * of det A differs from the previous sample's. The caller then decides with numpy's
 * check, and resumes at that sample with `confirmed` = 1 if it passes. `*sign` is, on
 * entry, the sign of det A at the sample before (0 if none); on return, the sign at *last
 * (status 4: still the one before).
 *
 * Stateful laws (compiled in when the law has the ports state -> state_next): `state0`
 * (@NS@ entries) is the law's state at the first sample, and row k of `state` (samples + 1
 * rows) receives the state the law used at sample k; the law's state_next of sample k is
 * row k + 1. Both are NULL (and unused) for the other laws. */
int @NAME@_run(casadi_int samples, casadi_real dt, casadi_int substeps,
    const casadi_real* x0, const casadi_real* y_d, const casadi_real* dy_d,
    const casadi_real* ddy_d, const casadi_real* kp, const casadi_real* kv,
    const casadi_real* controller_params, const casadi_real* plant_params,
    const casadi_real* limit, const casadi_real* disturbance, const casadi_real* noise,
    casadi_real bound, casadi_real* q, casadi_real* v, casadi_real* tau, casadi_real* y,
    casadi_int* last, casadi_real max_condition, casadi_int confirmed, casadi_real* sign,
    casadi_real* matrix, casadi_real* condition, const casadi_real* state0,
    casadi_real* state) {
  const casadi_real* arg[@SZ_ARG@];
  casadi_real* res[@SZ_RES@];
  casadi_int iw[@SZ_IW@];
  casadi_real w[@SZ_W@];
  casadi_real measured[@NQ@], applied[@NQ@], qa[@NQ@], va[@NQ@], qb[@NQ@], vb[@NQ@];
  const casadi_real h = dt / (casadi_real)substeps;
  casadi_int k, s, i;
#if @STATEFUL@
  casadi_real state_after[@NS@]; /* state_next of the last sample (not returned) */
#endif
#if @CHECK@
  /* Up to this condition number the sign of det A from LU is certain (its backward error,
   * n^2 2^n eps |A| at most, cannot reach the nearest singular matrix), and the condition
   * numbers of Jacobi here and of LAPACK's SVD in numpy (each within ~10 eps cond A)
   * agree to 1e-8, far inside the 1e-6 band around max_condition. */
  const casadi_real certain = 1e-8 / (@ND@ * @ND@ * (casadi_real)(1LL << @ND@) * DBL_EPSILON);
  const casadi_real below = max_condition * (1.0 - 1e-6);
  casadi_real previous = *sign;
#else
  (void)max_condition;
  (void)confirmed;
  (void)sign;
  (void)matrix;
  (void)condition;
#endif
#if @STATEFUL@
  for (i = 0; i < @NS@; ++i) state[i] = state0[i];
#else
  (void)state0;
  (void)state;
#endif
  for (i = 0; i < @NQ@; ++i) {
    q[i] = x0[i];
    v[i] = x0[@NQ@ + i];
  }
  for (k = 0;; ++k) {
    casadi_real* qk = q + k * @NQ@;
    casadi_real* vk = v + k * @NQ@;
    casadi_real* tk = tau + k * @NQ@;
    const casadi_real* src_q = qk;
    const casadi_real* src_v = vk;
    casadi_real norm = 0.0;
    if (noise) {
      for (i = 0; i < @NQ@; ++i) measured[i] = vk[i] + noise[k * @NQ@ + i];
      arg[1] = measured;
    } else {
      arg[1] = vk;
    }
    arg[0] = qk;
    arg[2] = y_d + k * @NY@;
    arg[3] = dy_d + k * @NY@;
    arg[4] = ddy_d + k * @NY@;
    arg[5] = kp;
    arg[6] = kv;
    arg[7] = controller_params;
    res[0] = tk;
#if @CHECK@
    res[1] = matrix;
#endif
#if @STATEFUL@
    arg[8] = state + k * @NS@;
    res[1] = k == samples ? state_after : state + (k + 1) * @NS@;
#endif
    if (@NAME@_law(arg, res, iw, w, 0)) {
      *last = k;
      return 3;
    }
#if @CHECK@
    if (k > 0 || !confirmed) { /* before the torque is used, as SymbolicLaw.compute */
      casadi_real a[@ND@ * @ND@], b[@ND@ * @ND@], here;
      casadi_int tiny = 0;
      casadi_int finite = 1;
      for (i = 0; i < @ND@ * @ND@; ++i) {
        a[i] = b[i] = matrix[i];
        if (!isfinite(matrix[i])) finite = 0;
      }
      *condition = finite ? @NAME@_condition(a) : INFINITY;
      here = finite ? @NAME@_det_sign(b, &tiny) : 0.0;
      if (!finite || !(*condition <= below) || !(*condition <= certain) || tiny ||
          previous * here < 0.0) {
        *sign = previous;
        *last = k;
        return 4;
      }
      previous = here;
    }
#endif
    if (limit) { /* like numpy.clip: a NaN stays NaN */
      for (i = 0; i < @NQ@; ++i) {
        if (tk[i] > limit[i]) tk[i] = limit[i];
        else if (tk[i] < -limit[i]) tk[i] = -limit[i];
      }
    }
    arg[0] = qk;
    res[0] = y + k * @NY@;
    if (@NAME@_output(arg, res, iw, w, 0)) {
      *last = k;
#if @CHECK@
      *sign = previous;
#endif
      return 3;
    }
    for (i = 0; i < @NQ@; ++i) norm += tk[i] * tk[i];
    if (!(norm < INFINITY)) {
      *last = k;
#if @CHECK@
      *sign = previous;
#endif
      return 1;
    }
    if (k == samples) break;
    for (i = 0; i < @NQ@; ++i) applied[i] = disturbance ? tk[i] + disturbance[k * @NQ@ + i] : tk[i];
    for (s = 0; s < substeps; ++s) { /* inputs and outputs never alias */
      casadi_real* dst_q = s == substeps - 1 ? q + (k + 1) * @NQ@ : (s % 2 ? qb : qa);
      casadi_real* dst_v = s == substeps - 1 ? v + (k + 1) * @NQ@ : (s % 2 ? vb : va);
      arg[0] = src_q;
      arg[1] = src_v;
      arg[2] = applied;
      arg[3] = plant_params;
      arg[4] = &h;
      res[0] = dst_q;
      res[1] = dst_v;
      if (@NAME@_plant(arg, res, iw, w, 0)) {
        *last = k;
#if @CHECK@
        *sign = previous;
#endif
        return 3;
      }
      src_q = dst_q;
      src_v = dst_v;
    }
    norm = 0.0;
    for (i = 0; i < @NQ@; ++i) norm += src_q[i] * src_q[i] + src_v[i] * src_v[i];
    if (!(norm < bound)) {
      *last = k + 1;
#if @CHECK@
      *sign = previous;
#endif
      return 2;
    }
  }
  *last = samples;
#if @CHECK@
  *sign = previous;
#endif
  return 0;
}
