/* One real-time iteration (Gauss-Newton SQP step) of the M4 NMPC with a Riccati-based
 * primal-dual active-set (PDAS) QP solver.
 *
 * Compiled at first use with the CasADi-generated `rom_lin` (RK4 step of the ROM and its
 * Jacobians) and the sizes as macros (NX, NU, NN, NP, NBX, NG); see codegen.py. Python owns
 * every buffer: rti_bind() stores their addresses once, rti_solve() runs without marshalling.
 *
 * QP (absolute form) over x_0..x_N, u_0..u_{N-1}:
 *   min  sum_k 0.5 |x_k - xr_k|^2_Q_k + 0.5 |u_k - ur_k|^2_R_k
 *        + sum_{k>=1} 0.5 Z_j max(0, c_j(x_k) - uc_kj)^2 + 0.5 Z_j max(0, lc_kj - c_j(x_k))^2
 *   s.t. x_0 = x0,  x_{k+1} = A_k x_k + B_k u_k + b_k,  lbu_k <= u_k <= ubu_k (hard)
 * with c(x) = [x[idxbx]; C x] the soft state constraints (quadratic slack penalty: the QP
 * is always feasible). A_k, B_k are the ROM Jacobians at the linearisation point (X, U) and
 * b_k = f(X_k, U_k) - A_k X_k - B_k U_k.
 *
 * PDAS (a semi-smooth Newton method): guess which inputs sit on a bound and which soft
 * constraints are violated (warm-started from the previous tick), solve the resulting
 * equality-constrained LQ problem by one Riccati recursion (bound inputs removed), update the
 * guess from the primal values and the bound multipliers, stop when it no longer changes.
 * Each iteration costs one structure-exploiting factorisation, O(N (nx+nu) nx^2).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

/* CasADi-generated (rom_lin.c, compiled separately at -O1) */
typedef long long int casadi_int;
int rom_lin(const double **arg, double **res, casadi_int *iw, double *w, int mem);
int rom_lin_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);

#define NZ (NU + NX)
#define NC (NBX + NG)
#define NCM (NC > 0 ? NC : 1)

typedef struct {
    /* bound buffers (Python-owned) */
    const double *x0, *P, *dt, *Xref, *Uref, *Qw, *Rw, *lbu, *ubu, *lc, *uc, *Zc, *opt;
    double *X, *U, *info, *act_u, *act_c;
    int idxbx[NBX > 0 ? NBX : 1];
    double C[NG > 0 ? NG : 1][NX];
    /* linearisation */
    double BA[NN][NX][NZ]; /* [B A], row-major */
    double b[NN][NX];
    double Xlin[NN + 1][NX], Ulin[NN][NU]; /* linearisation point */
    /* Riccati */
    double Pm[NN + 1][NX][NX], pv[NN + 1][NX];
    double Luu[NN][NU][NU], Lxu[NN][NX][NU], lu[NN][NU];
    int free_idx[NN][NU], nfree[NN];
    double diagH[NN][NU];
    /* forward */
    double Xn[NN + 1][NX], Un[NN][NU];
    /* scratch */
    double BAF[NX][NZ], W[NX][NZ], WT[NZ][NX], H[NZ][NZ], s[NX], g[NZ];
    double xn[NX], Acm[NX * NX], Bcm[NX * NU];
    const double **w_arg;
    double **w_res;
    casadi_int *w_iw;
    double *w_w;
} rti_t;

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t); /* this thread's CPU time: preemption does not count */
    return t.tv_sec + 1e-9 * t.tv_nsec;
}

void *rti_create(const int *idxbx, const double *C) {
    rti_t *h = calloc(1, sizeof(rti_t));
    if (!h) return NULL;
    for (int j = 0; j < NBX; j++) h->idxbx[j] = idxbx[j];
    for (int j = 0; j < NG; j++)
        for (int i = 0; i < NX; i++) h->C[j][i] = C[j * NX + i];
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    rom_lin_work(&sz_arg, &sz_res, &sz_iw, &sz_w);
    h->w_arg = malloc(sizeof(double *) * (sz_arg > 4 ? sz_arg : 4));
    h->w_res = malloc(sizeof(double *) * (sz_res > 3 ? sz_res : 3));
    h->w_iw = malloc(sizeof(casadi_int) * (sz_iw > 0 ? sz_iw : 1));
    h->w_w = malloc(sizeof(double) * (sz_w > 0 ? sz_w : 1));
    return h;
}

