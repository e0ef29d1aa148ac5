/* vt_parse_float: plain decimal floats, bit-for-bit what strtof gives. */
#include "unit_util.c"

#include <float.h>

static uint32_t bits_of(float f)
{
    uint32_t u;
    memcpy(&u, &f, sizeof u);
    return u;
}

/* Parses all of s; returns the status and checks how much was consumed when it succeeds. */
static int parse_all(const char *s, float *out, size_t *consumed)
{
    const char *p = s;
    int r = vt_parse_float(&p, s + strlen(s), out);
    *consumed = (size_t)(p - s);
    return r;
}

/* s must parse completely, to exactly strtof's float. */
static void expect_like_strtof(const char *s)
{
    float got = -12345.0f;
    size_t used = 0;
    int r = parse_all(s, &got, &used);
    float want = strtof(s, NULL);
    if (r != 0)
        fail_msg("'%s': returned %d, strtof gives %.9g", s, r, (double)want);
    if (used != strlen(s))
        fail_msg("'%s': consumed %zu of %zu bytes", s, used, strlen(s));
    if (bits_of(got) != bits_of(want))
        fail_msg("'%s': got %.9g (0x%08x), strtof gives %.9g (0x%08x)", s, (double)got,
                 bits_of(got), (double)want, bits_of(want));
}

static void numparse_plain_forms_match_strtof(void **state)
{
    (void)state;
    static const char *const cases[] = {
        "0",
        "1",
        "-1",
        "+1",
        "42",
        "-0",
        "+0",
        "0.0",
        "3.14159",
        "-2.5",
        "+2.5",
        "0.1",
        "0.2",
        "0.3",
        "123456789",
        "16777216",
        "16777217",
        "16777219",
        "4294967295",
        "1e10",
        "1E10",
        "1e+10",
        "1e-10",
        "-1.5e-3",
        "2.5E+07",
        "6.02214076e23",
        ".5",
        "-.5",
        "+.5",
        ".0001",
        "5.",
        "-5.",
        "+5.",
        "5.e3",
        ".5e-2",
        "007",
        "00.25",
        "0.000001",
        "1000000.0",
        "0.333333333333",
        "1.17549435e-38",
        "3.40282347e+38",
        "1.4e-45",
        "9.99999944e-39",
        "0.0000000000000000000000000000000000001",
        "1e0000000000000000000005",
        "1e-000000000000000000005",
        "12345678901234567890",
        "123456789012345678901234567890123456789",
        "0.1234567890123456789012345678",
        "99999999999999999999e-20",
        "4.9406564584124654e-324",
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++)
        expect_like_strtof(cases[i]);
}

/* Writes a random decimal the way exporters do (and some they do not). */
static void random_decimal(struct rng *r, char *buf, size_t cap)
{
    size_t n = 0;
    uint32_t sign = rng_below(r, 4);
    if (sign == 0)
        buf[n++] = '-';
    else if (sign == 1)
        buf[n++] = '+';
    uint32_t form = rng_below(r, 5);
    uint32_t idig = form == 0 ? 0 : 1 + rng_below(r, form == 4 ? 24 : 9);
    uint32_t fdig = form == 1 ? 0 : rng_below(r, form == 4 ? 24 : 12);
    if (idig == 0 && fdig == 0)
        fdig = 1;
    for (uint32_t i = 0; i < idig; i++)
        buf[n++] = (char)('0' + rng_below(r, 10));
    if (fdig || rng_below(r, 3) == 0)
        buf[n++] = '.';
    for (uint32_t i = 0; i < fdig; i++)
        buf[n++] = (char)('0' + rng_below(r, 10));
    if (rng_below(r, 3) == 0) {
        buf[n++] = rng_below(r, 2) ? 'e' : 'E';
        int e = (int)rng_below(r, 90) - 50;
        n += (size_t)snprintf(buf + n, cap - n, rng_below(r, 2) && e >= 0 ? "+%d" : "%d", e);
    }
    buf[n] = 0;
    assert_true(n < cap);
}

static void numparse_100k_random_decimals_match_strtof(void **state)
{
    (void)state;
    struct rng r = {0x5eed1234abcdull};
    char buf[128];
    for (int i = 0; i < 100000; i++) {
        random_decimal(&r, buf, sizeof buf);
        float want = strtof(buf, NULL);
        if (!isfinite(want))
            continue; /* covered by the overflow test */
        expect_like_strtof(buf);
    }
}

