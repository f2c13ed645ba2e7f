"""The acquisition region as the basin of attraction of the goal on the interpolated field.

:func:`finger_opt.analyses.acquisition.integrate` follows eq. 33 from every
start point with explicit steps of a quarter grid spacing, all trajectories
in lockstep; most of the 10⁷ steps of a 101² grid are spent crawling into the
few rest points, one numpy call per step.  Here the same map — the same
bilinear interpolation, step rule, palm sliding, rest and exit tests, in the
same floating-point operations — runs per trajectory in a small compiled C
loop, and trajectories share their outcome: each grid cell remembers the
outcome class of the trajectories that crossed it (at rest at the goal, at
rest elsewhere in a given cell, left the grid).  A trajectory entering a cell
whose 3 × 3 neighbourhood was crossed only by trajectories of one class (for
the grasp goal, at rest where the hand touches the object at every corner of
the cell, or at none; a trajectory resting in a cell of both shares nothing), with
enough step budget left, takes that class and the end point of the one that
first crossed it, and stops.  Near a boundary of the basin (cells of mixed
classes) and for trajectories that ran out of steps nothing is shared, so
every trajectory there is integrated to its end exactly as before.

The drawn trajectories (:func:`~finger_opt.analyses.acquisition.drawn`) are
integrated first; they seed the cells, and one that takes the outcome of an
earlier one goes on, in the picture, along that one's path from where it
entered the shared cell.  Where no C compiler is available (or
``FINGER_OPT_COMPILE=0``) :func:`basin_trajectories` returns None and the
caller integrates with numpy.
"""

from __future__ import annotations

import ctypes
from functools import cache

import numpy as np