/* opt[0..8]: max PDAS iterations, Huu regularisation, input hysteresis (fraction of the
 *   range), soft-constraint margin to penalise (constraint units), proximal weights on the step in
 *   x and in u (Levenberg-Marquardt: they damp the SQP step, not its fixed point),
 *   iterations in which violated-soft-constraint penalties may still be released, and
 *   nonzero for a full Riccati pass in every iteration (default: restart at the latest
 *   stage whose active set changed), soft-constraint margin to release (constraint units)
 * info[0..9] (out): status (0 converged, 1 iteration cap, 2 factorisation failure,
 *   3 non-finite), iterations, cost, lin time s, qp time s, max defect, max soft violation,
 *   active-set changes in the last iteration, active inputs, lin failures. */
void rti_bind(rti_t *h, const double *x0, double *X, double *U, const double *P, const double *dt,
              const double *Xref, const double *Uref, const double *Qw, const double *Rw,
              const double *lbu, const double *ubu, const double *lc, const double *uc,
              const double *Zc, double *act_u, double *act_c, const double *opt, double *info) {
    h->x0 = x0; h->X = X; h->U = U; h->P = P; h->dt = dt; h->Xref = Xref; h->Uref = Uref;
    h->Qw = Qw; h->Rw = Rw; h->lbu = lbu; h->ubu = ubu; h->lc = lc; h->uc = uc; h->Zc = Zc;
    h->act_u = act_u; h->act_c = act_c; h->opt = opt; h->info = info;
}

static int linearise(rti_t *h, int k) {
    h->w_arg[0] = h->X + (size_t)k * NX;
    h->w_arg[1] = h->U + (size_t)k * NU;
    h->w_arg[2] = h->P + (size_t)k * NP;
    h->w_arg[3] = h->dt + k;
    h->w_res[0] = h->xn;
    h->w_res[1] = h->Acm;
    h->w_res[2] = h->Bcm;
    return rom_lin(h->w_arg, h->w_res, h->w_iw, h->w_w, 0);
}

static double cval(const rti_t *h, int j, const double *x) {
    if (j < NBX) return x[h->idxbx[j]];
    const double *c = h->C[j - NBX];
    double v = 0.0;
    for (int i = 0; i < NX; i++) v += c[i] * x[i];
    return v;
}

/* Add the stage cost (and active soft penalties) of stage k to the symmetric matrix M
 * (leading dimension ld, offset off: M[off + i][off + j]) and the vector p. */
static void stage_state_cost(const rti_t *h, int k, double *M, int ld, int off, double *p) {
    const double *Q = h->Qw + (size_t)k * NX, *xr = h->Xref + (size_t)k * NX;
    const double sx = h->opt[4], *xl = h->Xlin[k];
    for (int i = 0; i < NX; i++) {
        /* tracking + proximal (Levenberg-Marquardt) term sx/2 |x - x_lin|^2 */
        M[(size_t)(off + i) * ld + off + i] += Q[i] + sx;
        p[i] -= Q[i] * xr[i] + sx * xl[i];
    }
    if (k == 0) return;
    const double *act = h->act_c + (size_t)(k - 1) * NCM;
    for (int j = 0; j < NC; j++) {
        if (act[j] == 0.0) continue;
        double bound = act[j] > 0 ? h->uc[(size_t)(k - 1) * NCM + j] : h->lc[(size_t)(k - 1) * NCM + j];
        double Z = h->Zc[j];
        if (j < NBX) {
            int i = h->idxbx[j];
            M[(size_t)(off + i) * ld + off + i] += Z;
            p[i] -= Z * bound;
        } else {
            const double *c = h->C[j - NBX];
            for (int a = 0; a < NX; a++) {
                if (c[a] == 0.0) continue;
                for (int bb = 0; bb < NX; bb++) M[(size_t)(off + a) * ld + off + bb] += Z * c[a] * c[bb];
                p[a] -= Z * bound * c[a];
            }
        }
    }
}

