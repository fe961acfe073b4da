/* Exact unsigned distance from points to a triangle mesh, for the distance-field benchmark's
 * ground truth. Triangles are binned by their boxes into a uniform grid; each query visits
 * bins in growing Chebyshev rings around its own (clamped) bin and stops once a ring can hold
 * nothing nearer than the best found: bins r + 1 rings out lie at least r bin widths away.
 * Each ring visits only its shell (O(r^2) bins).
 * Point-triangle distance: inside the prism the plane distance, else the nearest edge. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static void sub3(const double *a, const double *b, double *o) { o[0] = a[0] - b[0]; o[1] = a[1] - b[1]; o[2] = a[2] - b[2]; }
static void cross3(const double *a, const double *b, double *o)
{
    o[0] = a[1] * b[2] - a[2] * b[1];
    o[1] = a[2] * b[0] - a[0] * b[2];
    o[2] = a[0] * b[1] - a[1] * b[0];
}

static double seg2(const double *p, const double *u, const double *v)
{
    double e[3], w[3], d[3];
    sub3(v, u, e);
    sub3(p, u, w);
    double ee = dot3(e, e), t = ee > 0 ? dot3(w, e) / ee : 0.0;
    t = t < 0 ? 0 : (t > 1 ? 1 : t);
    for (int i = 0; i < 3; ++i) d[i] = w[i] - t * e[i];
    return dot3(d, d);
}

static double tri2(const double *p, const double *a, const double *b, const double *c)
{
    double ab[3], ac[3], n[3];
    sub3(b, a, ab);
    sub3(c, a, ac);
    cross3(ab, ac, n);
    double nn = dot3(n, n);
    if (nn > 0) {
        const double *vs[3] = {a, b, c};
        int inside = 1;
        for (int i = 0; i < 3 && inside; ++i) {
            double e[3], w[3], x[3];
            sub3(vs[(i + 1) % 3], vs[i], e);
            sub3(p, vs[i], w);
            cross3(e, w, x);
            if (dot3(x, n) < 0) inside = 0;
        }
        if (inside) {
            double w[3];
            sub3(p, a, w);
            double h = dot3(w, n);
            return h * h / nn;
        }
    }
    double d = seg2(p, a, b), d2 = seg2(p, b, c), d3 = seg2(p, c, a);
    if (d2 < d) d = d2;
    if (d3 < d) d = d3;
    return d;
}

/* tris: F x 9 doubles; points: N x 3; out: N distances. Returns 0, or -1 if out of memory. */
int aogpu_native_distance(const double *tris, long nf, const double *points, long np, double *out)
{
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (long f = 0; f < nf; ++f)
        for (int v = 0; v < 3; ++v)
            for (int i = 0; i < 3; ++i) {
                double x = tris[f * 9 + v * 3 + i];
                if (x < lo[i]) lo[i] = x;
                if (x > hi[i]) hi[i] = x;
            }
    double ext = 0;
    for (int i = 0; i < 3; ++i) if (hi[i] - lo[i] > ext) ext = hi[i] - lo[i];
    int g = (int)ceil(cbrt((double)nf) * 1.5);
    if (g < 1) g = 1;
    if (g > 128) g = 128;
    double h = ext > 0 ? ext / g : 1.0;
    int dims[3];
    for (int i = 0; i < 3; ++i) {
        dims[i] = (int)floor((hi[i] - lo[i]) / h) + 1;
        if (dims[i] > g) dims[i] = g;
    }
    long nb = (long)dims[0] * dims[1] * dims[2];
    long *count = calloc(nb + 1, sizeof(long));
    if (!count) return -1;
    int (*range)[6] = malloc(sizeof(int[6]) * (nf ? nf : 1));
    if (!range) { free(count); return -1; }
    for (long f = 0; f < nf; ++f) {
        for (int i = 0; i < 3; ++i) {
            double a = tris[f * 9 + i], b = tris[f * 9 + 3 + i], c = tris[f * 9 + 6 + i];
            double mn = fmin(a, fmin(b, c)), mx = fmax(a, fmax(b, c));
            int l = (int)floor((mn - lo[i]) / h), u = (int)floor((mx - lo[i]) / h);
            range[f][i] = l < 0 ? 0 : (l >= dims[i] ? dims[i] - 1 : l);
            range[f][3 + i] = u < 0 ? 0 : (u >= dims[i] ? dims[i] - 1 : u);
        }
        for (int z = range[f][2]; z <= range[f][5]; ++z)
            for (int y = range[f][1]; y <= range[f][4]; ++y)
                for (int x = range[f][0]; x <= range[f][3]; ++x)
                    count[((long)z * dims[1] + y) * dims[0] + x + 1]++;
    }
    for (long b = 0; b < nb; ++b) count[b + 1] += count[b];
    long *items = malloc(sizeof(long) * (count[nb] ? count[nb] : 1));
    long *fill = malloc(sizeof(long) * nb);
    if (!items || !fill) { free(count); free(range); free(items); free(fill); return -1; }
    memcpy(fill, count, sizeof(long) * nb);
    for (long f = 0; f < nf; ++f)
        for (int z = range[f][2]; z <= range[f][5]; ++z)
            for (int y = range[f][1]; y <= range[f][4]; ++y)
                for (int x = range[f][0]; x <= range[f][3]; ++x)
                    items[fill[((long)z * dims[1] + y) * dims[0] + x]++] = f;
    int gmax = dims[0] > dims[1] ? dims[0] : dims[1];
    if (dims[2] > gmax) gmax = dims[2];
    for (long q = 0; q < np; ++q) {
        const double *p = points + q * 3;
        int c[3];
        for (int i = 0; i < 3; ++i) {
            int k = (int)floor((p[i] - lo[i]) / h);
            c[i] = k < 0 ? 0 : (k >= dims[i] ? dims[i] - 1 : k);
        }
        double best = INFINITY;
        for (int r = 0; r <= gmax; ++r) {
            if (r > 0 && (double)(r - 1) * h * (double)(r - 1) * h >= best) break;
            for (int z = c[2] - r; z <= c[2] + r; ++z) {
                if (z < 0 || z >= dims[2]) continue;
                for (int y = c[1] - r; y <= c[1] + r; ++y) {
                    if (y < 0 || y >= dims[1]) continue;
                    /* Inside the shell's z and y range only its two x faces are on the ring. */
                    int inner = r > 0 && abs(z - c[2]) < r && abs(y - c[1]) < r;
                    int xstep = inner ? 2 * r : 1;
                    for (int x = c[0] - r; x <= c[0] + r; x += xstep) {
                        if (x < 0 || x >= dims[0]) continue;
                        long b = ((long)z * dims[1] + y) * dims[0] + x;
                        if (count[b] == count[b + 1]) continue;
                        /* Skip a bin whose box lies no nearer than the best found. */
                        int cell[3] = {x, y, z};
                        double gap2 = 0;
                        for (int i = 0; i < 3; ++i) {
                            double blo = lo[i] + cell[i] * h, bhi = blo + h, g = 0;
                            if (p[i] < blo) g = blo - p[i];
                            else if (p[i] > bhi) g = p[i] - bhi;
                            gap2 += g * g;
                        }
                        if (gap2 >= best) continue;
                        for (long k = count[b]; k < count[b + 1]; ++k) {
                            const double *t = tris + items[k] * 9;
                            double d = tri2(p, t, t + 3, t + 6);
                            if (d < best) best = d;
                        }
                    }
                }
            }
        }
        out[q] = sqrt(best);
    }
    free(count); free(range); free(items); free(fill);
    return 0;
}
