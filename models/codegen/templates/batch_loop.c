
int {fast}(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem);{vector_decl}

typedef struct {{
  const casadi_real* arg[{sz_arg}];
  casadi_real* res[{sz_res}];
  casadi_int* iw;
  casadi_real* w;
  casadi_real* gathered;
  casadi_real* scattered;
}} {prefix}_ws_{name};

static const long long {prefix}_in_size_{name}[{n_in}] = {{{in_sizes}}};
static const long long {prefix}_out_size_{name}[{n_out}] = {{{out_sizes}}};

/* sample k on the scalar code; 0 on success */
static int {prefix}_one_{name}(rocp_job* job, {prefix}_ws_{name}* ws, long long k) {{
  const long long* in_size = {prefix}_in_size_{name};
  const long long* out_size = {prefix}_out_size_{name};
  casadi_real* g = ws->gathered;
  long long e;
  int i, flag;
  for (i = 0; i < {n_in}; ++i) {{
    const casadi_real* x = job->in[i] + k * job->in_stride[i];
    if (job->in_step[i] == 1) {{
      ws->arg[i] = x;
    }} else {{
      for (e = 0; e < in_size[i]; ++e) g[e] = x[e * job->in_step[i]];
      ws->arg[i] = g;
    }}
    g += in_size[i];
  }}
  g = ws->scattered;
  for (i = 0; i < {n_out}; ++i) {{
    ws->res[i] = job->out_step[i] == 1 ? job->out[i] + k * job->out_stride[i] : g;
    g += out_size[i];
  }}
  flag = {fast}(ws->arg, ws->res, ws->iw, ws->w, 0) ? 1 : 0;
  for (i = 0; i < {n_out}; ++i) {{
    if (job->out_step[i] != 1) {{
      casadi_real* y = job->out[i] + k * job->out_stride[i];
      for (e = 0; e < out_size[i]; ++e) y[e * job->out_step[i]] = ws->res[i][e];
    }}
  }}
  return flag;
}}

static void* {prefix}_work_{name}(void* p) {{
  rocp_job* job = (rocp_job*) p;
  {prefix}_ws_{name} ws;
  long long k, k0, k1;
  int i, flag = 0;
  ws.iw = (casadi_int*) malloc(sizeof(casadi_int) * {sz_iw});
  ws.w = (casadi_real*) malloc(sizeof(casadi_real) * {sz_w});
  ws.gathered = (casadi_real*) malloc(sizeof(casadi_real) * {n_in_total});
  ws.scattered = (casadi_real*) malloc(sizeof(casadi_real) * {n_out_total});
  if (!ws.iw || !ws.w || !ws.gathered || !ws.scattered) flag = 2;
  for (i = 0; i < {sz_arg}; ++i) ws.arg[i] = 0;
  for (i = 0; i < {sz_res}; ++i) ws.res[i] = 0;
  while (rocp_claim(job, &k0, &k1)) {{
    k = k0;{vector_block}
    for (; k < k1 && !flag; ++k) flag = {prefix}_one_{name}(job, &ws, k);
    rocp_done(job, flag ? flag : rocp_scan(job, {prefix}_out_size_{name}, {n_out}, k0, k1));
  }}
  free(ws.iw);
  free(ws.w);
  free(ws.gathered);
  free(ws.scattered);
  return 0;
}}

static void* {prefix}_thread_{name}(void* p) {{
  {prefix}_work_{name}(p);
  rocp_release((rocp_job*) p);
  return 0;
}}

CASADI_SYMBOL_EXPORT int {prefix}_batch_{name}(const casadi_real* const* in,
    const long long* in_stride, const long long* in_step, casadi_real* const* out,
    const long long* out_stride, const long long* out_step, long long N, int n_threads) {{
  return rocp_parallel({prefix}_work_{name}, {prefix}_thread_{name}, in, in_stride, in_step,
                       out, out_stride, out_step, N, n_threads);
}}
