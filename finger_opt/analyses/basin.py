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
one's path from where it entered the shared cell (without the points nearer
than a quarter step to the last one kept, where that one crawls).  Where no C compiler is
available (or ``FINGER_OPT_COMPILE=0``) :func:`basin_trajectories` returns
None and the caller integrates with numpy.
"""

from __future__ import annotations

import ctypes
from functools import cache

import numpy as np

from .trajectories import Trajectories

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

/* Trajectories in flight at once: each step is a chain of dependent divisions and a square
   root, so a few independent ones interleaved keep the processor busy. */
#define LANES 4

typedef struct {
  long t, nv, cap_v, from, cell;
  long* vc;                 /* cells visited */
  int* vk;                  /* and the step each was entered at */
  double x, y, ax, ay, ex, ey;
  double* P;                /* its path (drawn trajectories), else NULL */
  /* real: the outcome within the budget is known (own: this trajectory's own, at step kr) */
  int k, i, j, out, real, own, kr, klass, lo, hi;
} Lane;

typedef struct {
  int nx, ny, cx, cy, max_steps, cap, margin, memo, goal_palm;
  const double *xs, *ys, *Vz;
  const unsigned char *fin, *touching;
  double radius, xmin, xmax, ymin, ymax, step, tau, rest, hw, gap;
  long *cls, *first;
  int *rlo, *rhi, *entry;
  double *end, *fate_end, *paths;
  int *plen, *outcome, *steps;
  long* rep;
} Basin;

static void begin(const Basin* b, Lane* L, long t, const double* S, const double* E, long n_full) {
  L->t = t; L->nv = 0; L->from = -1; L->cell = -1;
  L->x = L->ax = S[2 * t]; L->y = L->ay = S[2 * t + 1];
  L->ex = E[2 * t]; L->ey = E[2 * t + 1];
  L->P = t < n_full ? b->paths + 2 * (long)(b->max_steps + 1) * t : NULL;
  if (L->P) { L->P[0] = L->x; L->P[1] = L->y; }
  b->end[2 * t] = L->x; b->end[2 * t + 1] = L->y;
  L->k = 0; L->out = MAXSTEPS; L->real = L->own = L->kr = 0; L->klass = NONE; L->lo = L->hi = 0;
  L->i = locate(b->xs, b->nx, L->x); L->j = locate(b->ys, b->ny, L->y);
}

static void set_end(const Basin* b, Lane* L, int out) {
  L->real = L->own = 1; L->kr = L->k; L->out = out;
  b->end[2 * L->t] = L->x; b->end[2 * L->t + 1] = L->y;
}

/* One step of a trajectory (or its end): 1 when it has ended, -1 out of memory. */
static int advance(const Basin* b, Lane* L) {
  const double* xs = b->xs; const double* ys = b->ys;
  const int nx = b->nx, ny = b->ny, cx = b->cx, cy = b->cy, max_steps = b->max_steps;
  if (L->k >= b->cap) return 1;
  if (L->k == max_steps && !L->real) set_end(b, L, MAXSTEPS);   /* the budget is spent: the
                                                                    outcome; its fate goes on */
  double x = L->x, y = L->y;
  int i = L->i, j = L->j, k = L->k;
  /* the cell: as locate(), which is only called when the position left the last one */
  if (!((x >= xs[i] || i == 0) && (x < xs[i + 1] || i == nx - 2))) i = locate(xs, nx, x);
  if (!((y >= ys[j] || j == 0) && (y < ys[j + 1] || j == ny - 2))) j = locate(ys, ny, y);
  L->i = i; L->j = j;
  long c = (long)j * cx + i;
  if (c != L->cell) {
    L->cell = c;
    if (L->nv == L->cap_v) {
      L->cap_v *= 2;
      L->vc = realloc(L->vc, sizeof(long) * L->cap_v); L->vk = realloc(L->vk, sizeof(int) * L->cap_v);
      if (!L->vc || !L->vk) return -1;
    }
    L->vc[L->nv] = c; L->vk[L->nv] = k; ++L->nv;
    long f = b->cls[c];
    int same = b->memo && f >= 0;
    for (int dj = -SHARE_R; dj <= SHARE_R && same; ++dj)
      for (int di = -SHARE_R; di <= SHARE_R && same; ++di) {
        /* beyond the workspace's edge the object has left (the palm, below, cannot be crossed) */
        int ii = i + di, jj = j + dj;
        if (jj < 0) continue;
        if (ii < 0 || ii >= cx || jj >= cy) { if (f != NOT_ACQUIRED) same = 0; }
        else if (b->cls[(long)jj * cx + ii] != f) same = 0;
      }
    if (same) {
      /* the fate of the neighbourhood; whether the budget sees it depends on the steps it
         takes: those of the trajectories that crossed it give the range (with margins) */
      int take = 0;
      int lo = b->rlo[c], hi = b->rhi[c];
      if (f == NOT_ACQUIRED || L->real) take = 1;   /* not acquired however many steps; or
                                                       only its fate is sought, past the budget */
      else if (k + hi + hi / SLOWER + b->margin <= max_steps) take = f == ACQUIRED;
      if (!take && !L->real && k + lo - lo / (SLOWER + 1) >= max_steps + b->margin) {
        set_end(b, L, MAXSTEPS);                    /* it runs out of steps before its fate */
        take = 1;
      }
      if (take) { L->from = b->first[c]; L->klass = (int)f; L->lo = k + lo; L->hi = k + hi; return 1; }
    }
  }
  double fx, fy;
  int inside = (x >= xs[0]) && (x <= xs[nx - 1]) && (y >= ys[0]) && (y <= ys[ny - 1]);
  int ok = velocity(nx, xs, ys, b->Vz, b->fin, inside, i, j, x, y, &fx, &fy);
  fx = fx + L->ex; fy = fy + L->ey;
  if (y <= b->radius + 1e-12 && fy < 0) fy = 0.0;
  int stop = -1;
  if (!ok) stop = LEFT;
  else {
    double speed = sqrt(fx * fx + fy * fy);
    if (speed <= b->rest) stop = REST;
    else {
      double h = b->step / speed;
      h = b->tau < h ? b->tau : h;
      x = x + fx * h; y = y + fy * h;
      y = y > b->radius ? y : b->radius;
      L->x = x; L->y = y;
      if (L->P && !L->real) { L->P[2 * (k + 1)] = x; L->P[2 * (k + 1) + 1] = y; }
      if (x < b->xmin || x > b->xmax || y < b->ymin || y > b->ymax) { stop = LEFT; ++k; }
      else if ((k + 1) % 40 == 0) {                  /* the 40-step window */
        double dx = x - L->ax, dy = y - L->ay;
        if (sqrt(dx * dx + dy * dy) < b->step) { stop = REST; ++k; }
        L->ax = x; L->ay = y;
      }
    }
  }
  L->k = stop >= 0 ? k : k + 1;
  if (stop < 0) return 0;
  if (!L->real) set_end(b, L, stop);
  if (stop == LEFT) L->klass = NOT_ACQUIRED;
  else if (b->goal_palm) L->klass = fabs(x) <= b->hw && y - b->radius <= b->gap ? ACQUIRED : NOT_ACQUIRED;
  else {
    /* the grasp goal: touching at all four corners of the cell it rests in, or at none (a
       cell of both shares nothing) */
    int i2 = locate(xs, nx, x), j2 = locate(ys, ny, y);
    const unsigned char* T = b->touching;
    int touch = T[(long)j2 * nx + i2] + T[(long)j2 * nx + i2 + 1] + T[(long)(j2 + 1) * nx + i2]
              + T[(long)(j2 + 1) * nx + i2 + 1];
    L->klass = touch == 4 ? ACQUIRED : (touch == 0 ? NOT_ACQUIRED : MIXED);
  }
  L->lo = L->hi = k;
  return 1;
}

/* The ended trajectory's outcome, end and path, and its fate into the cells it crossed. */
static void finish(const Basin* b, Lane* L) {
  const long t = L->t, from = L->from;
  int k = L->k;
  if (L->klass == NONE) { L->klass = UNRESOLVED; L->lo = L->hi = k; }     /* ran FOLLOW budgets */
  /* acquired only past the budget: not acquired, and told apart from the acquired (a
     neighbourhood of both shares nothing) */
  if (L->klass == ACQUIRED && L->own && L->out == MAXSTEPS) L->klass = LATE;
  if (!L->real && from < 0) set_end(b, L, MAXSTEPS);
  b->fate_end[2 * t] = L->x; b->fate_end[2 * t + 1] = L->y;
  b->rep[t] = t;
  if (from >= 0) {
    b->rep[t] = b->rep[from];
    b->fate_end[2 * t] = b->fate_end[2 * from]; b->fate_end[2 * t + 1] = b->fate_end[2 * from + 1];
  }
  if (from >= 0 && !L->own) {
    /* the outcome of the trajectory that first crossed the cell, and its end (for the
       acquired fate, where it was acquired, in however many steps) */
    if (L->klass == ACQUIRED) {
      L->out = REST; b->end[2 * t] = b->fate_end[2 * from]; b->end[2 * t + 1] = b->fate_end[2 * from + 1];
    } else {
      L->out = b->outcome[from]; b->end[2 * t] = b->end[2 * from]; b->end[2 * t + 1] = b->end[2 * from + 1];
    }
    if (L->P) {
      /* a drawn path goes on along the (drawn, earlier) one whose outcome it took: a picture of
         where it goes, without the points nearer than a quarter step to the last one kept
         (where that one crawls), and with its end */
      const double* Q = b->paths + 2 * (long)(b->max_steps + 1) * from;
      const double near = 0.0625 * b->step * b->step;
      int n = k + 1;
      for (int m = b->entry[L->cell] + 1; m < b->plen[from] && n <= b->max_steps; ++m) {
        double dx = Q[2 * m] - L->P[2 * (n - 1)], dy = Q[2 * m + 1] - L->P[2 * (n - 1) + 1];
        if (dx * dx + dy * dy < near && m + 1 < b->plen[from]) continue;
        L->P[2 * n] = Q[2 * m]; L->P[2 * n + 1] = Q[2 * m + 1]; ++n;
      }
      b->plen[t] = n;
    }
  } else if (L->P) {
    b->plen[t] = L->kr + 1;
  }
  b->outcome[t] = L->out;
  b->steps[t] = k;
  for (long v = 0; v < L->nv; ++v) {
    long c = L->vc[v];
    int lo = L->lo - L->vk[v], hi = L->hi - L->vk[v];
    if (L->klass == MIXED) b->cls[c] = MIXED;
    else if (b->cls[c] == NONE) {
      b->cls[c] = L->klass; b->first[c] = t; b->rlo[c] = lo; b->rhi[c] = hi; b->entry[c] = L->vk[v];
    }
    else if (b->cls[c] != L->klass) b->cls[c] = MIXED;
    else { if (lo < b->rlo[c]) b->rlo[c] = lo; if (hi > b->rhi[c]) b->rhi[c] = hi; }
  }
}

/* par: radius, xmin, xmax, ymin, ymax, step, tau, rest_force, goal_half_width, goal_gap */
int acquire(long M, const double* S, const double* E, int nx, int ny, const double* xs,
            const double* ys, const double* V, const unsigned char* touching, const double* par,
            int max_steps, int goal_palm,
            long n_full, double* paths, int* plen, int memo, double* end, int* outcome,
            long* rep, int* steps) {
  Basin b;
  b.nx = nx; b.ny = ny; b.cx = nx - 1; b.cy = ny - 1; b.max_steps = max_steps;
  b.cap = FOLLOW * max_steps; b.margin = max_steps / 10; b.memo = memo; b.goal_palm = goal_palm;
  b.xs = xs; b.ys = ys; b.touching = touching;
  b.radius = par[0]; b.xmin = par[1]; b.xmax = par[2]; b.ymin = par[3]; b.ymax = par[4];
  b.step = par[5]; b.tau = par[6]; b.rest = par[7]; b.hw = par[8]; b.gap = par[9];
  b.end = end; b.paths = paths; b.plen = plen; b.outcome = outcome; b.steps = steps; b.rep = rep;
  const long cells = (long)b.cx * b.cy, nodes = (long)nx * ny;
  /* per cell: the fate of the trajectories that crossed it (NONE yet, MIXED when they
     differ); the first of them and the step it entered at; the fewest and the most steps
     they took from there to their end (for UNRESOLVED: the steps they ran from there) */
  b.cls = malloc(sizeof(long) * cells); b.first = malloc(sizeof(long) * cells);
  b.rlo = malloc(sizeof(int) * cells); b.rhi = malloc(sizeof(int) * cells);
  b.entry = malloc(sizeof(int) * cells);
  b.fate_end = malloc(sizeof(double) * 2 * (M > 0 ? M : 1));   /* where each one met its fate */
  double* Vz = malloc(sizeof(double) * 2 * nodes);
  unsigned char* fin = malloc(nodes);
  Lane lanes[LANES];
  int bad = !b.cls || !b.first || !b.rlo || !b.rhi || !b.entry || !b.fate_end || !Vz || !fin;
  for (int l = 0; l < LANES; ++l) {
    lanes[l].cap_v = 1024;
    lanes[l].vc = malloc(sizeof(long) * 1024); lanes[l].vk = malloc(sizeof(int) * 1024);
    bad |= !lanes[l].vc || !lanes[l].vk;
  }
  if (bad) return 2;
  for (long c = 0; c < cells; ++c) { b.cls[c] = NONE; b.first[c] = -1; b.rlo[c] = b.rhi[c] = b.entry[c] = 0; }
  for (long m = 0; m < nodes; ++m) {
    fin[m] = isfinite(V[2 * m]) && isfinite(V[2 * m + 1]);
    Vz[2 * m] = isfinite(V[2 * m]) ? V[2 * m] : 0.0;
    Vz[2 * m + 1] = isfinite(V[2 * m + 1]) ? V[2 * m + 1] : 0.0;
  }
  b.Vz = Vz; b.fin = fin;
  /* the trajectories in order, LANES of them in flight; a trajectory sees the fates of those
     that ended before it entered a cell */
  /* (the drawn ones all end before the others begin: a drawn path goes on along a drawn one) */
  long next = 0, drawn_left = n_full < M ? n_full : M;
  int busy[LANES], flag = 0;
  for (int l = 0; l < LANES; ++l) busy[l] = 0;
  for (int any = 1; any && !flag;) {
    any = 0;
    for (int l = 0; l < LANES; ++l) {
      if (!busy[l] && next < M && (next < n_full || drawn_left == 0)) {
        begin(&b, &lanes[l], next++, S, E, n_full);
        busy[l] = 1;
      }
      if (!busy[l]) continue;
      any = 1;
      int r = advance(&b, &lanes[l]);
      if (r < 0) { flag = 2; break; }
      if (r) {
        finish(&b, &lanes[l]);
        busy[l] = 0;
        if (lanes[l].t < n_full) --drawn_left;
        any |= next < M;
      }
    }
  }
  for (int l = 0; l < LANES; ++l) { free(lanes[l].vc); free(lanes[l].vk); }
  free(b.cls); free(b.first); free(b.rlo); free(b.rhi); free(b.entry); free(b.fate_end); free(Vz); free(fin);
  return flag;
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
    P, L, Ci = ctypes.c_void_p, ctypes.c_long, ctypes.c_int
    f.argtypes = [L, P, P, Ci, Ci, P, P, P, P, P, Ci, Ci, L, P, P, Ci, P, P, P, P]
    return f


def basin_trajectories(
    fv,
    starts,
    radius: float,
    bounds,
    step: float,
    f_ext,
    max_steps: int,
    force_scale: float,
    keep_paths,
    goal: str,
    goal_half_width: float,
    goal_gap: float,
):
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
    fn = _library()
    if fn is None:
        return None
    S = np.ascontiguousarray(starts, float)
    M = S.shape[0]
    E = np.ascontiguousarray(np.broadcast_to(np.asarray(f_ext, float), (M, 2)))
    memo = int(np.all(E == E[:1])) if M else 0
    # (sorted and distinct; np.unique would import numpy.ma, 15 ms, in a fresh process)
    keep = np.sort(np.asarray(keep_paths, int).ravel()) if keep_paths is not None else np.arange(M)
    keep = keep[np.r_[True, keep[1:] != keep[:-1]]] if keep.size else keep
    rest = np.ones(M, bool)
    rest[keep] = False
    order = np.r_[keep, np.flatnonzero(rest)]
    S, E = np.ascontiguousarray(S[order]), np.ascontiguousarray(E[order])
    xs, ys = np.ascontiguousarray(fv.xs, float), np.ascontiguousarray(fv.ys, float)
    V = np.ascontiguousarray(fv.values, float)
    touching = np.ascontiguousarray(fv.touching, np.uint8)
    tau = step / (0.05 * force_scale)
    par = np.array([radius, *bounds, step, tau, 1e-3 * force_scale, goal_half_width, goal_gap], float)
    paths = np.empty((keep.size, max_steps + 1, 2))  # (written up to plen)
    plen = np.zeros(keep.size, np.intc)
    end = np.zeros((M, 2))
    outcome = np.zeros(M, np.intc)
    rep = np.zeros(M, np.int_)
    steps = np.zeros(M, np.intc)
    flag = fn(
        M,
        S.ctypes.data,
        E.ctypes.data,
        xs.size,
        ys.size,
        xs.ctypes.data,
        ys.ctypes.data,
        V.ctypes.data,
        touching.ctypes.data,
        par.ctypes.data,
        max_steps,
        int(goal == "palm"),
        keep.size,
        paths.ctypes.data,
        plen.ctypes.data,
        memo,
        end.ctypes.data,
        outcome.ctypes.data,
        rep.ctypes.data,
        steps.ctypes.data,
    )
    if flag:
        raise MemoryError("acquisition trajectories: out of memory")
    back = np.empty(M, int)
    back[order] = np.arange(M)
    start = np.asarray(starts, float)
    # the others' paths: start and end, views of one array
    out_paths = list(np.stack([start, end[back]], axis=1))
    for c, j in enumerate(keep):
        out_paths[j] = paths[c, : plen[c]]  # (views: only the pages written are ever touched)
    tr = Trajectories(start, out_paths, end[back], _OUTCOMES[outcome[back]], np.zeros(M, bool))
    tr.source = order[rep[back]]  # the trajectory whose end each one has
    tr.steps = steps[back]  # steps integrated by each itself
    return tr
