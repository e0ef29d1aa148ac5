/* Helpers of the OBJ parser's tests (test_obj_*.c), included after unit_util.c: a few
 * positions, a conversion expected to fail with its exact message, a node's name. As in
 * unit_util.c everything is static and marked unused. */

UNUSED static const float P000[3] = {0, 0, 0}, P100[3] = {1, 0, 0}, P010[3] = {0, 1, 0},
                          P110[3] = {1, 1, 0};

/* Converts text and expects failure with exactly `want` from vt_error_string. */
UNUSED static void expect_error(const char *name, const char *text, enum vt_status st,
                                const char *want)
{
    struct vt_fileset *fs = fs_new();
    fs_add(fs, name, text);
    struct conv c;
    conv_set(&c, fs, name, NULL);
    if (c.st != st)
        fail_msg("%s: status %s, expected %s (%s)", want, vt_status_name(c.st), vt_status_name(st),
                 c.st ? conv_errstr(&c) : "");
    assert_string_equal(conv_errstr(&c), want);
    conv_free(&c);
}
UNUSED static const char *node_name(const struct vt_model *m, uint32_t i)
{
    assert_true(i < m->node_count);
    return m->nodes[i].name;
}
