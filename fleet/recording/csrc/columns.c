/* The column blocks of fleet.recording.columns, in C: the same float64 operations in the same
 * order as the numpy reference (build with -ffp-contract=off), so the same bytes. */
#include <stdint.h>
#include <string.h>
#include <math.h>

#define FC_MAX_ORDER 4
#define FC_TRY_EVERY 8

static const double FC_COEFFS[FC_MAX_ORDER + 1][4] = {
    {0, 0, 0, 0}, {1, 0, 0, 0}, {2, -1, 0, 0}, {3, -3, 1, 0}, {4, -6, 4, -1}};

static inline uint64_t fc_bits(double x) { uint64_t u; memcpy(&u, &x, 8); return u; }
static inline double fc_double(uint64_t u) { double x; memcpy(&x, &u, 8); return x; }

/* value k of column j of the (n, width) rows, 0 before the first */
static inline double fc_at(const double *rows, long k, long j, long width) {
    return k < 0 ? 0.0 : rows[k * width + j];
}

static inline double fc_predict(double h1, double h2, double h3, double h4, const double *c) {
    double p = ((c[0] * h1 + c[1] * h2) + c[2] * h3) + c[3] * h4;
    return isfinite(p) ? p : 0.0;
}

/* significant bytes of a residual */
static inline long fc_cost(uint64_t r) {
    long n = 0;
    for (int b = 0; b < 8; b++) n += r >= ((uint64_t)1 << (8 * b)) ? 1 : 0;
    return n;
}

void fc_encode(const double *rows, long n, long width, uint8_t *orders, uint8_t *planes) {
    for (long j = 0; j < width; j++) {
        long best = -1, order = 0;
        for (long o = 0; o <= FC_MAX_ORDER; o++) {
            long cost = 0;
            for (long k = 0; k < n; k += FC_TRY_EVERY) {
                double p = fc_predict(fc_at(rows, k - 1, j, width), fc_at(rows, k - 2, j, width),
                                      fc_at(rows, k - 3, j, width), fc_at(rows, k - 4, j, width),
                                      FC_COEFFS[o]);
                cost += fc_cost(fc_bits(rows[k * width + j]) ^ fc_bits(p));
            }
            if (best < 0 || cost < best) { best = cost; order = o; }
        }
        orders[j] = (uint8_t)order;
        uint8_t *col = planes + j * 8 * n;
        for (long k = 0; k < n; k++) {
            double p = fc_predict(fc_at(rows, k - 1, j, width), fc_at(rows, k - 2, j, width),
                                  fc_at(rows, k - 3, j, width), fc_at(rows, k - 4, j, width),
                                  FC_COEFFS[order]);
            uint64_t r = fc_bits(rows[k * width + j]) ^ fc_bits(p);
            for (int b = 0; b < 8; b++) col[b * n + k] = (uint8_t)(r >> (8 * b));
        }
    }
}

int fc_decode(const uint8_t *orders, const uint8_t *planes, long n, long width, double *rows) {
    for (long j = 0; j < width; j++) {
        if (orders[j] > FC_MAX_ORDER) return -1;
        const double *c = FC_COEFFS[orders[j]];
        const uint8_t *col = planes + j * 8 * n;
        for (long k = 0; k < n; k++) {
            double p = fc_predict(fc_at(rows, k - 1, j, width), fc_at(rows, k - 2, j, width),
                                  fc_at(rows, k - 3, j, width), fc_at(rows, k - 4, j, width), c);
            uint64_t r = 0;
            for (int b = 0; b < 8; b++) r |= (uint64_t)col[b * n + k] << (8 * b);
            rows[k * width + j] = fc_double(fc_bits(p) ^ r);
        }
    }
    return 0;
}