_SOURCE = r"""
#include <math.h>
#include <stdlib.h>

enum { MAXSTEPS = 0, LEFT = 1, REST = 2 };
#define SHARE_R 1   /* the neighbourhood that must agree: (2 SHARE_R + 1)² cells */

static int locate(const double* a, int n, double v) {
  /* numpy: clip(searchsorted(a, v, 'right') - 1, 0, n - 2): the last a[i] <= v.  Guessed
     from the mean spacing (the grids are linspace), then corrected by comparisons, so it
     is exact for any increasing a. */
  double g = (v - a[0]) / (a[n - 1] - a[0]) * (n - 1);
  int i = g != g ? 0 : (g < 0 ? 0 : (g > n - 1 ? n - 1 : (int)g));
  while (i > 0 && a[i] > v) --i;
  while (i < n - 1 && a[i + 1] <= v) ++i;
  if (a[i] > v) i = -1;               /* v below a[0] */
  if (i > n - 2) i = n - 2;
  if (i < 0) i = 0;
  return i;
}

static double clip01(double v) { return v < 0.0 ? 0.0 : (v > 1.0 ? 1.0 : v); }

/* FieldVelocity.__call__ at one point; 0 where it is NaN (outside, or an invalid corner used) */
static int velocity(int nx, int ny, const double* xs, const double* ys, const double* V,
                    double x, double y, double* fx, double* fy) {
  int inside = (x >= xs[0]) && (x <= xs[nx - 1]) && (y >= ys[0]) && (y <= ys[ny - 1]);
  int i = locate(xs, nx, x), j = locate(ys, ny, y);
  double tx = clip01((x - xs[i]) / (xs[i + 1] - xs[i]));
  double ty = clip01((y - ys[j]) / (ys[j + 1] - ys[j]));
  double w[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
  int dj[4] = {0, 0, 1, 1}, di[4] = {0, 1, 0, 1};
  double ox = 0.0, oy = 0.0;
  int bad = !inside;
  for (int c = 0; c < 4; ++c) {
    const double* v = V + 2 * ((long)(j + dj[c]) * nx + (i + di[c]));
    if (w[c] > 1e-12) {
      int fin = isfinite(v[0]) && isfinite(v[1]);
      if (!fin) bad = 1;
      ox = ox + (isfinite(v[0]) ? w[c] * v[0] : 0.0);
      oy = oy + (isfinite(v[1]) ? w[c] * v[1] : 0.0);
    } else {
      ox = ox + 0.0;
      oy = oy + 0.0;
    }
  }
  *fx = ox; *fy = oy;
  return !bad;
}

/* par: radius, xmin, xmax, ymin, ymax, step, tau, rest_force, goal_half_width, goal_gap */
int acquire(long M, const double* S, const double* E, int nx, int ny, const double* xs,
            const double* ys, const double* V, const unsigned char* touching, const double* par,
            int max_steps, int goal_palm,
            long n_full, double* paths, int* plen, int memo, double* end, int* outcome,
            long* rep, int* steps) {
  const double radius = par[0], xmin = par[1], xmax = par[2], ymin = par[3], ymax = par[4];
  const double step = par[5], tau = par[6], rest = par[7], hw = par[8], gap = par[9];
  const int window = 40, cx = nx - 1, cy = ny - 1, margin = max_steps / 10;
  const long cells = (long)cx * cy;
  /* per cell: the outcome class of the trajectories that crossed it (-1 none yet, -3 mixed;
     0 ran out of steps, 1 left, 2 + in the palm goal: at rest, or 4 + the cell it rests in);
     the first of them; the most steps they took from there to their end (for class 0: the
     fewest steps they had left there) */
  long* cls = malloc(sizeof(long) * cells);
  long* first = malloc(sizeof(long) * cells);
  int* rem = malloc(sizeof(int) * cells);
  int* entry = malloc(sizeof(int) * cells);      /* the step the first one entered it at */
  long cap = 1024;
  long* vc = malloc(sizeof(long) * cap);         /* cells visited by this trajectory */
  int* vk = malloc(sizeof(int) * cap);           /* and the step each was entered at */
  if (!cls || !first || !rem || !entry || !vc || !vk) return 2;
  for (long c = 0; c < cells; ++c) { cls[c] = -1; first[c] = -1; rem[c] = 0; entry[c] = 0; }
  for (long t = 0; t < M; ++t) {
    double x = S[2 * t], y = S[2 * t + 1], ax = x, ay = y;
    const double ex = E[2 * t], ey = E[2 * t + 1];
    int out = MAXSTEPS, k, share = memo;
    long nv = 0, from = -1, cell = -1;
    double* P = t < n_full ? paths + 2 * (long)(max_steps + 1) * t : NULL;
    if (P) { P[0] = x; P[1] = y; }
    for (k = 0; k < max_steps; ++k) {
      double fx, fy;
      long c = (long)locate(ys, ny, y) * cx + locate(xs, nx, x);
      if (c != cell) {
        cell = c;
        if (nv == cap) { cap *= 2; vc = realloc(vc, sizeof(long) * cap); vk = realloc(vk, sizeof(int) * cap);
                         if (!vc || !vk) return 2; }
        vc[nv] = c; vk[nv] = k; ++nv;
        /* budget: a class reached within rem[c] steps needs that many left (with a margin);
           running out of steps (class 0) is shared only with less budget left than its
           trajectories had there */
        int budget = cls[c] > 0 ? k + rem[c] + margin <= max_steps
                                : max_steps - k + margin <= rem[c];
        if (share && cls[c] >= 0 && budget) {
          int i0 = (int)(c % cx), j0 = (int)(c / cx), same = 1;
          for (int dj = -SHARE_R; dj <= SHARE_R && same; ++dj)
            for (int di = -SHARE_R; di <= SHARE_R && same; ++di) {
              int i = i0 + di, j = j0 + dj;
              if (i >= 0 && i < cx && j >= 0 && j < cy && cls[(long)j * cx + i] != cls[c]) same = 0;
            }
          if (same) { from = first[c]; break; }
        }
      }
      int ok = velocity(nx, ny, xs, ys, V, x, y, &fx, &fy);
      fx = fx + ex; fy = fy + ey;
      if (y <= radius + 1e-12 && fy < 0) fy = 0.0;
      if (!ok) { out = LEFT; break; }
      double speed = sqrt(fx * fx + fy * fy);
      if (speed <= rest) { out = REST; break; }
      double h = step / speed;
      h = tau < h ? tau : h;
      x = x + fx * h; y = y + fy * h;
      y = y > radius ? y : radius;
      if (P) { P[2 * (k + 1)] = x; P[2 * (k + 1) + 1] = y; }
      if (x < xmin || x > xmax || y < ymin || y > ymax) { out = LEFT; ++k; break; }
      if ((k + 1) % window == 0) {
        double dx = x - ax, dy = y - ay;
        if (sqrt(dx * dx + dy * dy) < step) { out = REST; ++k; break; }
        ax = x; ay = y;
      }
    }
    long klass;
    if (from >= 0 && P) {
      /* a drawn path goes on along the (drawn, earlier) one whose outcome it took */
      const double* Q = paths + 2 * (long)(max_steps + 1) * from;
      int n = k + 1;
      for (int m = entry[cell] + 1; m < plen[from] && n <= max_steps; ++m, ++n) {
        P[2 * n] = Q[2 * m]; P[2 * n + 1] = Q[2 * m + 1];
      }
      plen[t] = n;
    }
    if (from >= 0) {
      out = outcome[from];
      end[2 * t] = end[2 * from]; end[2 * t + 1] = end[2 * from + 1];
      rep[t] = rep[from];
      klass = cls[vc[nv - 1]];           /* (>= 0: it was shared) */
      k = k + rem[vc[nv - 1]];
    } else {
      end[2 * t] = x; end[2 * t + 1] = y;
      rep[t] = t;
      if (out == REST) {
        long ce = (long)locate(ys, ny, y) * cx + locate(xs, nx, x);
        int in_goal = goal_palm && fabs(x) <= hw && y - radius <= gap;
        /* the palm goal: in it or not; the grasp goal: touching at all four corners of the
           cell it rests in, or at none (a cell of both shares nothing) */
        if (goal_palm) klass = 2 + in_goal;
        else {
          int i = (int)(ce % cx), j = (int)(ce / cx);
          int touch = touching[(long)j * nx + i] + touching[(long)j * nx + i + 1]
                    + touching[(long)(j + 1) * nx + i] + touching[(long)(j + 1) * nx + i + 1];
          klass = touch == 4 ? 3 : (touch == 0 ? 2 : -3);
        }
      } else {
        klass = out == LEFT ? 1 : 0;
      }
    }
    outcome[t] = out;
    steps[t] = k;
    if (P && from < 0) plen[t] = k + 1;
    for (long v = 0; v < nv; ++v) {
      long c = vc[v];
      int left = k - vk[v];
      if (klass == -3) cls[c] = -3;
      else if (cls[c] == -1) { cls[c] = klass; first[c] = t; rem[c] = left; entry[c] = vk[v]; }
      else if (cls[c] != klass) cls[c] = -3;
      else if (klass > 0 ? left > rem[c] : left < rem[c]) rem[c] = left;
    }
  }
  free(cls); free(first); free(rem); free(entry); free(vc); free(vk);
  return 0;
}
"""