/* Every float printed with 9 significant digits (what "%.9g" exporters write) reads back to
 * itself, and strtof agrees. */
static void numparse_random_float_bits_round_trip(void **state)
{
    (void)state;
    struct rng r = {42};
    char buf[64];
    for (int i = 0; i < 100000; i++) {
        uint32_t u = (uint32_t)rng_next(&r);
        float f;
        memcpy(&f, &u, sizeof f);
        if (!isfinite(f))
            continue;
        snprintf(buf, sizeof buf, i % 2 ? "%.9g" : "%.9e", (double)f);
        expect_like_strtof(buf);
        float got;
        size_t used;
        assert_int_equal(parse_all(buf, &got, &used), 0);
        assert_int_equal(bits_of(got), bits_of(f));
    }
}

/* Decimals within a hair of the midpoint between two floats: converting to double first and
 * then to float rounds twice and lands on the wrong side. */
static void numparse_near_halfway_values_match_strtof(void **state)
{
    (void)state;
    static const char *const crafted[] = {
        "5.285714387893677",
        "2.428571581840515",
        "5.857143163681030",
        "95.00000381469727",
        "68.00000381469727",
        "1.00000005960464477550",
        "1.0000000596046447753906250000001",
        "0.99999997019767761230468749999",
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(crafted); i++)
        expect_like_strtof(crafted[i]);
    struct rng r = {7};
    char buf[64];
    for (int i = 0; i < 20000; i++) {
        uint32_t u = 0x00800000u + rng_below(&r, 0x7e000000u);
        float f, g;
        memcpy(&f, &u, sizeof f);
        g = nextafterf(f, INFINITY);
        double mid = ((double)f + (double)g) / 2; /* exact in double */
        snprintf(buf, sizeof buf, "%.*e", 14 + (int)rng_below(&r, 4), mid);
        expect_like_strtof(buf);
    }
}

static void numparse_rejects_nan_and_inf(void **state)
{
    (void)state;
    static const char *const cases[] = {"nan",  "NaN", "-nan",     "+NAN",      "inf",     "-inf",
                                        "+Inf", "INF", "infinity", "-Infinity", "nan(0x1)"};
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        float f = 7.0f;
        const char *p = cases[i];
        int r = vt_parse_float(&p, cases[i] + strlen(cases[i]), &f);
        if (r != 2)
            fail_msg("'%s': returned %d, expected 2 (not finite)", cases[i], r);
    }
}

static void numparse_malformed_returns_1(void **state)
{
    (void)state;
    static const char *const cases[] = {"",   "-",   "+",   ".",   "-.", "+.", "e5",  ".e5", "-e5",
                                        "1e", "1e+", "1e-", "abc", "x1", " 1", "--1", "+-1", "#1"};
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        float f = 7.0f;
        const char *p = cases[i];
        int r = vt_parse_float(&p, cases[i] + strlen(cases[i]), &f);
        if (r != 1)
            fail_msg("'%s': returned %d, expected 1 (malformed)", cases[i], r);
    }
}

/* The parser takes the longest decimal prefix; the caller decides what may follow. */
static void numparse_hex_float_is_not_read_as_hex(void **state)
{
    (void)state;
    const char *s = "0x1p3";
    const char *p = s;
    float f = 7.0f;
    assert_int_equal(vt_parse_float(&p, s + strlen(s), &f), 0);
    assert_ptr_equal(p, s + 1); /* stops at 'x' */
    assert_true(f == 0.0f);     /* not 8 */
}

static void numparse_comma_ends_the_number(void **state)
{
    (void)state;
    const char *s = "1,5";
    const char *p = s;
    float f = 7.0f;
    assert_int_equal(vt_parse_float(&p, s + strlen(s), &f), 0);
    assert_ptr_equal(p, s + 1);
    assert_true(f == 1.0f); /* not 1.5 */
}

