
#define ROCP_INLINE static inline __attribute__((always_inline))
#define ROCP_RND 6755399441055744.0 /* 1.5 * 2^52: (x + RND) - RND rounds x to an integer */
#define ROCP_TRIG_MAX 1e5
#define ROCP_TRIG_TINY 7.450580596923828125e-9 /* 2^-27: sin x = x, cos x = 1 */
#define ROCP_SINCOS_BODY                                                                   \
  n = (x * 6.36619772367581382433e-01 + ROCP_RND) - ROCP_RND;                              \
  r = ((x - n * 1.57079632673412561417e+00) - n * 6.07710050630396597660e-11)              \
      - n * 2.02226624879595063154e-21;                                                    \
  z = r * r;                                                                               \
  v = z * r;                                                                               \
  s = r + v * (-1.66666666666666324348e-01 + z * (8.33333333332248946124e-03 + z *        \
      (-1.98412698298579493134e-04 + z * (2.75573137070700676789e-06 + z *                 \
      (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))));                  \
  g = z * (4.16666666666666019037e-02 + z * (-1.38888888888741095749e-03 + z *            \
      (2.48015872894767294178e-05 + z * (-2.75573143513906633035e-07 + z *                 \
      (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11)))));                  \
  h = 0.5 * z;                                                                             \
  w = 1.0 - h;                                                                             \
  c = w + (((1.0 - w) - h) + z * g);                                                       \
  hn = n * 0.5;                                                                            \
  odd = hn != (hn + ROCP_RND) - ROCP_RND;                             /* n odd */          \
  f = ((hn - 0.25) + ROCP_RND) - ROCP_RND;                            /* floor(n/2) */     \
  f = f * 0.5;                                                                             \
  negs = f != (f + ROCP_RND) - ROCP_RND;                              /* n mod 4 >= 2 */   \
  f = ((((n + 1.0) * 0.5) - 0.25) + ROCP_RND) - ROCP_RND;             /* floor((n+1)/2) */ \
  f = f * 0.5;                                                                             \
  negc = f != (f + ROCP_RND) - ROCP_RND;                              /* n mod 4 in 1,2 */

/* sin and cos: Cody-Waite reduction modulo pi/2 and the fdlibm kernels (within 2 ulp of
   libm for |x| <= 1e5; libm itself beyond, and for NaN and inf). The scalar and vector
   versions perform the same IEEE operations in the same order: the same bits. */
ROCP_INLINE void rocp_ssincos(double x, double* ps, double* pc) {
  double n, r, z, v, s, c, g, h, w, hn, f, a, b;
  int odd, negs, negc;
  ROCP_SINCOS_BODY
  a = odd ? c : s;
  b = odd ? s : c;
  a = negs ? -a : a;
  b = negc ? -b : b;
  a = fabs(x) < ROCP_TRIG_TINY ? x : a;
  b = fabs(x) < ROCP_TRIG_TINY ? 1.0 : b;
  if (!(fabs(x) <= ROCP_TRIG_MAX)) {
    a = sin(x);
    b = cos(x);
  }
  *ps = a;
  *pc = b;
}
ROCP_INLINE double rocp_ssin(double x) { double s, c; rocp_ssincos(x, &s, &c); return s; }
ROCP_INLINE double rocp_scos(double x) { double s, c; rocp_ssincos(x, &s, &c); return c; }

ROCP_INLINE rocp_v rocp_vsel(rocp_vi m, rocp_v a, rocp_v b) {
  return (rocp_v) ((m & (rocp_vi) a) | (~m & (rocp_vi) b));
}
/* Lanes beyond ROCP_TRIG_MAX (or NaN, inf) are flagged in *big, with no branch: the vector
   body then returns ROCP_REDO, and the batch loop evaluates those samples again with the
   scalar code (which takes libm there). */
ROCP_INLINE void rocp_vsincos(rocp_v x, rocp_v* ps, rocp_v* pc, rocp_vi* big) {
  const rocp_vi sign = ((rocp_vi) {0}) + (-0x7fffffffffffffffLL - 1);
  rocp_v n, r, z, v, s, c, g, h, w, hn, f, a, b, ax;
  rocp_vi odd, negs, negc, tiny;
  ROCP_SINCOS_BODY
  a = rocp_vsel(odd, c, s);
  b = rocp_vsel(odd, s, c);
  a = (rocp_v) ((rocp_vi) a ^ (negs & sign));
  b = (rocp_v) ((rocp_vi) b ^ (negc & sign));
  ax = (rocp_v) ((rocp_vi) x & ~sign);
  tiny = ax < ROCP_TRIG_TINY;
  *ps = rocp_vsel(tiny, x, a);
  *pc = rocp_vsel(tiny, ROCP_SPLAT(1.0), b);
  *big |= ~(ax <= ROCP_TRIG_MAX);
}
ROCP_INLINE rocp_v rocp_vsin_(rocp_v x, rocp_vi* big) {
  rocp_v s, c;
  rocp_vsincos(x, &s, &c, big);
  return s;
}
ROCP_INLINE rocp_v rocp_vcos_(rocp_v x, rocp_vi* big) {
  rocp_v s, c;
  rocp_vsincos(x, &s, &c, big);
  return c;
}
#define rocp_vsin(x) rocp_vsin_(x, &rocp_big)
#define rocp_vcos(x) rocp_vcos_(x, &rocp_big)
#define ROCP_REDO 3
