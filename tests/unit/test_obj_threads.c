/* The OBJ parser's driver (converter/src/obj.c): a big file really split between two parser
 * threads, the same result as one thread (LF and CRLF), and an error in the second half
 * reported with the line and message a sequential parse gives. Through vt_obj_parse and
 * vt_model_convert. */
#include "unit_util.c"
#include "obj_util.c"

/* ---- two parser threads ---- */

static uint32_t big_mtllib_line;

enum big_error { BIG_OK, BIG_BAD_NUMBER, BIG_INDEX_PAST_END, BIG_BAD_RELATIVE, BIG_HUGE_INDEX };

/* A model of more than 8 MiB whose second half depends on state set in the first: relative
 * indices, o/g/usemtl/s, faces that share positions across the middle, continuation lines,
 * warnings in both halves (more than are kept). *err_line gets the line of the injected error. */
static void make_big(struct sbuf *b, enum big_error e, uint32_t *err_line)
{
    uint32_t line = 0;
#define EMIT(...)                                                                                  \
    do {                                                                                           \
        sb_printf(b, __VA_ARGS__);                                                                 \
        line++;                                                                                    \
    } while (0)
    EMIT("# big model\n");
    EMIT("mtllib big.mtl\n");
    EMIT("o Big\n");
    EMIT("g part\n");
    EMIT("usemtl red\n");
    EMIT("s 1\n");
    EMIT("vt 0 0\n");
    EMIT("vn 0 0 1\n");
    EMIT("v 0 0 0\n");
    EMIT("v 0 1 0\n");
    const int blocks = 150000;
    for (int i = 1; i <= blocks; i++) {
        double x = i * 0.01, z = sin(i * 0.003) * 0.5;
        EMIT("v %.6f 0 %.6f\n", x, z);
        EMIT("v %.6f 1 %.6f\n", x, z);
        if (i % 3 == 0)
            EMIT("vt %.4f 0.5\n", (i % 100) * 0.01);
        /* a quad with the previous pair, in rotating forms */
        switch (i % 5) {
        case 0: EMIT("f -4 -2 -1 -3\n"); break;
        case 1: EMIT("f -4/1 -2/1 -1/1 -3/1\n"); break;
        case 2: EMIT("f -4//1 -2//1 -1//-1 -3//1\n"); break;
        case 3: EMIT("f -4/-1/1 -2/-1/1 -1/-1/1 -3/-1/1\n"); break;
        default:
            sb_puts(b, "f -4 -2 \\\n-1 -3\n"); /* continued */
            line += 2;
            break;
        }
        if (i % 20000 == 7)
            EMIT("l 1 -1\n");
        if (i % 1000 == 500) /* 150 warnings of one kind: the first 100 are kept */
            EMIT("unknown_statement %d\n", i);
        if (i == blocks * 2 / 5) { /* state that must reach the second half */
            EMIT("g second half\n");
            EMIT("usemtl blue\n");
            EMIT("s 2\n");
        }
        if (i == blocks * 3 / 5) {
            EMIT("f 1 2 -1 # absolute indices from the second half\n");
            EMIT("f 1/1 2/999999 -2/1\n"); /* vt past the end: a warning */
            EMIT("o Other\n");
            EMIT("s off\n");
        }
        if (i == blocks * 3 / 4 && e != BIG_OK) {
            *err_line = line + 1;
            switch (e) {
            case BIG_BAD_NUMBER: EMIT("v 1 2 zz\n"); break;
            case BIG_INDEX_PAST_END: EMIT("f 1 2 5000000\n"); break;
            case BIG_BAD_RELATIVE: EMIT("f 1 2 -9999999\n"); break;
            case BIG_HUGE_INDEX: EMIT("f 1 2 300000000\n"); break;
            case BIG_OK: break;
            }
        }
        if (i == blocks * 4 / 5)
            EMIT("usemtl red\n");
        if (i == blocks * 7 / 10) {
            big_mtllib_line = line + 1;
            EMIT("mtllib nothere.mtl\n"); /* a missing file: a warning with this line */
        }
    }
#undef EMIT
    assert_true(b->n > (8u << 20) + (1u << 20));
}

/* The error-free big model, made once. */
static struct sbuf big_ok;

static const struct sbuf *big_ok_text(void)
{
    if (!big_ok.p)
        make_big(&big_ok, BIG_OK, NULL);
    return &big_ok;
}