/* What the OBJ parser makes of those: errors at the token, never 8 or 1.5. */
static void numparse_obj_rejects_hex_comma_nan_tokens(void **state)
{
    (void)state;
    static const struct {
        const char *text, *want;
    } cases[] = {
        {"v 0x1p3 0 0\n", "m.obj:1:3: invalid number '0x1p3'"},
        {"v 1,5 0 0\n", "m.obj:1:3: invalid number '1,5'"},
        {"v 0 0 1,5\n", "m.obj:1:7: invalid number '1,5'"},
        {"v nan 0 0\n", "m.obj:1:3: number 'nan' is not finite"},
        {"v 0 -inf 0\n", "m.obj:1:5: number '-inf' is not finite"},
        {"v 0 0 1e999\n", "m.obj:1:7: number '1e999' is not finite"},
        {"vt 0.5 1.5.5\n", "m.obj:1:8: invalid number '1.5.5'"},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        struct conv c;
        conv_text(&c, cases[i].text, NULL);
        assert_int_equal(c.st, VT_ERR_PARSE);
        assert_string_equal(conv_errstr(&c), cases[i].want);
        conv_free(&c);
    }
}

static void numparse_overflow_is_not_finite(void **state)
{
    (void)state;
    static const char *const over[] = {
        "1e999",    "-1e999",        "1e39",           "3.5e38",
        "-3.41e38", "3.40282357e38", "1e100000000000", "340282367000000000000000000000000000000"};
    for (size_t i = 0; i < VT_ARRAY_LEN(over); i++) {
        assert_false(isfinite(strtof(over[i], NULL)));
        float f = 7.0f;
        const char *p = over[i];
        int r = vt_parse_float(&p, over[i] + strlen(over[i]), &f);
        if (r != 2)
            fail_msg("'%s': returned %d, expected 2 (not finite)", over[i], r);
    }
    /* Just below the overflow threshold: FLT_MAX. */
    expect_like_strtof("3.40282347e38");
    expect_like_strtof("3.4028235e38");
    expect_like_strtof("3.40282356e38");
    expect_like_strtof("-3.4028235e38");
}

static void numparse_underflow_and_denormals_match_strtof(void **state)
{
    (void)state;
    static const char *const cases[] = {
        "1e-45",           "1.4e-45",
        "1.401298464e-45", "7e-46",
        "7.1e-46",         "1e-46",
        "-1e-46",          "2.8e-45",
        "1e-40",           "1.1754942e-38",
        "1.17549421e-38",  "1.17549435e-38",
        "5.877471754e-39", "1e-999",
        "-1e-999",         "0.0000000000000000000000000000000000000000001",
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++)
        expect_like_strtof(cases[i]);
    float tiny;
    size_t used;
    assert_int_equal(parse_all("1e-45", &tiny, &used), 0);
    assert_int_equal(bits_of(tiny), 1); /* the smallest denormal */
    assert_int_equal(parse_all("-1e-999", &tiny, &used), 0);
    assert_int_equal(bits_of(tiny), 0x80000000u); /* -0 */

    struct rng r = {99};
    char buf[64];
    for (int i = 0; i < 20000; i++) {
        uint32_t u = 1 + rng_below(&r, 0x007fffffu);
        float f;
        memcpy(&f, &u, sizeof f);
        snprintf(buf, sizeof buf, "%.*g", 2 + (int)rng_below(&r, 8), (double)f);
        expect_like_strtof(buf);
    }
}

static void numparse_400_digit_numbers_match_strtof(void **state)
{
    (void)state;
    struct rng r = {400};
    char buf[520];
    for (int k = 0; k < 200; k++) {
        size_t n = 0;
        int kind = k % 4;
        if (kind == 0) { /* 1 digit, 399 decimals */
            buf[n++] = (char)('1' + rng_below(&r, 9));
            buf[n++] = '.';
            for (int i = 0; i < 399; i++)
                buf[n++] = (char)('0' + rng_below(&r, 10));
        } else if (kind == 1) { /* 0.000...0ddd: 400 digits after the point */
            buf[n++] = '0';
            buf[n++] = '.';
            int zeros = 30 + (int)rng_below(&r, 15);
            for (int i = 0; i < 400; i++)
                buf[n++] = i < zeros ? '0' : (char)('0' + rng_below(&r, 10));
        } else if (kind == 2) { /* 400 integer digits brought back by an exponent */
            buf[n++] = (char)('1' + rng_below(&r, 9));
            for (int i = 1; i < 400; i++)
                buf[n++] = (char)('0' + rng_below(&r, 10));
            n += (size_t)snprintf(buf + n, sizeof buf - n, "e-%u", 380 + rng_below(&r, 30));
        } else { /* 400 zeros then digits */
            for (int i = 0; i < 400; i++)
                buf[n++] = '0';
            buf[n++] = '.';
            for (int i = 0; i < 20; i++)
                buf[n++] = (char)('0' + rng_below(&r, 10));
        }
        buf[n] = 0;
        expect_like_strtof(buf);
    }
    /* A 400-digit integer is far past FLT_MAX. */
    char big[402];
    memset(big, '9', 400);
    big[400] = 0;
    float f;
    size_t used;
    assert_int_equal(parse_all(big, &f, &used), 2);
}