_OUTCOMES = np.array(["max_steps", "left", "rest"], dtype=object)


@cache
def _library():
    from ..codegen import c_library

    path = c_library("finger_opt_basin", _SOURCE, "integrating acquisition trajectories with numpy (slower)")
    if path is None:
        return None
    lib = ctypes.CDLL(str(path))
    f = lib.acquire
    f.restype = ctypes.c_int
    P, L, I = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
    f.argtypes = [L, P, P, I, I, P, P, P, P, P, I, I, L, P, P, I, P, P, P, P]
    return f


def basin_trajectories(fv, starts, radius: float, bounds, step: float, f_ext, max_steps: int,
                       force_scale: float, keep_paths, goal: str, goal_half_width: float,
                       goal_gap: float):
    """Trajectories of eq. 33 on the interpolated field ``fv`` with shared outcomes (see the
    module docstring), or None where the compiled loop is unavailable.

    Same arguments and result as :func:`~finger_opt.analyses.acquisition.integrate`
    (``force_scale`` required), plus the goal, which decides the outcome classes.  The
    whole path is kept for ``keep_paths`` (integrated first); the others keep
    their start and end, the end being, for a trajectory that took a cell's outcome,
    that of the trajectory it took it from.
    """
    from .acquisition import Trajectories

    fn = _library()
    if fn is None:
        return None
    S = np.ascontiguousarray(starts, float)
    M = S.shape[0]
    E = np.ascontiguousarray(np.broadcast_to(np.asarray(f_ext, float), (M, 2)))
    memo = int(np.all(E == E[:1])) if M else 0
    keep = np.unique(np.asarray(keep_paths, int)) if keep_paths is not None else np.arange(M)
    order = np.r_[keep, np.setdiff1d(np.arange(M), keep)]
    S, E = np.ascontiguousarray(S[order]), np.ascontiguousarray(E[order])
    xs, ys = np.ascontiguousarray(fv.xs, float), np.ascontiguousarray(fv.ys, float)
    V = np.ascontiguousarray(fv.values, float)
    touching = np.ascontiguousarray(fv.touching, np.uint8)
    tau = step / (0.05 * force_scale)
    par = np.array([radius, *bounds, step, tau, 1e-3 * force_scale, goal_half_width, goal_gap], float)
    paths = np.zeros((keep.size, max_steps + 1, 2))
    plen = np.zeros(keep.size, np.intc)
    end = np.zeros((M, 2))
    outcome = np.zeros(M, np.intc)
    rep = np.zeros(M, np.int_)
    steps = np.zeros(M, np.intc)
    flag = fn(M, S.ctypes.data, E.ctypes.data, xs.size, ys.size, xs.ctypes.data, ys.ctypes.data,
              V.ctypes.data, touching.ctypes.data, par.ctypes.data, max_steps, int(goal == "palm"), keep.size,
              paths.ctypes.data, plen.ctypes.data, memo, end.ctypes.data, outcome.ctypes.data,
              rep.ctypes.data, steps.ctypes.data)
    if flag:
        raise MemoryError("acquisition trajectories: out of memory")
    back = np.empty(M, int)
    back[order] = np.arange(M)
    start = np.asarray(starts, float)
    out_paths = [None] * M
    for c, j in enumerate(keep):
        out_paths[j] = paths[c, :plen[c]].copy()
    for j in np.setdiff1d(np.arange(M), keep):
        out_paths[j] = np.array([start[j], end[back[j]]])
    tr = Trajectories(start, out_paths, end[back], _OUTCOMES[outcome[back]], np.zeros(M, bool))
    tr.source = order[rep[back]]          # the trajectory whose end each one has
    tr.steps = steps[back]                # steps integrated (plus those of the shared end)
    return tr