static int free_big_ok(void **state)
{
    (void)state;
    sb_free(&big_ok);
    return 0;
}

static struct vt_fileset *big_set(const struct sbuf *b)
{
    struct vt_fileset *fs = fs_new();
    assert_int_equal(vt_fileset_add_memory(fs, "big.obj", b->p, b->n, 0), VT_OK);
    fs_add(fs, "big.mtl", "newmtl red\nKd 1 0 0\nnewmtl blue\nKd 0 0 1\n");
    return fs;
}

static void convert_big(const struct sbuf *b, unsigned threads, struct conv *c)
{
    struct vt_convert_options o;
    memset(&o, 0, sizeof o);
    o.threads = threads;
    conv_set(c, big_set(b), "big.obj", &o);
}

static void obj_threads_really_split_the_big_file(void **state)
{
    (void)state;
    struct vt_fileset *fs = big_set(big_ok_text());
    for (unsigned t = 1; t <= 2; t++) {
        struct vt_convert_options o;
        memset(&o, 0, sizeof o);
        o.threads = t;
        struct vt_obj obj;
        struct vt_error err;
        assert_int_equal(vt_obj_parse(&obj, fs, 0, &o, &err), VT_OK);
        assert_int_equal(obj.chunk_count, t);
        assert_int_equal(obj.position_count, 2 + 2 * 150000);
        vt_obj_destroy(&obj);
    }
    vt_fileset_destroy(fs);
}

static void obj_threads_2_same_result_as_1(void **state)
{
    (void)state;
    const struct sbuf *b = big_ok_text();
    struct conv c1, c2;
    convert_big(b, 1, &c1);
    convert_big(b, 2, &c2);
    if (c1.st != VT_OK)
        fail_msg("threads=1: %s", conv_errstr(&c1));
    if (c2.st != VT_OK)
        fail_msg("threads=2: %s", conv_errstr(&c2));

    struct vt_model_stats s1 = conv_stats(&c1), s2 = conv_stats(&c2);
    assert_int_equal(s1.positions, 2 + 2 * 150000);
    assert_int_equal(s1.faces, 150000 + 2);
    assert_int_equal(s1.lines, 8);
    assert_int_equal(s2.positions, s1.positions);
    assert_int_equal(s2.texcoords, s1.texcoords);
    assert_int_equal(s2.normals, s1.normals);
    assert_int_equal(s2.faces, s1.faces);
    assert_int_equal(s2.vertices, s1.vertices);
    assert_int_equal(s2.triangles, s1.triangles);
    assert_int_equal(s2.lines, s1.lines);
    assert_int_equal(s2.nodes, s1.nodes);
    assert_int_equal(s2.primitives, s1.primitives);
    assert_int_equal(s2.warnings, s1.warnings);
    assert_memory_equal(&s1, &s2, sizeof s1);

    /* State set before the middle reaches the faces after it. */
    assert_int_equal(c1.m->node_count, 3);
    assert_string_equal(node_name(c2.m, 0), "Big/part");
    assert_string_equal(node_name(c2.m, 1), "Big/second half");
    assert_string_equal(node_name(c2.m, 2), "Other");
    assert_int_equal(s1.warnings, 152); /* 150 unknown statements, a vt index, an mtllib */
    assert_int_equal(vt_model_warning_count(c1.m), 102);
    assert_int_equal(count_warnings(c2.m, VT_WARN_MISSING_FILE, big_mtllib_line), 1);

    size_t nw = vt_model_warning_count(c1.m);
    assert_int_equal(vt_model_warning_count(c2.m), nw);
    for (size_t i = 0; i < nw; i++) {
        const struct vt_warning *a = vt_model_warning(c1.m, i), *w = vt_model_warning(c2.m, i);
        assert_int_equal(a->code, w->code);
        assert_int_equal(a->line, w->line);
        assert_int_equal(a->column, w->column);
        assert_string_equal(a->file, w->file);
        assert_string_equal(a->message, w->message);
    }
    assert_int_equal(count_warnings(c1.m, VT_WARN_INDEX, 0), 1);

    struct vt_error err;
    char *m1 = vt_gltf_manifest(c1.m, &err), *m2 = vt_gltf_manifest(c2.m, &err);
    assert_non_null(m1);
    assert_non_null(m2);
    assert_string_equal(m1, m2);
    free(m1);
    free(m2);
    /* The buffers too, not just their sizes. */
    assert_int_equal(c1.m->prim_count, c2.m->prim_count);
    for (uint32_t i = 0; i < c1.m->prim_count; i++) {
        const struct vt_primitive *p = &c1.m->prims[i], *q = &c2.m->prims[i];
        assert_int_equal(p->vbuf.size, q->vbuf.size);
        assert_int_equal(p->ibuf.size, q->ibuf.size);
        assert_memory_equal(p->vbuf.data, q->vbuf.data, p->vbuf.size);
        assert_memory_equal(p->ibuf.data, q->ibuf.data, p->ibuf.size);
    }
    conv_free(&c1);
    conv_free(&c2);
}