/* Backward Riccati recursion for the current active sets, from stage `from` down (stages
 * above it saw no active-set change since the last pass: their factors still hold, since a
 * stage depends only on the sets at and after it). Returns 0, or 2 on failure.
 * Only lower triangles of the symmetric H are formed; P_k is kept full (symmetric). */
static int riccati(rti_t *h, int from) {
    const double reg = h->opt[1];
    if (from >= NN) {
        memset(h->Pm[NN], 0, sizeof(h->Pm[NN]));
        memset(h->pv[NN], 0, sizeof(h->pv[NN]));
        stage_state_cost(h, NN, &h->Pm[NN][0][0], NX, 0, h->pv[NN]);
        from = NN - 1;
    }
    for (int k = from; k >= 0; k--) {
        double (*Pn)[NX] = h->Pm[k + 1];
        const double *pn = h->pv[k + 1];
        const double *act = h->act_u + (size_t)k * NU;
        const double *lbu = h->lbu + (size_t)k * NU, *ubu = h->ubu + (size_t)k * NU;
        const double *R = h->Rw + (size_t)k * NU, *ur = h->Uref + (size_t)k * NU;
        /* free inputs; fixed ones enter the affine term */
        int m = 0;
        double bt[NX];
        memcpy(bt, h->b[k], sizeof(bt));
        for (int i = 0; i < NU; i++) {
            if (act[i] == 0.0) {
                h->free_idx[k][m++] = i;
            } else {
                double v = act[i] > 0 ? ubu[i] : lbu[i];
                for (int r = 0; r < NX; r++) bt[r] += h->BA[k][r][i] * v;
            }
        }
        h->nfree[k] = m;
        const int nz = m + NX;
        /* BAF = [B_free A] */
        for (int r = 0; r < NX; r++) {
            for (int c = 0; c < m; c++) h->BAF[r][c] = h->BA[k][r][h->free_idx[k][c]];
            memcpy(&h->BAF[r][m], &h->BA[k][r][NU], sizeof(double) * NX);
        }
        /* s = P bt + p */
        for (int r = 0; r < NX; r++) {
            double v = pn[r];
            for (int c = 0; c < NX; c++) v += Pn[r][c] * bt[c];
            h->s[r] = v;
        }
        /* WT = BAF' P  (nz x NX), skipping structural zeros of BAF; g = BAF' s */
        for (int j = 0; j < nz; j++) memset(h->WT[j], 0, sizeof(double) * NX);
        for (int j = 0; j < nz; j++) h->g[j] = 0.0;
        for (int l = 0; l < NX; l++) {
            const double *Pl = Pn[l];
            const double sl = h->s[l];
            for (int j = 0; j < nz; j++) {
                double v = h->BAF[l][j];
                if (v == 0.0) continue;
                double *wt = h->WT[j];
                for (int c = 0; c < NX; c++) wt[c] += v * Pl[c];
                h->g[j] += v * sl;
            }
        }
        /* W = WT' (NX x nz) */
        for (int j = 0; j < nz; j++)
            for (int c = 0; c < NX; c++) h->W[c][j] = h->WT[j][c];
        /* lower triangle of H = BAF' W = BAF' P BAF */
        for (int j = 0; j < nz; j++) memset(h->H[j], 0, sizeof(double) * (j + 1));
        for (int l = 0; l < NX; l++) {
            const double *Wl = h->W[l];
            for (int j = 0; j < nz; j++) {
                double v = h->BAF[l][j];
                if (v == 0.0) continue;
                double *Hj = h->H[j];
                for (int c = 0; c <= j; c++) Hj[c] += v * Wl[c];
            }
        }
        /* stage cost on u (R diagonal) and x; diag of the full-input Hessian for PDAS */
        const double su = h->opt[5];
        for (int c = 0; c < m; c++) {
            int i = h->free_idx[k][c];
            h->H[c][c] += R[i] + su;
            h->diagH[k][i] = h->H[c][c];
            h->H[c][c] += reg;
            h->g[c] -= R[i] * ur[i] + su * h->Ulin[k][i];
        }
        for (int i = 0; i < NU; i++) {
            if (act[i] == 0.0) continue; /* fixed input: R_ii + B_i' P B_i */
            double v = R[i] + h->opt[5];
            for (int l = 0; l < NX; l++) {
                double bl = h->BA[k][l][i];
                if (bl == 0.0) continue;
                double t = 0.0;
                for (int c = 0; c < NX; c++) t += Pn[l][c] * h->BA[k][c][i];
                v += bl * t;
            }
            h->diagH[k][i] = v;
        }
        stage_state_cost(h, k, &h->H[0][0], NZ, m, &h->g[m]);
        /* Cholesky of Huu (m x m) */
        double (*L)[NU] = h->Luu[k];
        for (int j = 0; j < m; j++) {
            double d = h->H[j][j];
            for (int t = 0; t < j; t++) d -= L[j][t] * L[j][t];
            if (!(d > 0.0)) return 2;
            d = sqrt(d);
            L[j][j] = d;
            double id = 1.0 / d;
            for (int i = j + 1; i < m; i++) {
                double v = h->H[i][j];
                for (int t = 0; t < j; t++) v -= L[i][t] * L[j][t];
                L[i][j] = v * id;
            }
        }
        /* Lxu = Hxu Luu^-T (NX x m), its transpose LxT; lu = Luu^-1 g_u */
        double (*Lx)[NU] = h->Lxu[k];
        double LxT[NU][NX];
        for (int r = 0; r < NX; r++) {
            for (int j = 0; j < m; j++) {
                double v = h->H[m + r][j];
                for (int t = 0; t < j; t++) v -= Lx[r][t] * L[j][t];
                Lx[r][j] = v / L[j][j];
                LxT[j][r] = Lx[r][j];
            }
        }
        for (int j = 0; j < m; j++) {
            double v = h->g[j];
            for (int t = 0; t < j; t++) v -= L[j][t] * h->lu[k][t];
            h->lu[k][j] = v / L[j][j];
        }
        /* P_k = Hxx - Lxu Lxu' (lower, then mirrored) ; p_k = g_x - Lxu lu */
        double (*Pk)[NX] = h->Pm[k];
        for (int r = 0; r < NX; r++) {
            double *Pr = Pk[r];
            const double *Hr = &h->H[m + r][m];
            for (int c = 0; c <= r; c++) Pr[c] = Hr[c];
            for (int t = 0; t < m; t++) {
                double v = Lx[r][t];
                const double *lt = LxT[t];
                for (int c = 0; c <= r; c++) Pr[c] -= v * lt[c];
            }
            double v = h->g[m + r];
            for (int t = 0; t < m; t++) v -= Lx[r][t] * h->lu[k][t];
            h->pv[k][r] = v;
        }
        for (int r = 0; r < NX; r++)
            for (int c = r + 1; c < NX; c++) Pk[r][c] = Pk[c][r];
    }
    return 0;
}

