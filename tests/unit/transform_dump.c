/* Prints every vitrine/transform.h function's result for a fixed table of inputs, as JSON:
 * {"cases": [{"fn": "vt_quat_from_euler", "args": [[30, -45, 100]], "out": [...]}, ...]}.
 * tests/web/transform_agree.test.mjs runs it and checks web/math.js's twins give the same. */
#include <vitrine/transform.h>

#include <math.h>
#include <stdbool.h>
#include <stdio.h>

static bool first_case = true;

static void numbers(const double *v, int n)
{
    putchar('[');
    for (int i = 0; i < n; i++)
        printf("%s%.17g", i ? ", " : "", v[i]);
    putchar(']');
}

/* One case: fn, its array arguments (sizes in sizes[], a scalar is size 0 and printed bare). */
static void emit(const char *fn, int nargs, const double *const *args, const int *sizes,
                 const double *out, int nout)
{
    printf("%s\n{\"fn\": \"%s\", \"args\": [", first_case ? "" : ",", fn);
    first_case = false;
    for (int a = 0; a < nargs; a++) {
        if (a)
            printf(", ");
        if (sizes[a])
            numbers(args[a], sizes[a]);
        else
            printf("%.17g", *args[a]);
    }
    printf("], \"out\": ");
    numbers(out, nout);
    putchar('}');
}

#define N(a) ((int)(sizeof(a) / sizeof *(a)))

static const double eulers[][3] = {
    {0, 0, 0},        {90, 0, 0},       {0, 90, 0},         {0, 0, 90},
    {180, 0, 0},      {0, 180, 0},      {0, 0, 180},        {-45, 0, 0},
    {0, -45, 0},      {1e-7, 0, 0},     {1e-7, 1e-7, 1e-7}, {30, -45, 100},
    {90, 90, 90},     {-45, 180, 90},   {720, -1080, 3600}, {12345.678, -9876.5, 1e5},
    {1e6, -1e6, 1e6}, {-90, 1e-7, 270},
};
static const double angles[] = {0, 90, 180, -45, 1e-7, -1e-7, 270, 359.999, 12345.678, -1e6};
static const double axes[][3] = {{1, 0, 0}, {0, 2, 0}, {0, 0, -1},
                                 {1, 2, 3}, {0, 0, 0}, {-1, 1, 0.5}};
static const double radians[] = {0, M_PI / 2, M_PI, -0.7, 1e-7, 100};
static const double vectors[][3] = {
    {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {0.3, -1.2, 2.5}, {1e6, -1e-6, 3}, {0, 0, 0},
};
static const double translations[][3] = {{0, 0, 0}, {1, -2, 3.5}, {1e6, -1e-3, 0}};
static const double scales[][3] = {
    {1, 1, 1}, {2, 3, 4}, {-1, 1, 1}, {0.5, -2, 3}, {-1, -1, -1}, {1e-3, 1e3, 1},
};
static const double raw_quats[][4] = {
    {0, 0, 3, 4}, {1, 2, 3, 4}, {0, 0, 0, 0}, {-0.5, 0.5, 0.5, 0.5}};
static const double projections[][4] = {
    {M_PI / 2, 2, 1, 3}, {0.8, 1.5, 0.01, 1000}, {1, 0.5, 0.1, 10}};

int main(void)
{
    double q[N(eulers)][4];
    printf("{\"cases\": [");
    for (int a = 0; a < 4; a++)
        for (int i = 0; i < N(angles); i++) {
            double axis = a, o[4];
            vt_quat_from_axis_degrees(o, a, angles[i]);
            emit("vt_quat_from_axis_degrees", 2, (const double *[]){&axis, &angles[i]},
                 (const int[]){0, 0}, o, 4);
        }
    for (int a = 0; a < N(axes); a++)
        for (int i = 0; i < N(radians); i++) {
            double o[4];
            vt_quat_from_axis_angle(o, axes[a], radians[i]);
            emit("vt_quat_from_axis_angle", 2, (const double *[]){axes[a], &radians[i]},
                 (const int[]){3, 0}, o, 4);
        }
    for (int i = 0; i < N(eulers); i++) {
        vt_quat_from_euler(q[i], eulers[i]);
        emit("vt_quat_from_euler", 1, (const double *[]){eulers[i]}, (const int[]){3}, q[i], 4);
    }
    for (int i = 0; i < N(raw_quats); i++) {
        double o[4];
        vt_quat_normalize(o, raw_quats[i]);
        emit("vt_quat_normalize", 1, (const double *[]){raw_quats[i]}, (const int[]){4}, o, 4);
    }
    for (int i = 0; i < N(eulers); i++) {
        double o[4], m[16];
        vt_quat_multiply(o, q[i], q[(i * 7 + 3) % N(eulers)]);
        emit("vt_quat_multiply", 2, (const double *[]){q[i], q[(i * 7 + 3) % N(eulers)]},
             (const int[]){4, 4}, o, 4);
        vt_mat4_from_quat(m, q[i]);
        emit("vt_mat4_from_quat", 1, (const double *[]){q[i]}, (const int[]){4}, m, 16);
        for (int v = 0; v < N(vectors); v++) {
            double r[3];
            vt_quat_rotate(r, q[i], vectors[v]);
            emit("vt_quat_rotate", 2, (const double *[]){q[i], vectors[v]}, (const int[]){4, 3}, r,
                 3);
        }
    }
    double prev[16];
    vt_mat4_identity(prev);
    emit("vt_mat4_identity", 0, NULL, NULL, prev, 16);
    for (int t = 0; t < N(translations); t++)
        for (int s = 0; s < N(scales); s++)
            for (int i = 0; i < N(eulers); i += 3) {
                double m[16], o[16], n[9], d;
                vt_mat4_compose(m, translations[t], q[i], scales[s]);
                emit("vt_mat4_compose", 3, (const double *[]){translations[t], q[i], scales[s]},
                     (const int[]){3, 4, 3}, m, 16);
                vt_mat4_multiply(o, m, prev);
                emit("vt_mat4_multiply", 2, (const double *[]){m, prev}, (const int[]){16, 16}, o,
                     16);
                for (int v = 0; v < N(vectors); v++) {
                    double r[3];
                    vt_mat4_transform_point(r, m, vectors[v]);
                    emit("vt_mat4_transform_point", 2, (const double *[]){m, vectors[v]},
                         (const int[]){16, 3}, r, 3);
                    vt_mat4_transform_direction(r, m, vectors[v]);
                    emit("vt_mat4_transform_direction", 2, (const double *[]){m, vectors[v]},
                         (const int[]){16, 3}, r, 3);
                }
                d = vt_mat4_determinant3(m);
                emit("vt_mat4_determinant3", 1, (const double *[]){m}, (const int[]){16}, &d, 1);
                vt_mat4_normal_matrix(n, m);
                emit("vt_mat4_normal_matrix", 1, (const double *[]){m}, (const int[]){16}, n, 9);
                for (int k = 0; k < 16; k++)
                    prev[k] = m[k];
            }
    for (int i = 0; i < N(projections); i++) {
        const double *p = projections[i];
        double m[16], o[16];
        vt_mat4_perspective(m, p[0], p[1], p[2], p[3]);
        emit("vt_mat4_perspective", 4, (const double *[]){&p[0], &p[1], &p[2], &p[3]},
             (const int[]){0, 0, 0, 0}, m, 16);
        vt_mat4_multiply(o, m, prev);
        emit("vt_mat4_multiply", 2, (const double *[]){m, prev}, (const int[]){16, 16}, o, 16);
    }
    printf("\n]}\n");
    return 0;
}
