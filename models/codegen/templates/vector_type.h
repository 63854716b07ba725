
#define ROCP_LANES {lanes}
typedef double rocp_v __attribute__((vector_size({nbytes})));