/* Forward rollout of the LQ solution into Xn, Un. */
static void forward(rti_t *h) {
    memcpy(h->Xn[0], h->x0, sizeof(double) * NX);
    for (int k = 0; k < NN; k++) {
        const double *x = h->Xn[k];
        const double *act = h->act_u + (size_t)k * NU;
        const double *lbu = h->lbu + (size_t)k * NU, *ubu = h->ubu + (size_t)k * NU;
        int m = h->nfree[k];
        double (*L)[NU] = h->Luu[k];
        double (*Lx)[NU] = h->Lxu[k];
        double y[NU];
        for (int j = 0; j < m; j++) y[j] = h->lu[k][j];
        for (int r = 0; r < NX; r++) {
            const double xr = x[r];
            for (int j = 0; j < m; j++) y[j] += Lx[r][j] * xr;
        }
        for (int j = m - 1; j >= 0; j--) { /* Luu' z = y, u = -z */
            double v = y[j];
            for (int t = j + 1; t < m; t++) v -= L[t][j] * y[t];
            y[j] = v / L[j][j];
        }
        double *u = h->Un[k];
        for (int i = 0; i < NU; i++) u[i] = act[i] > 0 ? ubu[i] : lbu[i];
        for (int j = 0; j < m; j++) u[h->free_idx[k][j]] = -y[j];
        double *xn = h->Xn[k + 1];
        for (int r = 0; r < NX; r++) {
            double v = h->b[k][r];
            const double *row = h->BA[k][r];
            for (int i = 0; i < NU; i++) v += row[i] * u[i];
            for (int c = 0; c < NX; c++) v += row[NU + c] * x[c];
            xn[r] = v;
        }
    }
}

