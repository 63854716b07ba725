
    for (; k + ROCP_LANES <= k1 && !flag; k += ROCP_LANES) {{
      int rc = {vec}(job->in, job->in_stride, job->in_step, job->out, job->out_stride,
                     job->out_step, k);
      if (rc == ROCP_REDO) {{ /* a lane beyond the fast sin/cos: these samples on scalar code */
        long long j;
        for (j = k; j < k + ROCP_LANES && !flag; ++j) flag = {prefix}_one_{name}(job, &ws, j);
      }} else if (rc) {{
        flag = 1;
      }}
    }}
