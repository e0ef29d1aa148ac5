/* Decimal float parsing for OBJ/MTL text.
 *
 * strtof runs at ~0.2 GB/s here and accepts hex floats, "inf" and "nan", which OBJ files must
 * not contain. This parser accepts only plain decimal notation, takes the exact fast path
 * (Clinger) for the short numbers exporters write, and falls back to strtod for the rest. */
#include "internal.h"

#include <math.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>

static const double pow10_tab[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                   1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                   1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

static inline bool is_digit(char c)
{
    return (unsigned char)(c - '0') < 10;
}

static bool match_word(const char *p, const char *end, const char *w)
{
    for (; *w; w++, p++) {
        if (p >= end || (*p | 0x20) != *w)
            return false;
    }
    return true;
}

int vt_parse_float(const char **pp, const char *end, float *out)
{
    const char *p = *pp;
    const char *start = p;
    bool neg = false;
    if (p < end && (*p == '-' || *p == '+')) {
        neg = *p == '-';
        p++;
    }
    uint64_t mant = 0;
    int digits = 0;   /* significant digits kept in mant */
    int exp10 = 0;    /* decimal exponent adjustment */
    bool any = false; /* saw at least one digit */
    bool exact = true;

    while (p < end && *p == '0') {
        p++;
        any = true;
    }
    while (p < end && is_digit(*p)) {
        if (digits < 19) {
            mant = mant * 10 + (uint64_t)(*p - '0');
            digits++;
        } else {
            exp10++;
            exact = false;
        }
        p++;
        any = true;
    }
    if (p < end && *p == '.') {
        p++;
        if (digits == 0) {
            while (p < end && *p == '0') {
                p++;
                exp10--;
                any = true;
            }
        }
        while (p < end && is_digit(*p)) {
            if (digits < 19) {
                mant = mant * 10 + (uint64_t)(*p - '0');
                digits++;
                exp10--;
            } else {
                exact = false;
            }
            p++;
            any = true;
        }
    }
    if (!any) {
        if (match_word(p, end, "nan") || match_word(p, end, "inf"))
            return 2;
        return 1;
    }
    if (p < end && (*p == 'e' || *p == 'E')) {
        const char *q = p + 1;
        bool eneg = false;
        if (q < end && (*q == '-' || *q == '+')) {
            eneg = *q == '-';
            q++;
        }
        if (q >= end || !is_digit(*q))
            return 1;
        int e = 0;
        while (q < end && is_digit(*q)) {
            if (e < 100000)
                e = e * 10 + (*q - '0');
            q++;
        }
        exp10 += eneg ? -e : e;
        p = q;
    }
    *pp = p;

    if (mant == 0) {
        *out = neg ? -0.0f : 0.0f;
        return 0;
    }
    if (exact && mant <= (1ull << 53) && exp10 >= -22 && exp10 <= 22) {
        /* Clinger: both operands exact, so d is the correctly rounded double. Rounding it to
         * float is then correct unless d sits exactly on a float midpoint (the true value
         * may be on either side of it), or is a float subnormal. */
        double d = (double)mant;
        d = exp10 < 0 ? d / pow10_tab[-exp10] : d * pow10_tab[exp10];
        uint64_t bits;
        memcpy(&bits, &d, sizeof bits);
        bool midpoint = (bits & 0x1fffffffull) == 0x10000000ull;
        if (!midpoint && d >= 0x1p-126 && d < 0x1p127) {
            float f = (float)(neg ? -d : d);
            *out = f;
            return 0;
        }
    }
    /* Rare: long, extreme or ambiguous numbers. strtof rounds once, exactly; the token has
     * been validated above, so it reads what we read. */
    size_t n = (size_t)(p - start);
    char small[128];
    char *buf = n < sizeof small ? small : malloc(n + 1);
    if (!buf)
        return 1;
    memcpy(buf, start, n);
    buf[n] = 0;
    float f = strtof(buf, NULL);
    if (buf != small)
        free(buf);
    if (!isfinite(f))
        return 2;
    *out = f;
    return 0;
}