/* New active sets from the primal iterate and the bound multipliers; returns #changes and
 * in *last the latest stage whose sets changed (-1: none). */
static int update_sets(rti_t *h, int *n_active, int release, int *last) {
    int changes = 0, na = 0;
    *last = -1;
    const double tol_u = h->opt[2], tol_c = h->opt[3], tol_r = h->opt[8];
    for (int k = 0; k < NN; k++) {
        double lam[NX];
        const double *xn = h->Xn[k + 1];
        for (int r = 0; r < NX; r++) {
            double v = h->pv[k + 1][r];
            for (int c = 0; c < NX; c++) v += h->Pm[k + 1][r][c] * xn[c];
            lam[r] = v;
        }
        double *act = h->act_u + (size_t)k * NU;
        const double *lbu = h->lbu + (size_t)k * NU, *ubu = h->ubu + (size_t)k * NU;
        const double *R = h->Rw + (size_t)k * NU, *ur = h->Uref + (size_t)k * NU;
        for (int i = 0; i < NU; i++) {
            double u = h->Un[k][i], mu = 0.0;
            if (act[i] != 0.0) {
                double gr = R[i] * (u - ur[i]) + h->opt[5] * (u - h->Ulin[k][i]);
                for (int r = 0; r < NX; r++) gr += h->BA[k][r][i] * lam[r];
                mu = -gr;
            }
            /* hysteresis tol_u * range keeps degenerate bounds from flip-flopping */
            double t = u + mu / h->diagH[k][i], e = tol_u * (ubu[i] - lbu[i]);
            double na_ = 0.0;
            if (lbu[i] >= ubu[i]) na_ = -1.0; /* pinned input */
            else if (t > ubu[i] + (act[i] > 0 ? -e : e)) na_ = 1.0;
            else if (t < lbu[i] - (act[i] < 0 ? -e : e)) na_ = -1.0;
            if (na_ != act[i]) { changes++; if (k > *last) *last = k; }
            act[i] = na_;
            if (na_ != 0.0) na++;
        }
    }
    for (int k = 1; k <= NN; k++) {
        double *act = h->act_c + (size_t)(k - 1) * NCM;
        const double *lc = h->lc + (size_t)(k - 1) * NCM, *uc = h->uc + (size_t)(k - 1) * NCM;
        for (int j = 0; j < NC; j++) {
            /* penalise once violated by tol_c; release once inside by tol_r, but only in the
             * first `release_iters` iterations (later the set only grows: the iteration
             * terminates, at worst with a penalty that pulls an inside point to its bound) */
            double v = cval(h, j, h->Xn[k]);
            double na_ = 0.0;
            if (v > uc[j] + (act[j] > 0 ? -tol_r : tol_c)) na_ = 1.0;
            else if (v < lc[j] - (act[j] < 0 ? -tol_r : tol_c)) na_ = -1.0;
            if (na_ == 0.0 && act[j] != 0.0 && !release) na_ = act[j];
            if (na_ != act[j]) { changes++; if (k > *last) *last = k; } /* node k: stage k's cost */
            act[j] = na_;
        }
    }
    *n_active = na;
    return changes;
}

