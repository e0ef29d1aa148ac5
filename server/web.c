/* The viewer's files: web/ (pages, scripts, styles) and shaders/, opened segment by segment
 * under their directories, no links followed. /view/ID and /embed/ID are viewer.html, with a
 * Link header that preloads what the page will fetch for that model. */
#define _GNU_SOURCE
#include "daemon.h"

#include <dirent.h>
#include <fcntl.h>
#include <stdlib.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static const char csp_page[] =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors 'self'";
static const char csp_embed[] =
    "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; worker-src 'self' blob:; object-src 'none'; base-uri 'none'; "
    "form-action 'self'; frame-ancestors *";

/* Opens PATH under the directory root (web/ or shaders/) segment by segment, each a plain name,
 * no links followed. */
static int open_web(int root, const char *path, struct stat *st)
{
    if (root < 0)
        return -1;
    char buf[512];
    if (strlen(path) >= sizeof buf)
        return -1;
    snprintf(buf, sizeof buf, "%s", path);
    int dir = root, fd = -1;
    char *save = NULL;
    int depth = 0;
    for (char *seg = strtok_r(buf, "/", &save); seg; seg = strtok_r(NULL, "/", &save)) {
        if (!vtd_name_valid(seg) || ++depth > 4) {
            fd = -1;
            break;
        }
        fd = openat(dir, seg, O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC);
        if (dir != root)
            close(dir);
        dir = -1;
        if (fd < 0)
            break;
        if (fstat(fd, st) != 0) {
            close(fd);
            fd = -1;
            break;
        }
        if (S_ISDIR(st->st_mode)) {
            dir = fd;
            fd = -1;
        } else if (!S_ISREG(st->st_mode)) {
            close(fd);
            fd = -1;
            break;
        }
    }
    if (dir >= 0 && dir != root)
        close(dir);
    return fd;
}

static int cmp_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

char *vtd_web_module_links(int web)
{
    int fd = web >= 0 ? openat(web, "vitrine", O_RDONLY | O_DIRECTORY | O_CLOEXEC) : -1;
    DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
    if (!d) {
        if (fd >= 0)
            close(fd);
        return strdup("");
    }
    char *names[64];
    size_t n = 0, len = 1;
    struct dirent *e;
    while (n < sizeof names / sizeof names[0] && (e = readdir(d))) {
        size_t k = strlen(e->d_name);
        if (k > 3 && !strcmp(e->d_name + k - 3, ".js") && vtd_name_valid(e->d_name) &&
            (names[n] = strdup(e->d_name)))
            len += k + 40, n++;
    }
    closedir(d);
    qsort(names, n, sizeof *names, cmp_name);
    char *out = malloc(len);
    size_t used = 0;
    for (size_t i = 0; i < n; i++) {
        if (out)
            used += (size_t)snprintf(out + used, len - used, "</vitrine/%s>; rel=modulepreload, ",
                                     names[i]);
        free(names[i]);
    }
    if (out)
        out[used] = 0;
    return out;
}

/* The viewer page of a stored model names what the page will fetch, so that the browser asks
 * for the modules, shaders, metadata, manifest and buffer at once with the page instead of one
 * after another (viewer.js imports vitrine.js, which imports math.js and its modules in
 * vitrine/; the model's requests wait for those modules, and the buffer for the manifest). The
 * requests match viewer.js's fetch() calls (same URL, CORS mode, same-origin credentials), so
 * the preloaded responses are the ones it reads. False when id is not a stored model's. */
static bool model_link(struct vtd_server *sv, const char *id, char *out, size_t size)
{
    if (strlen(id) != VTD_ID_LEN || !vtd_id_valid(id))
        return false;
    int fd;
    struct stat st;
    struct vt_error err;
    if (vtd_store_open_file(sv->store, id, "model.bin", &fd, &st, &err) != VT_OK)
        return false;
    close(fd);
    int n = snprintf(out, size,
                     "</vitrine.js>; rel=modulepreload, </math.js>; rel=modulepreload, %s"
                     "</shaders/mesh.vert>; rel=preload; as=fetch; crossorigin, "
                     "</shaders/mesh.frag>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s/model.gltf>; rel=preload; as=fetch; crossorigin, "
                     "</api/models/%s/model.bin>; rel=preload; as=fetch; crossorigin",
                     sv->module_links ? sv->module_links : "", id, id, id);
    return n > 0 && (size_t)n < size;
}

enum MHD_Result vtd_get_web(struct vtd_request *rq, const struct vtd_path *p)
{
    struct vtd_server *sv = rq->sv;
    const char *url = p->url;
    const char *file = url + 1, *csp = csp_page;
    int root = sv->web;
    if (!strncmp(url, "/shaders/", 9)) {
        root = sv->shaders;
        file = url + 9;
    } else if (!*file)
        file = "index.html";
    else if (!strncmp(url, "/view/", 6))
        file = "viewer.html";
    else if (!strncmp(url, "/embed/", 7)) {
        file = "viewer.html";
        csp = csp_embed;
    }
    /* Only /view/ID and /embed/ID preload a model: /viewer.html, /view/scene/ID, /view/ and
     * the like are the page alone. */
    char link[4096];
    const char *id = !strncmp(url, "/view/", 6)    ? url + 6
                     : !strncmp(url, "/embed/", 7) ? url + 7
                                                   : NULL;
    bool preload = id && model_link(sv, id, link, sizeof link);
    struct stat st;
    int fd = open_web(root, file, &st);
    if (fd < 0)
        return vtd_fail(rq, VTD_E_NOT_FOUND, "no such page");
    const char *type = vtd_content_type(file);
    struct vtd_file_opts o = {type, "no-cache", strncmp(type, "text/html", 9) == 0 ? csp : NULL,
                              -1,   {0},        preload ? link : NULL};
    return vtd_serve_fd(rq, fd, &st, &o);
}
