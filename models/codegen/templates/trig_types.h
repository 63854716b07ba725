
#define ROCP_LANES {lanes}
typedef double rocp_v __attribute__((vector_size({nbytes})));
typedef long long rocp_vi __attribute__((vector_size({nbytes})));
#define ROCP_SPLAT(c) ((c) - ((rocp_v) {{0}})) /* keeps the sign of -0.0 */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__GLIBC__)
#define ROCP_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define ROCP_CLONES
#endif