int rti_solve(rti_t *h) {
    double t0 = now_s();
    double max_defect = 0.0;
    int lin_fail = 0;
    for (int k = 0; k < NN; k++) {
        if (linearise(h, k)) lin_fail++;
        const double *Xk = h->X + (size_t)k * NX, *Uk = h->U + (size_t)k * NU;
        const double *Xk1 = h->X + (size_t)(k + 1) * NX;
        for (int r = 0; r < NX; r++) {
            double v = h->xn[r];
            for (int i = 0; i < NU; i++) {
                double a = h->Bcm[r + i * NX];
                h->BA[k][r][i] = a;
                v -= a * Uk[i];
            }
            for (int c = 0; c < NX; c++) {
                double a = h->Acm[r + c * NX];
                h->BA[k][r][NU + c] = a;
                v -= a * Xk[c];
            }
            h->b[k][r] = v;
            double d = fabs(h->xn[r] - Xk1[r]);
            if (d > max_defect) max_defect = d;
        }
    }
    memcpy(h->Xlin, h->X, sizeof(h->Xlin));
    memcpy(h->Ulin, h->U, sizeof(h->Ulin));
    double t1 = now_s();
    int max_iter = (int)h->opt[0], status = 1, it = 0, changes = 0, n_active = 0;
    if (max_iter < 1) max_iter = 1;
    int from = NN;
    for (it = 1; it <= max_iter; it++) {
        if (riccati(h, from)) { status = 2; break; }
        forward(h);
        changes = update_sets(h, &n_active, it <= (int)h->opt[6], &from);
        if (h->opt[7] != 0.0) from = NN; /* full passes (the restart's reference in tests) */
        if (changes == 0) { status = 0; break; }
    }
    if (it > max_iter) it = max_iter;
    if (status == 2) {
        h->info[0] = 2; h->info[1] = it; h->info[3] = t1 - t0; h->info[4] = now_s() - t1;
        return 2;
    }
    /* Not converged: the last iterate may break bounds on inputs that were free; clip them
     * and roll the linear model forward so the returned trajectory stays consistent. */
    if (status == 1) {
        for (int k = 0; k < NN; k++) {
            const double *lbu = h->lbu + (size_t)k * NU, *ubu = h->ubu + (size_t)k * NU;
            double *u = h->Un[k];
            for (int i = 0; i < NU; i++) u[i] = u[i] < lbu[i] ? lbu[i] : (u[i] > ubu[i] ? ubu[i] : u[i]);
            double *xn = h->Xn[k + 1];
            const double *x = h->Xn[k];
            for (int r = 0; r < NX; r++) {
                double v = h->b[k][r];
                const double *row = h->BA[k][r];
                for (int i = 0; i < NU; i++) v += row[i] * u[i];
                for (int c = 0; c < NX; c++) v += row[NU + c] * x[c];
                xn[r] = v;
            }
        }
    }
    int finite = 1;
    double cost = 0.0, max_viol = 0.0;
    for (int k = 0; k <= NN; k++) {
        const double *xk = h->Xn[k], *xr = h->Xref + (size_t)k * NX, *Q = h->Qw + (size_t)k * NX;
        for (int i = 0; i < NX; i++) {
            finite &= isfinite(xk[i]);
            cost += 0.5 * Q[i] * (xk[i] - xr[i]) * (xk[i] - xr[i]);
        }
        if (k < NN) {
            const double *uk = h->Un[k], *ur = h->Uref + (size_t)k * NU, *R = h->Rw + (size_t)k * NU;
            for (int i = 0; i < NU; i++) {
                finite &= isfinite(uk[i]);
                cost += 0.5 * R[i] * (uk[i] - ur[i]) * (uk[i] - ur[i]);
            }
        }
        if (k > 0) {
            const double *lc = h->lc + (size_t)(k - 1) * NCM, *uc = h->uc + (size_t)(k - 1) * NCM;
            for (int j = 0; j < NC; j++) {
                double v = cval(h, j, xk), e = 0.0;
                if (v > uc[j]) e = v - uc[j];
                else if (v < lc[j]) e = lc[j] - v;
                if (e > max_viol) max_viol = e;
                cost += 0.5 * h->Zc[j] * e * e;
            }
        }
    }
    if (!finite) status = 3;
    else {
        memcpy(h->X, h->Xn, sizeof(h->Xn));
        memcpy(h->U, h->Un, sizeof(h->Un));
    }
    double t2 = now_s();
    h->info[0] = status;
    h->info[1] = it;
    h->info[2] = cost;
    h->info[3] = t1 - t0;
    h->info[4] = t2 - t1;
    h->info[5] = max_defect;
    h->info[6] = max_viol;
    h->info[7] = changes;
    h->info[8] = n_active;
    h->info[9] = lin_fail;
    return status;
}

/* The ROM step and Jacobians at (X_k, U_k, P_k, dt_k) into xn, A, B (column-major). */
int rti_linearise(rti_t *h, int k, double *xn, double *A, double *B) {
    int r = linearise(h, k);
    memcpy(xn, h->xn, sizeof(double) * NX);
    memcpy(A, h->Acm, sizeof(double) * NX * NX);
    memcpy(B, h->Bcm, sizeof(double) * NX * NU);
    return r;
}

void rti_free(rti_t *h) {
    if (!h) return;
    free(h->w_arg); free(h->w_res); free(h->w_iw); free(h->w_w);
    free(h);
}