static void obj_threads_2_crlf_same_result_as_1(void **state)
{
    (void)state;
    const struct sbuf *lf = big_ok_text();
    struct sbuf b = {0};
    sb_reserve(&b, lf->n + lf->n / 8);
    for (size_t i = 0; i < lf->n; i++) {
        if (lf->p[i] == '\n')
            sb_add(&b, "\r\n", 2);
        else
            sb_add(&b, lf->p + i, 1);
    }
    struct conv c1, c2;
    convert_big(&b, 1, &c1);
    convert_big(&b, 2, &c2);
    assert_int_equal(c1.st, VT_OK);
    assert_int_equal(c2.st, VT_OK);
    struct vt_error err;
    char *m1 = vt_gltf_manifest(c1.m, &err), *m2 = vt_gltf_manifest(c2.m, &err);
    assert_string_equal(m1, m2);
    assert_int_equal(count_warnings(c2.m, VT_WARN_MISSING_FILE, big_mtllib_line), 1);
    free(m1);
    free(m2);
    conv_free(&c1);
    conv_free(&c2);
    sb_free(&b);
}

/* The error in the second half comes with its line and the same message a sequential parse
 * gives; `want` is the message after "big.obj:LINE:". */
static void expect_big_error(enum big_error e, unsigned threads, const char *want)
{
    struct sbuf b = {0};
    uint32_t line = 0;
    make_big(&b, e, &line);
    struct conv c;
    convert_big(&b, threads, &c);
    char full[512];
    snprintf(full, sizeof full, "big.obj:%u:%s", line, want);
    if (c.st != VT_ERR_PARSE || strcmp(conv_errstr(&c), full) != 0)
        fail_msg("threads=%u: '%s' (%s), expected '%s'", threads, conv_errstr(&c),
                 vt_status_name(c.st), full);
    conv_free(&c);
    sb_free(&b);
}

static void obj_threads_2_bad_number_in_second_half_has_right_line(void **state)
{
    (void)state;
    expect_big_error(BIG_BAD_NUMBER, 2, "7: invalid number 'zz'");
}

static void obj_threads_2_index_past_end_in_second_half_has_right_line(void **state)
{
    (void)state;
    expect_big_error(BIG_INDEX_PAST_END, 2,
                     "7: vertex index 5000000 out of range (300002 positions)");
}

static void obj_threads_2_bad_relative_index_in_second_half_has_right_line(void **state)
{
    (void)state;
    /* 2 + 2 * 112500 positions come before the line */
    expect_big_error(BIG_BAD_RELATIVE, 2,
                     "7: relative vertex index -9999999 out of range (225002 positions so far)");
    expect_big_error(BIG_BAD_RELATIVE, 1,
                     "7: relative vertex index -9999999 out of range (225002 positions so far)");
}

static void obj_threads_2_index_over_max_vertices_reports_like_1(void **state)
{
    (void)state;
    const char *want = "7: vertex index 300000000 out of range (300002 positions)";
    expect_big_error(BIG_HUGE_INDEX, 2, want);
    expect_big_error(BIG_HUGE_INDEX, 1, want);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(obj_threads_really_split_the_big_file),
        cmocka_unit_test(obj_threads_2_same_result_as_1),
        cmocka_unit_test(obj_threads_2_crlf_same_result_as_1),
        cmocka_unit_test(obj_threads_2_bad_number_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_index_past_end_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_bad_relative_index_in_second_half_has_right_line),
        cmocka_unit_test(obj_threads_2_index_over_max_vertices_reports_like_1),
    };
    return cmocka_run_group_tests(tests, NULL, free_big_ok);
}