/* Longer than anything an exporter writes, but still a plain decimal. */
static void numparse_very_long_numbers_match_strtof(void **state)
{
    (void)state;
    static const size_t lens[] = {511, 512, 600, 5000};
    for (size_t k = 0; k < VT_ARRAY_LEN(lens); k++) {
        char *buf = malloc(lens[k] + 1);
        assert_non_null(buf);
        buf[0] = k % 2 ? '1' : '0';
        buf[1] = '.';
        memset(buf + 2, '0', lens[k] - 2);
        buf[2] = '5';
        buf[lens[k]] = 0;
        expect_like_strtof(buf);
        free(buf);
    }
}

/* The parser reads [p, end) only: the byte at end is never looked at. */
static void numparse_respects_end_pointer(void **state)
{
    (void)state;
    static const struct {
        const char *s;
        size_t len;
        float want;
        size_t used;
    } cases[] = {
        {"1.5e3", 3, 1.5f, 3},   {"12345", 2, 12.0f, 2},   {"1e5", 1, 1.0f, 1},
        {"-2.25", 5, -2.25f, 5}, {"0.125x", 5, 0.125f, 5},
    };
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        /* Copy into an exact-size heap block so that ASan catches any read past end. */
        char *b = malloc(cases[i].len);
        assert_non_null(b);
        memcpy(b, cases[i].s, cases[i].len);
        const char *p = b;
        float f = 0;
        assert_int_equal(vt_parse_float(&p, b + cases[i].len, &f), 0);
        assert_true(f == cases[i].want);
        assert_int_equal((size_t)(p - b), cases[i].used);
        free(b);
    }
    /* "1e" cut at the 'e' of "1e5" is just "1"; a cut sign or dot has no digits. */
    char *b = malloc(2);
    assert_non_null(b);
    memcpy(b, "1e", 2);
    const char *p = b;
    float f;
    assert_int_equal(vt_parse_float(&p, b + 2, &f), 1);
    free(b);
}

static void numparse_negative_zero_keeps_sign(void **state)
{
    (void)state;
    static const char *const cases[] = {"-0", "-0.0", "-.0", "-0e10", "-0.000e-5"};
    for (size_t i = 0; i < VT_ARRAY_LEN(cases); i++) {
        float f;
        size_t used;
        assert_int_equal(parse_all(cases[i], &f, &used), 0);
        assert_int_equal(bits_of(f), 0x80000000u);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(numparse_plain_forms_match_strtof),
        cmocka_unit_test(numparse_100k_random_decimals_match_strtof),
        cmocka_unit_test(numparse_random_float_bits_round_trip),
        cmocka_unit_test(numparse_near_halfway_values_match_strtof),
        cmocka_unit_test(numparse_rejects_nan_and_inf),
        cmocka_unit_test(numparse_malformed_returns_1),
        cmocka_unit_test(numparse_hex_float_is_not_read_as_hex),
        cmocka_unit_test(numparse_comma_ends_the_number),
        cmocka_unit_test(numparse_obj_rejects_hex_comma_nan_tokens),
        cmocka_unit_test(numparse_overflow_is_not_finite),
        cmocka_unit_test(numparse_underflow_and_denormals_match_strtof),
        cmocka_unit_test(numparse_400_digit_numbers_match_strtof),
        cmocka_unit_test(numparse_very_long_numbers_match_strtof),
        cmocka_unit_test(numparse_respects_end_pointer),
        cmocka_unit_test(numparse_negative_zero_keeps_sign),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
