
int {vec}(const casadi_real* const* in, const long long* in_stride, const long long* in_step,
    casadi_real* const* out, const long long* out_stride, const long long* out_step, long long k);
