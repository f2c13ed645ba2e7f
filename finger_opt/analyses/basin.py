"""The acquisition region as the basin of attraction of the goal on the interpolated field.

:func:`finger_opt.analyses.acquisition.integrate` follows eq. 33 from every
start point with explicit steps of a quarter grid spacing, all trajectories
in lockstep; most of the 10⁷ steps of a 101² grid are spent crawling into the
few rest points, one numpy call per step.  Here the same map — the same
bilinear interpolation, step rule, palm sliding, rest and exit tests, in the
same floating-point operations — runs per trajectory in a small compiled C
loop, and trajectories share their outcome through the grid cells they cross.

Fates
-----
Each cell remembers the *fate* of the trajectories that crossed it: where
they end however many steps that takes (acquired; not acquired: left the
grid or at rest outside the goal — for the grasp goal at rest where the hand
touches the object at none of the cell's corners; acquired only after the
step budget; unresolved), and the range of steps they took from there.  A
trajectory that runs out of its ``max_steps`` budget (its outcome,
``max_steps``) is followed on, up to ``FOLLOW`` budgets, to learn its fate.
That is what the trajectories that crawl through a weak field do (on the
benchmark's 101² grid, 691 of them): they are not cycles nor spirals round a
rest point, but slow slides, a thirtieth of a step per step, along the palm
into rest points 20–60 mm off the centre that they reach after 5000–8000
steps.  Their fate, not acquired, then holds for every later trajectory
that enters their neighbourhood, whatever budget it has left: with more it
rests there too, with less it runs out of steps, not acquired either way.

A trajectory entering a cell whose 3 × 3 neighbourhood has a single fate
(cells beyond the workspace's edge count as left; a trajectory resting in a
cell that is touching at some corners only marks its cells mixed) takes it
and stops: not acquired at once; acquired where its budget covers the most
steps taken from there by 1 + 1/``SLOWER`` and a margin of a tenth of the
budget (a trajectory may be slower from a cell than those before it);
acquired-too-late or unresolved where its budget falls short of their
fewest steps by as much (it runs out of steps).  Otherwise it goes on, and
near the boundaries of the basin (cells of mixed fates) every trajectory is
integrated to its end exactly as before.  On the bundled hand problems (both
goals, refinement 0–2) and the benchmark's 41² and 101² grids this acquires
exactly the cells the integration does (tests); the edge rule and the
slower-trajectory allowance removed the two cells where an earlier version
differed (a start that leaves the grid beside a corner rest point 0.85 mm
from the edge, and a refined cell).  It is a rule tested against the
integration, not a proof: a trajectory whose neighbourhood agrees could in
principle take another way.

The drawn trajectories (:func:`~finger_opt.analyses.acquisition.drawn`) are
integrated first (spread over the grid, they also seed it best); one that
takes the outcome of an earlier one goes on, in the picture, along that
one's path from where it entered the shared cell.  Where no C compiler is
available (or ``FINGER_OPT_COMPILE=0``) :func:`basin_trajectories` returns
None and the caller integrates with numpy.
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

/* FieldVelocity.__call__ at one point, in cell (i, j) = (locate(xs, x), locate(ys, y)); 0 where
   it is NaN (outside, or an invalid corner used).  Vz: the values with 0 for the non-finite
   ones (numpy's nan_to_num there: a non-finite corner that is used makes the point invalid
   anyway), fin: both components finite. */
static int velocity(int nx, const double* xs, const double* ys, const double* Vz,
                    const unsigned char* fin, int inside, int i, int j, double x, double y,
                    double* fx, double* fy) {
  double tx = clip01((x - xs[i]) / (xs[i + 1] - xs[i]));
  double ty = clip01((y - ys[j]) / (ys[j + 1] - ys[j]));
  double w[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
  long n[4] = {(long)j * nx + i, (long)j * nx + i + 1, (long)(j + 1) * nx + i, (long)(j + 1) * nx + i + 1};
  double ox = 0.0, oy = 0.0;
  int bad = !inside;
  for (int c = 0; c < 4; ++c) {
    if (w[c] > 1e-12) {
      bad |= !fin[n[c]];
      ox = ox + w[c] * Vz[2 * n[c]];
      oy = oy + w[c] * Vz[2 * n[c] + 1];
    } else {
      ox = ox + 0.0;
      oy = oy + 0.0;
    }
  }
  *fx = ox; *fy = oy;
  return !bad;
}

/* Fates, the classes cells remember: where a trajectory ends however many steps it takes
   (up to FOLLOW times the budget), not where the budget stops it. */
enum { NONE = -1, MIXED = -3, UNRESOLVED = 0, NOT_ACQUIRED = 1, LATE = 2, ACQUIRED = 3 };
#define FOLLOW 2
/* a trajectory may take 1 + 1/SLOWER times as many steps from a cell as those before it */
#define SLOWER 2

/* par: radius, xmin, xmax, ymin, ymax, step, tau, rest_force, goal_half_width, goal_gap */
int acquire(long M, const double* S, const double* E, int nx, int ny, const double* xs,
            const double* ys, const double* V, const unsigned char* touching, const double* par,
            int max_steps, int goal_palm,
            long n_full, double* paths, int* plen, int memo, double* end, int* outcome,
            long* rep, int* steps) {
  const double radius = par[0], xmin = par[1], xmax = par[2], ymin = par[3], ymax = par[4];
  const double step = par[5], tau = par[6], rest = par[7], hw = par[8], gap = par[9];
  const int window = 40, cx = nx - 1, cy = ny - 1, margin = max_steps / 10;
  const int cap = FOLLOW * max_steps;
  const long cells = (long)cx * cy;
  /* per cell: the fate of the trajectories that crossed it (NONE yet, MIXED when they
     differ); the first of them and the step it entered at; the fewest and the most steps
     they took from there to their end (for UNRESOLVED: the steps they ran from there) */
  long* cls = malloc(sizeof(long) * cells);
  long* first = malloc(sizeof(long) * cells);
  int* rlo = malloc(sizeof(int) * cells);
  int* rhi = malloc(sizeof(int) * cells);
  int* entry = malloc(sizeof(int) * cells);
  double* fin = malloc(sizeof(double) * 2 * (M > 0 ? M : 1));  /* where each one's fate was met */
  long cap_v = 1024;
  long* vc = malloc(sizeof(long) * cap_v);       /* cells visited by this trajectory */
  int* vk = malloc(sizeof(int) * cap_v);         /* and the step each was entered at */
  double* Vz = malloc(sizeof(double) * 2 * nx * ny);
  unsigned char* ok_v = malloc(nx * ny);
  if (!cls || !first || !rlo || !rhi || !entry || !fin || !vc || !vk || !Vz || !ok_v) return 2;
  for (long m = 0; m < (long)nx * ny; ++m) {
    ok_v[m] = isfinite(V[2 * m]) && isfinite(V[2 * m + 1]);
    Vz[2 * m] = isfinite(V[2 * m]) ? V[2 * m] : 0.0;
    Vz[2 * m + 1] = isfinite(V[2 * m + 1]) ? V[2 * m + 1] : 0.0;
  }
  for (long c = 0; c < cells; ++c) { cls[c] = NONE; first[c] = -1; rlo[c] = rhi[c] = entry[c] = 0; }
  for (long t = 0; t < M; ++t) {
    double x = S[2 * t], y = S[2 * t + 1], ax = x, ay = y;
    const double ex = E[2 * t], ey = E[2 * t + 1];
    /* real: the outcome within the budget is known (own: this trajectory's own, at step kr) */
    int out = MAXSTEPS, k, real = 0, own = 0, kr = 0, klass = NONE, lo = 0, hi = 0;
    long nv = 0, from = -1, cell = -1;
    int i = locate(xs, nx, x), j = locate(ys, ny, y);
    double* P = t < n_full ? paths + 2 * (long)(max_steps + 1) * t : NULL;
    if (P) { P[0] = x; P[1] = y; }
    end[2 * t] = x; end[2 * t + 1] = y;
    for (k = 0; k < cap; ++k) {
      double fx, fy;
      if (k == max_steps && !real) {        /* the budget is spent: the outcome; its fate goes on */
        real = own = 1; kr = k; out = MAXSTEPS; end[2 * t] = x; end[2 * t + 1] = y;
      }
      /* the cell: as locate(), which is only called when the position left the last one */
      if (!((x >= xs[i] || i == 0) && (x < xs[i + 1] || i == nx - 2))) i = locate(xs, nx, x);
      if (!((y >= ys[j] || j == 0) && (y < ys[j + 1] || j == ny - 2))) j = locate(ys, ny, y);
      long c = (long)j * cx + i;
      if (c != cell) {
        cell = c;
        if (nv == cap_v) { cap_v *= 2; vc = realloc(vc, sizeof(long) * cap_v); vk = realloc(vk, sizeof(int) * cap_v);
                           if (!vc || !vk) return 2; }
        vc[nv] = c; vk[nv] = k; ++nv;
        long f = cls[c];
        int same = memo && f >= 0;
        for (int dj = -SHARE_R; dj <= SHARE_R && same; ++dj)
          for (int di = -SHARE_R; di <= SHARE_R && same; ++di) {
            /* beyond the workspace's edge the object has left (the palm, below, cannot be
               crossed) */
            int ii = i + di, jj = j + dj;
            if (jj < 0) continue;
            if (ii < 0 || ii >= cx || jj >= cy) { if (f != NOT_ACQUIRED) same = 0; }
            else if (cls[(long)jj * cx + ii] != f) same = 0;
          }
        if (same) {
          /* the fate of the neighbourhood; whether the budget sees it depends on the steps
             it takes, those of the trajectories that crossed it give the range (with a margin) */
          int take = 0;
          if (f == NOT_ACQUIRED || real) take = 1;   /* not acquired however many steps; or only
                                                        its fate is sought, past the budget */
          else if (k + rhi[c] + rhi[c] / SLOWER + margin <= max_steps) take = f == ACQUIRED;
          if (!take && !real && k + rlo[c] - rlo[c] / (SLOWER + 1) >= max_steps + margin) {
            /* it runs out of steps before its fate: that is its outcome (here) */
            real = own = 1; kr = k; out = MAXSTEPS; end[2 * t] = x; end[2 * t + 1] = y;
            take = 1;
          }
          if (take) { from = first[c]; klass = f; lo = k + rlo[c]; hi = k + rhi[c]; break; }
        }
      }
      int inside = (x >= xs[0]) && (x <= xs[nx - 1]) && (y >= ys[0]) && (y <= ys[ny - 1]);
      int ok = velocity(nx, xs, ys, Vz, ok_v, inside, i, j, x, y, &fx, &fy);
      fx = fx + ex; fy = fy + ey;
      if (y <= radius + 1e-12 && fy < 0) fy = 0.0;
      int stop = -1;
      if (!ok) stop = LEFT;
      else {
        double speed = sqrt(fx * fx + fy * fy);
        if (speed <= rest) stop = REST;
        else {
          double h = step / speed;
          h = tau < h ? tau : h;
          x = x + fx * h; y = y + fy * h;
          y = y > radius ? y : radius;
          if (P && !real) { P[2 * (k + 1)] = x; P[2 * (k + 1) + 1] = y; }
          if (x < xmin || x > xmax || y < ymin || y > ymax) { stop = LEFT; ++k; }
          else if ((k + 1) % window == 0) {
            double dx = x - ax, dy = y - ay;
            if (sqrt(dx * dx + dy * dy) < step) { stop = REST; ++k; }
            ax = x; ay = y;
          }
        }
      }
      if (stop >= 0) {
        if (!real) { real = own = 1; kr = k; out = stop; end[2 * t] = x; end[2 * t + 1] = y; }
        if (stop == LEFT) klass = NOT_ACQUIRED;
        else if (goal_palm) klass = fabs(x) <= hw && y - radius <= gap ? ACQUIRED : NOT_ACQUIRED;
        else {
          /* the grasp goal: touching at all four corners of the cell it rests in, or at none
             (a cell of both shares nothing) */
          int i2 = locate(xs, nx, x), j2 = locate(ys, ny, y);
          int touch = touching[(long)j2 * nx + i2] + touching[(long)j2 * nx + i2 + 1]
                    + touching[(long)(j2 + 1) * nx + i2] + touching[(long)(j2 + 1) * nx + i2 + 1];
          klass = touch == 4 ? ACQUIRED : (touch == 0 ? NOT_ACQUIRED : MIXED);
        }
        lo = hi = k;
        break;
      }
    }
    if (klass == NONE) { klass = UNRESOLVED; lo = hi = k; }    /* ran FOLLOW budgets */
    /* acquired only past the budget: not acquired, and told apart from the acquired (a
       neighbourhood of both shares nothing) */
    if (klass == ACQUIRED && own && out == MAXSTEPS) klass = LATE;
    if (!real && from < 0) { real = own = 1; kr = k; out = MAXSTEPS; end[2 * t] = x; end[2 * t + 1] = y; }
    fin[2 * t] = x; fin[2 * t + 1] = y;
    rep[t] = t;
    if (from >= 0) {
      rep[t] = rep[from];
      fin[2 * t] = fin[2 * from]; fin[2 * t + 1] = fin[2 * from + 1];
    }
    if (from >= 0 && !own) {
      /* the outcome of the trajectory that first crossed the cell, and its end (for the
         acquired fate, where it was acquired, in however many steps) */
      if (klass == ACQUIRED) { out = REST; end[2 * t] = fin[2 * from]; end[2 * t + 1] = fin[2 * from + 1]; }
      else { out = outcome[from]; end[2 * t] = end[2 * from]; end[2 * t + 1] = end[2 * from + 1]; }
      if (P) {
        /* a drawn path goes on along the (drawn, earlier) one whose outcome it took */
        const double* Q = paths + 2 * (long)(max_steps + 1) * from;
        int n = k + 1;
        for (int m = entry[cell] + 1; m < plen[from] && n <= max_steps; ++m, ++n) {
          P[2 * n] = Q[2 * m]; P[2 * n + 1] = Q[2 * m + 1];
        }
        plen[t] = n;
      }
    } else if (P) {
      plen[t] = kr + 1;
    }
    outcome[t] = out;
    steps[t] = k;
    for (long v = 0; v < nv; ++v) {
      long c = vc[v];
      int a = lo - vk[v], b = hi - vk[v];
      if (klass == MIXED) cls[c] = MIXED;
      else if (cls[c] == NONE) { cls[c] = klass; first[c] = t; rlo[c] = a; rhi[c] = b; entry[c] = vk[v]; }
      else if (cls[c] != klass) cls[c] = MIXED;
      else { if (a < rlo[c]) rlo[c] = a; if (b > rhi[c]) rhi[c] = b; }
    }
  }
  free(cls); free(first); free(rlo); free(rhi); free(entry); free(fin); free(vc); free(vk); free(Vz); free(ok_v);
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
    that of the trajectory it took it from (for the acquired fate, where that one was
    acquired).  ``steps`` (M,): the steps each trajectory integrated itself, those past
    its budget (following it to its fate) included; ``source`` (M,): the trajectory whose
    end it has.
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
    rest = np.ones(M, bool)
    rest[keep] = False
    order = np.r_[keep, np.flatnonzero(rest)]
    S, E = np.ascontiguousarray(S[order]), np.ascontiguousarray(E[order])
    xs, ys = np.ascontiguousarray(fv.xs, float), np.ascontiguousarray(fv.ys, float)
    V = np.ascontiguousarray(fv.values, float)
    touching = np.ascontiguousarray(fv.touching, np.uint8)
    tau = step / (0.05 * force_scale)
    par = np.array([radius, *bounds, step, tau, 1e-3 * force_scale, goal_half_width, goal_gap], float)
    paths = np.empty((keep.size, max_steps + 1, 2))      # (written up to plen)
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
    # the others' paths: start and end, views of one array
    out_paths = list(np.stack([start, end[back]], axis=1))
    for c, j in enumerate(keep):
        out_paths[j] = paths[c, :plen[c]].copy()
    tr = Trajectories(start, out_paths, end[back], _OUTCOMES[outcome[back]], np.zeros(M, bool))
    tr.source = order[rep[back]]          # the trajectory whose end each one has
    tr.steps = steps[back]                # steps integrated by each itself
    return tr
